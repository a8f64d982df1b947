"""Every seed the studies derive from a run's seed, in one place.

One study seed ``s`` drives several random streams: the demonstrations, the
evaluation episodes, the interventions, the states pi_mix visits. Each stream
is offset into its own range, so that no two of them reset an environment with
the same seed (episode ``j`` of a run with seed ``r`` resets with
``envs.rollout.episode_seed(r, j)``), and so that every imitator of a seed, in
either setting and at any size, meets the same evaluation start states
(common random numbers).
"""

from __future__ import annotations

import numpy as np

HELD_OUT = 10_000  # the held-out test demonstrations and the expert's evaluation episodes
VAE_FRAMES = 10_001  # the VAE's own expert games, apart from every seed's demonstrations and the held-out set
EVALUATION = 20_000  # + s: the evaluation episodes of every imitator and answer of seed s
INTERVENTION = 30_000  # + s: Algorithm 3's intervention episodes
DISPUTED = 40_000  # + s: the pi_mix episodes whose states expert query disputes
DEMO_STRIDE = 7919  # demonstrations of seed s: the episodes of the reset-seed stream s * 7919
EXPERT_SELECTION = 5_000  # + training seed: the episodes that pick an expert's best checkpoint
EXPERT_EVALUATION = 10_000  # + training seed: the trained expert's evaluation episodes
SAMPLED_ACTIONS = 0x5A4D  # with s: the generator of a sampling demonstrator's actions


def evaluation_seed(seed: int) -> int:
    return EVALUATION + seed


def intervention_seed(seed: int) -> int:
    return INTERVENTION + seed


def disputed_seed(seed: int) -> int:
    return DISPUTED + seed


def demo_seed(seed: int) -> int:
    return seed * DEMO_STRIDE


def sampled_actions_rng(seed: int, block: int) -> np.random.Generator:
    """The generator of a sampling demonstrator's actions in one block of episodes, apart from the reset seeds."""
    return np.random.default_rng([seed, SAMPLED_ACTIONS, block])
