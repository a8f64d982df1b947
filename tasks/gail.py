"""Task: GAIL in one setting for one seed, its checkpoints as ``interventions`` rows."""

from __future__ import annotations

import pyarrow as pa
from prefect import task

from causalcore.data.demonstrations import load_demos
from causalcore.data.tables import write_rows
from causalcore.envs.environments import get_spec
from causalcore.imitation.gail import gail_rows
from causalcore.imitation.gail_config import GAILConfig
from causalcore.studies.interventions import StudyContext
from tasks.cache import cached

# Beside the schema's columns: GAIL's environment steps, and how the demonstrations were recorded.
EXTRA_COLUMNS = {"n_steps": pa.int64(), "demonstrator": pa.string(), "protocol": pa.string()}


@task(name="gail", task_run_name="gail-{env}-{setting}-seed{seed}", **cached("row_path"))
def gail_rows_task(
    env: str,
    setting: str,
    seed: int,
    n_demos: int,
    train_path: str,
    budget_steps: int,
    n_checkpoints: int,
    *,
    gail: GAILConfig,
    n_eval_episodes: int,
    start: str,
    row_path: str,
    demonstrator: str = "greedy",
) -> list[dict]:
    """GAIL on ``n_demos`` demonstrations for ``budget_steps`` environment steps; rows to ``row_path``."""
    demos = load_demos(train_path, max_rows=n_demos)
    ctx = StudyContext(env=env, seed=seed, n_demos=n_demos, start=start, n_eval_episodes=n_eval_episodes)
    rows = gail_rows(ctx, demos, budget_steps, settings=(setting,), config=gail, n_checkpoints=n_checkpoints)
    rows = [{**row, "demonstrator": demonstrator, "protocol": get_spec(env).protocol} for row in rows]
    write_rows("interventions", rows, row_path, extra=EXTRA_COLUMNS)
    return rows
