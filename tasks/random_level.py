"""R_random of an intervention study's seed (``causalcore.studies.random_level``): the zero of its normalized scores.

Keyed by the episodes it plays, not by the study's methods (``tasks.cache.covered_modules``).
"""

from __future__ import annotations

from prefect import task

from causalcore.studies import random_level
from tasks.cache import CACHED


@task(name="random-return", task_run_name="random-{env}-seed{seed}", **CACHED)
def random_return(env: str, n_episodes: int, seed: int, start: str, max_steps: int | None = None) -> float:
    """R_random; ``max_steps`` caps Atari games (None: full games)."""
    return random_level.random_return(env, n_episodes, seed, start, max_steps=max_steps)
