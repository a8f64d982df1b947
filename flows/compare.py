"""The comparison of every method on one environment (chapter 5) as a Prefect flow.

diagnosis/, references/, interventions/ under the results root -> one table:
comparison/{env}.parquet, comparison/{env}.md and a markdown artifact.
"""

from __future__ import annotations

from prefect import flow
from prefect.artifacts import create_markdown_artifact

from tasks.comparison import build_comparison


@flow(name="compare", flow_run_name="compare-{env}", log_prints=True)
def compare_flow(env: str = "mountaincar", out: str = "results", n_demos: int | None = None) -> dict:
    """Read every table of ``env`` under ``out`` and write the comparison of all methods."""
    # 1. Every table, read from Parquet; one row per method, missing runs as missing.
    result = build_comparison(env, out, n_demos)

    # 2. The table in the UI, with where it lives and how to fill its gaps.
    n_demos_text = "no runs found" if result["n_demos"] is None else f"{int(result['n_demos'])} demonstrations"
    create_markdown_artifact(
        f"# Comparison: {env} ({n_demos_text})\n\nReward: mean ± standard error over seeds at each method's final budget.\n\n"
        f"{result['markdown']}\n\nTable: `{result['parquet']}`\n\n"
        f"Fill missing rows with `ccil diagnose --env {env} --out {out}` and `ccil intervene --env {env} --method all --out {out}` "
        f"(GAIL: `--method gail`), then rerun.\n\n"
        f"Reproduce: `ccil compare --env {env}{'' if n_demos is None else f' --n-demos {n_demos}'} --out {out}`\n",
        key=f"comparison-{env.replace(':', '-').replace('_', '-').lower()}",
    )
    return result
