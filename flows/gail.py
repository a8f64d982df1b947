"""GAIL inside the intervention study: one cached task per setting and seed (no flow of its own).

``flows.intervention`` calls ``submit_gail`` when "gail" is among its methods;
the rows land in ``interventions/{env}/gail-{setting}-...parquet`` with methods
``gail-original`` and ``gail-confounded``.
"""

from __future__ import annotations

from pathlib import Path

from prefect.futures import PrefectFuture

from causalcore.envs.environments import SETTINGS
from causalcore.studies.defaults import gail_config, gail_steps
from flows.shared import recorded_tag
from tasks.cache import short_hash, under
from tasks.gail import gail_rows_task

N_CHECKPOINTS = 5  # rows at 0 and at 1/5, 2/5, ... of the step budget


def submit_gail(
    root: Path,
    env: str,
    seeds: int,
    pools: dict,
    n_demos: int,
    steps: int | None,
    overrides: dict | None,
    n_eval_episodes: int,
    start: str,
    sha: str,
    demonstrator: str = "greedy",
) -> list[PrefectFuture]:
    """Submit GAIL in both settings for every seed, on each seed's demonstration pool (recorded by ``demonstrator``)."""
    (task,) = under(root, gail_rows_task)
    steps = steps or gail_steps(env)
    config = gail_config(env, overrides)
    tag = short_hash(config, steps, N_CHECKPOINTS, n_eval_episodes, start, sha, *recorded_tag(demonstrator, env))
    return [
        task.submit(
            env, setting, seed, n_demos, pools[seed], steps, N_CHECKPOINTS, gail=config, n_eval_episodes=n_eval_episodes, start=start,
            row_path=str(root / "interventions" / env / f"gail-{setting}-n{n_demos}-seed{seed}-{tag}.parquet"), demonstrator=demonstrator,
        )
        for seed in range(seeds)
        for setting in SETTINGS
    ]
