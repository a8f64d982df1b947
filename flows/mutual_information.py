"""The mutual-information diagnosis (thesis section 4.1, Table 4.1) as a Prefect flow.

expert -> confounded demonstrations -> I(X_i; A) and I(X_i; A | S_{t-1}, A_{t-1})
per state variable -> mutual_information/{env}[-sampled].parquet and a table artifact.
"""

from __future__ import annotations

import re
from pathlib import Path

from prefect import flow
from prefect.artifacts import create_table_artifact

from causalcore.data.collection import check_demonstrator
from causalcore.data.paths import experts_dir as default_experts_dir
from causalcore.representation.mutual_information import THESIS_TABLE_4_1
from causalcore.studies.defaults import default_demonstrator
from flows.shared import demos_path, expert_sha, recorded_suffix
from tasks.cache import under
from tasks.demos import generate_demos
from tasks.experts import verify_expert
from tasks.mutual_information import mutual_information_task, write_mutual_information


@flow(name="mutual-information", flow_run_name="mutual-information-{env}", log_prints=True)
def mutual_information_flow(
    env: str = "mountaincar",
    n_samples: int = 10_000,
    k: int = 3,
    seed: int = 0,
    start: str = "standard",
    out: str = "results",
    experts: str | None = None,
    demonstrator: str | None = None,
) -> list[dict]:
    """Estimate, per confounded state variable, what it tells about the expert's action (bits).

    ``demonstrator``: the expert greedy or sampling while recorded (default per env, as in the
    other studies: Hopper samples); the table is ``mutual_information/ENV[-sampled].parquet``.
    """
    demonstrator = check_demonstrator(demonstrator or default_demonstrator(env), env)
    if n_samples <= 0 or k <= 0:
        raise ValueError(f"n_samples and k must be positive, got n_samples={n_samples}, k={k}")
    root = Path(out)
    experts_path = str(default_experts_dir(experts))
    demos_task, mi_task = under(root, generate_demos, mutual_information_task)

    # 1. The expert, verified against its checksum.
    sha = expert_sha(verify_expert(env, experts_path))

    # 2. Demonstrations (cached; one file serves both settings, the confounded state included).
    path = demos_task(
        env, "train", n_samples, seed, start, experts_path, sha, demos_path(root, env, start, "train", seed, n_samples, sha, demonstrator), demonstrator
    )

    # 3. The estimates (cached), then the table file, always in step with this run.
    rows = [{**r, "demonstrator": demonstrator} for r in mi_task(env, path, n_samples, k)]
    write_mutual_information(env, rows, str(mi_table_path(root, env, demonstrator)))
    publish(env, rows, n_samples, k)
    return rows


def mi_table_path(root: str | Path, env: str, demonstrator: str) -> Path:
    """``mutual_information/ENV.parquet``, with ``-sampled`` for sampled demonstrations."""
    return Path(root) / "mutual_information" / f"{env}{recorded_suffix(demonstrator)}.parquet"


def publish(env: str, rows: list[dict], n_samples: int, k: int) -> None:
    """The table as an artifact, with the thesis's Table 4.1 beside it for MountainCar."""
    table = []
    for r in rows:
        entry = {
            "variable": r["variable"],
            "is_cause": r["is_cause"],
            "I(X;A) bits": round(r["mi"], 3),
            "I(X;A|S_t-1,A_t-1) bits": round(r["conditional_mi"], 3),
        }
        if env == "mountaincar" and r["variable"] in THESIS_TABLE_4_1:
            entry["thesis I(X;A)"], entry["thesis I(X;A|S_t-1,A_t-1)"] = THESIS_TABLE_4_1[r["variable"]]
        table.append(entry)
    key = re.sub(r"[^a-z0-9-]+", "-", f"mutual-information-{env}".lower())
    create_table_artifact(
        table, key=key, description=f"Mutual information of {env}'s confounded state and the expert's action ({n_samples} samples, k={k})"
    )
