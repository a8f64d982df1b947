"""The mutual-information diagnosis (thesis section 4.1, Table 4.1) as a Prefect flow.

expert -> confounded demonstrations -> I(X_i; A) and I(X_i; A | S_{t-1}, A_{t-1})
per state variable -> mutual_information/{env}[-sampled].parquet and a table artifact.
On Atari the one named variable is the previous action (the frames are not variables until a
representation names them): its row counts what it tells about the next action.
"""

from __future__ import annotations

from pathlib import Path

from prefect import flow
from prefect.artifacts import (
    create_markdown_artifact,
    create_progress_artifact,
    create_table_artifact,
    update_progress_artifact,
)

from causalcore.data.collection import check_demonstrator
from causalcore.data.paths import experts_dir as default_experts_dir
from causalcore.data.paths import safe_name
from causalcore.data.tables import read_parquet
from causalcore.envs.atari import n_actions
from causalcore.envs.environments import get_spec
from causalcore.plots.figures import mutual_information_figure, save_figure
from causalcore.representation.mutual_information import THESIS_TABLE_4_1
from causalcore.studies.defaults import default_demonstrator
from flows.shared import artifact_key, demos_path, expert_sha, figure_markdown, recorded_suffix
from tasks.cache import under
from tasks.demos import generate_demos
from tasks.experts import verify_expert
from tasks.mutual_information import (
    mutual_information_task,
    previous_action_task,
    write_mutual_information,
)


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
    demonstrator = check_mi_study(env, n_samples, k, demonstrator)
    root = Path(out)
    experts_path = str(default_experts_dir(experts))
    demos_task, mi_task, counted_task = under(root, generate_demos, mutual_information_task, previous_action_task)

    progress = create_progress_artifact(0.0, key=artifact_key("mutual-information", env, "progress"), description=f"mutual information {env}: steps done")

    # 1. The expert, verified against its checksum.
    sha = expert_sha(verify_expert(env, experts_path))

    # 2. Demonstrations (cached; one file serves both settings, the confounded state included).
    path = demos_task(
        env, "train", n_samples, seed, start, experts_path, sha, demos_path(root, env, start, "train", seed, n_samples, sha, demonstrator), demonstrator
    )
    update_progress_artifact(progress, 33.0)

    # 3. The estimates (cached), then the table file, always in step with this run.
    # The table says how it was estimated, so that its command can be read back from it (ccil results markdown).
    # An Atari game's one named variable is the previous action, whose information is counted, not estimated by k-NN.
    image = get_spec(env).state == "image"
    estimates = counted_task(env, path, n_samples, n_actions(env)) if image else mi_task(env, path, n_samples, k)
    rows = [{**r, "demonstrator": demonstrator, "n_samples": n_samples, "k": None if image else k} for r in estimates]
    table_path = write_mutual_information(env, rows, str(mi_table_path(root, env, demonstrator)))
    update_progress_artifact(progress, 67.0)

    # 4. The figure, from the Parquet file read back, and the artifacts.
    stored = read_parquet(table_path).to_pandas()
    figure = save_figure(mutual_information_figure(stored, title=env), root / "figures" / f"mutual_information_{safe_name(env)}{recorded_suffix(demonstrator, env)}.png")
    command = (f"ccil mi --env {env} --samples {n_samples}{'' if image else f' --k {k}'} --seed {seed} --start {start} "
               f"--demonstrator {demonstrator} --out {root}")
    publish(env, rows, n_samples, k, figure, table_path, command, demonstrator)
    update_progress_artifact(progress, 100.0)
    return rows


def check_mi_study(env: str, n_samples: int, k: int, demonstrator: str | None = None) -> str:
    """The study's inputs, checked once, here (the flow starts with it, ``ccil mi`` calls it before any
    flow starts); returns the demonstrator, the environment's default where none is given."""
    spec = get_spec(env)
    if n_samples <= 0 or k <= 0:
        raise ValueError(f"n_samples and k must be positive, got n_samples={n_samples}, k={k}")
    if spec.state != "image" and k >= n_samples:  # an Atari game's previous action is counted, without neighbours
        raise ValueError(f"--k must be smaller than --samples, got k={k}, samples={n_samples}")
    return check_demonstrator(demonstrator or default_demonstrator(spec.name), spec.name)


# What an Atari game's row adds (causalcore.studies.mutual_information_table.previous_action_information).
PREVIOUS_ACTION_LABELS = {
    "action_entropy": "H(A) bits",
    "repeat": "action repeats",
    "prev_accuracy": "previous action alone: accuracy",
    "prior_accuracy": "most frequent action: accuracy",
}


def mi_table_path(root: str | Path, env: str, demonstrator: str) -> Path:
    """``mutual_information/ENV.parquet``, with ``-sampled`` for sampled demonstrations."""
    return Path(root) / "mutual_information" / f"{env}{recorded_suffix(demonstrator, env)}.parquet"


def publish(env: str, rows: list[dict], n_samples: int, k: int, figure: Path, table_path: str, command: str, demonstrator: str) -> None:
    """The table as an artifact, with the thesis's Table 4.1 beside it for MountainCar; the figure and the command as markdown."""
    table = []
    for r in rows:
        entry = {
            "variable": r["variable"],
            "is_cause": r["is_cause"],
            "I(X;A) bits": round(r["mi"], 3),
            "I(X;A|S_t-1,A_t-1) bits": round(r["conditional_mi"], 3),
            **{label: round(r[name], 3) for name, label in PREVIOUS_ACTION_LABELS.items() if name in r},
        }
        if env == "mountaincar" and r["variable"] in THESIS_TABLE_4_1:
            entry["thesis I(X;A)"], entry["thesis I(X;A|S_t-1,A_t-1)"] = THESIS_TABLE_4_1[r["variable"]]
        table.append(entry)
    create_table_artifact(
        table, key=artifact_key("mutual-information", env),
        description=f"Mutual information of {env}'s confounded state and the expert's action ({n_samples} samples, k={k})",
    )
    create_markdown_artifact(
        f"# Mutual information: {env} ({demonstrator} demonstrations, {n_samples} samples, k = {k})\n\n"
        f"{figure_markdown(figure, 'Table 4.1')}Table: `{table_path}`\n\n"
        "A nuisance that informs the action as much as the causes cannot be told from them passively (thesis 4.1).\n\n"
        f"Reproduce: `{command}`\n",
        key=artifact_key("mutual-information", env, "report"),
    )
