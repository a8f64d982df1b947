"""R_random of an intervention study's seed: the zero of the normalized score its curves are drawn on.

Apart from the curves (``causalcore.studies.curves``), which read the method registry: the task that
plays these episodes is keyed by the code it runs, not by which methods the study has.
"""

from __future__ import annotations

from causalcore.data import seeds
from causalcore.data.expert_score import random_policy_return


def random_return(env: str, n_episodes: int, seed: int, start: str = "standard", *, max_steps: int | None = None) -> float:
    """R_random of study seed ``seed``: its own start states (the evaluation seed), as the imitators' evaluation."""
    return random_policy_return(env, n_episodes, seeds.evaluation_seed(seed), start, max_steps=max_steps, policy_seed=seed)
