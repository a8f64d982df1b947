"""The comparison of every method on one environment (chapter 5) as a Prefect flow.

diagnosis/, references/, interventions/ under the results root -> one table:
comparison/{env}.parquet, comparison/{env}.md and a markdown artifact.
"""

from __future__ import annotations

from prefect import flow
from prefect.artifacts import create_markdown_artifact

from causalcore.studies.stored import READERS
from flows.shared import search_tag
from tasks.comparison import build_comparison


@flow(name="compare", flow_run_name="compare-{env}", log_prints=True)
def compare_flow(env: str = "mountaincar", out: str = "results", n_demos: int | None = None, suspects: str | None = None,
                 representation: str | None = None, pool_size: int | None = None) -> dict:
    """Read every table of ``env`` under ``out`` and write the comparison of all methods of one study: the searches
    over ``suspects`` (default: the environment's) over Atari's ``representation`` ("vae", the default, "objects" or "regions"),
    on the first samples of ``pool_size``-sample draws (None: draws of the study's own size)."""
    # 1. Every table, read from Parquet; one row per method, missing runs as missing.
    name = comparison_name(env, suspects, representation, pool_size)
    result = build_comparison(env, out, n_demos, suspects, representation or "vae", name, pool_size or 0)

    # 2. The table in the UI, with where it lives and how to fill its gaps.
    n_demos_text = "no runs found" if result["n_demos"] is None else f"{int(result['n_demos'])} demonstrations"
    create_markdown_artifact(
        f"# Comparison: {env} ({n_demos_text})\n\nReward: mean ± standard error over seeds at each method's final budget.\n\n"
        f"{result['markdown']}\n\nTable: `{result['parquet']}`\n\n"
        f"Fill missing rows with `ccil diagnose --env {env} --out {out}` and `ccil intervene --env {env} --method all --out {out}` "
        f"(GAIL: `--method gail`), then rerun.\n\n"
        f"Reproduce: `{compare_command(env, out, n_demos, suspects, representation, pool_size)}`\n",
        key=f"comparison-{name.replace(':', '-').replace('_', '-').lower()}",
    )
    return result


def comparison_name(env: str, suspects: str | None = None, representation: str | None = None, pool_size: int | None = None) -> str:
    """The files of one study's comparison: ``{env}`` for the default study, ``{env}_suspects3-4_objects`` for another."""
    from causalcore.studies.comparison import study_suspects_label

    label = "" if suspects is None else study_suspects_label(env, suspects, representation or "vae")
    return f"{env}{search_tag(label, reader=representation if representation in READERS else '', pool_size=pool_size or 0)}"


def compare_command(env: str, out: str, n_demos: int | None = None, suspects: str | None = None, representation: str | None = None,
                    pool_size: int | None = None) -> str:
    """The ``ccil compare`` command of one study's comparison."""
    study = ((f" --suspect {suspects}" if suspects else "") + (f" --representation {representation}" if representation else "")
             + (f" --pool-size {pool_size}" if pool_size else ""))
    return f"ccil compare --env {env}{study}{'' if n_demos is None else f' --n-demos {n_demos}'} --out {out}"
