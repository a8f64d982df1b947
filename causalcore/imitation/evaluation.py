"""An imitator's returns in its environment: vector states through ``envs.rollout``, Atari games through ``envs.atari_rollout``."""

from __future__ import annotations

import numpy as np

from causalcore.envs.atari import MAX_EPISODE_STEPS, check_start
from causalcore.envs.atari_rollout import run_atari_episodes
from causalcore.envs.environments import make_env
from causalcore.envs.frame_views import IMITATOR_VIEW
from causalcore.envs.rollout import run_episodes
from causalcore.imitation.atari_cnn import AtariCNN, ImitatorPolicy
from causalcore.imitation.graph_conditional import GraphConditionalMLP, GraphPolicy


def evaluate_atari_imitator(
    model: AtariCNN,
    env: str,
    setting: str,
    n_episodes: int,
    seed: int,
    start: str = "standard",
    *,
    max_steps: int = MAX_EPISODE_STEPS,
    view: tuple[int, str] = IMITATOR_VIEW,
) -> np.ndarray:
    """Full-game returns of the imitator [n_episodes], all games batched (one forward pass per step), on ``view``'s frames."""
    check_start(start)
    model.eval()
    policy = ImitatorPolicy(model, setting, view)
    extra = None if tuple(view) == IMITATOR_VIEW else view
    return run_atari_episodes(env, policy, n_episodes, seed, max_steps=max_steps, expert_view=False, view=extra).returns


def evaluate_imitator(
    model: GraphConditionalMLP, env: str, setting: str, n_episodes: int, seed: int, start: str, graph=None
) -> np.ndarray:
    episodes = run_episodes(lambda: make_env(env, setting, start=start), GraphPolicy(model, graph), n_episodes, seed)
    return episodes.returns
