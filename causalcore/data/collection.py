"""Collecting expert demonstrations (vector states) by running the expert.

The expert acts on the original state; the previous action is recorded next
to it (the documented reset action at an episode's first step), so one
collection serves both the ``original`` and the ``confounded`` setting.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import gymnasium as gym
import numpy as np

from causalcore.data import seeds
from causalcore.data.demonstrations import Demonstrations
from causalcore.envs.environments import get_spec, make_env, reset_action_vector
from causalcore.envs.rollout import ActFn, run_episodes

# How the expert acts while it is recorded. "greedy": its deterministic action. "sampled": a draw
# from its Gaussian policy (continuous actions); each environment's default is in studies.defaults.
DEMONSTRATORS = ("greedy", "sampled")


def check_demonstrator(demonstrator: str, env: str | None = None) -> str:
    """``demonstrator`` if known (and, given ``env``, if its expert can act that way)."""
    if demonstrator not in DEMONSTRATORS:
        raise ValueError(f"unknown demonstrator {demonstrator!r}; expected one of {', '.join(DEMONSTRATORS)}")
    spec = get_spec(env) if env is not None else None
    if demonstrator == "sampled" and spec is not None and (spec.state == "image" or spec.expert_algo == "dqn"):
        raise ValueError(f"{spec.name}: --demonstrator sampled needs an expert with a Gaussian policy (continuous actions)")
    return demonstrator


def demonstrator_policy(expert, demonstrator: str, seed: int) -> ActFn:
    """The expert as it acts while recorded: greedy, or sampling with its own seeded generator."""
    if check_demonstrator(demonstrator) == "greedy":
        return expert.act
    rng = seeds.sampled_actions_rng(seed)
    return lambda obs: expert.sample(obs, rng)


def collect_demos(
    env: str,
    act: ActFn,
    n_samples: int,
    seed: int,
    *,
    start: str = "standard",
    progress: Callable[[int], None] | None = None,
) -> Demonstrations:
    """At least ``n_samples`` expert samples from whole episodes, truncated to ``n_samples``."""
    if n_samples <= 0:
        raise ValueError(f"the number of demonstrations must be positive, got {n_samples}")
    probe = make_env(env, "original", start=start)
    space = probe.action_space
    max_steps = probe.spec.max_episode_steps if probe.spec and probe.spec.max_episode_steps else 1000
    probe.close()
    reset_action = reset_action_vector(get_spec(env), space)
    parts: list[Demonstrations] = []
    collected = 0
    round_ = 0
    while collected < n_samples:
        # Episodes of unknown length: ask for enough full-length ones, then loop if short.
        n_episodes = max(1, math.ceil((n_samples - collected) / max_steps)) + 1
        episodes = run_episodes(
            lambda: make_env(env, "original", start=start),
            act,
            n_episodes,
            seed=seeds.demo_seed(seed, round_),
            record=True,
            progress=progress,
        )
        for obs, actions, rewards in zip(episodes.obs, episodes.actions, episodes.rewards, strict=True):
            parts.append(_episode(len(parts), obs, actions, rewards, reset_action, space))
            collected += len(obs)
        round_ += 1
    return concat_demos(parts).head(n_samples)


def _episode(index: int, obs, actions, rewards, reset_action: np.ndarray, space: gym.Space) -> Demonstrations:
    t = len(obs)
    discrete = isinstance(space, gym.spaces.Discrete)
    act_arr = np.asarray(actions, dtype=np.int64 if discrete else np.float32)
    act_vec = act_arr.reshape(t, -1).astype(np.float32)
    prev = np.concatenate([reset_action[None, :], act_vec[:-1]], axis=0)
    return Demonstrations(
        episode=np.full(t, index, dtype=np.int32),
        step=np.arange(t, dtype=np.int32),
        obs=np.asarray(obs, dtype=np.float32).reshape(t, -1),
        prev_action=prev,
        action=act_arr if discrete else act_arr.reshape(t, -1),
        reward=np.asarray(rewards, dtype=np.float32),
    )


def concat_demos(parts: list[Demonstrations]) -> Demonstrations:
    fields = ("episode", "step", "obs", "prev_action", "action", "reward")
    return Demonstrations(**{f: np.concatenate([getattr(p, f) for p in parts]) for f in fields})
