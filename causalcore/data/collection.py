"""Collecting expert demonstrations (vector states) by running the expert.

The expert acts on the original state; the previous action is recorded next
to it (the documented reset action at an episode's first step), so one
collection serves both the ``original`` and the ``confounded`` setting.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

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


# Episodes are collected in fixed blocks of this many, run side by side: a block's batches, and so
# its samples, never depend on how many samples are asked for. A pool of n samples is the first n of
# the seed's stream, whatever sizes the sweep holds (and a smaller pool is a prefix of a larger one).
BLOCK_EPISODES = 8


@dataclass(frozen=True)
class SampledExpert:
    """The expert drawing its actions, from a generator of its own for each block of episodes."""

    expert: Any
    seed: int

    def for_block(self, block: int) -> ActFn:
        rng = seeds.sampled_actions_rng(self.seed, block)
        return lambda obs: self.expert.sample(obs, rng)


def demonstrator_policy(expert, demonstrator: str, seed: int) -> ActFn | SampledExpert:
    """The expert as it acts while recorded: greedy, or sampling with its own seeded generators."""
    if check_demonstrator(demonstrator) == "greedy":
        return expert.act
    return SampledExpert(expert, seed)


def collect_demos(
    env: str,
    act: ActFn | SampledExpert,
    n_samples: int,
    seed: int,
    *,
    start: str = "standard",
    progress: Callable[[int], None] | None = None,
) -> Demonstrations:
    """The first ``n_samples`` expert samples of the seed's stream of whole episodes (``BLOCK_EPISODES`` at a time)."""
    if n_samples <= 0:
        raise ValueError(f"the number of demonstrations must be positive, got {n_samples}")
    probe = make_env(env, "original", start=start)
    space = probe.action_space
    probe.close()
    reset_action = reset_action_vector(get_spec(env), space)
    parts: list[Demonstrations] = []
    collected = 0
    block = 0
    while collected < n_samples:
        episodes = run_episodes(
            lambda: make_env(env, "original", start=start),
            act.for_block(block) if isinstance(act, SampledExpert) else act,
            BLOCK_EPISODES,
            seed=seeds.demo_seed(seed),
            record=True,
            max_parallel=BLOCK_EPISODES,
            progress=progress,
            first_episode=block * BLOCK_EPISODES,
        )
        for obs, actions, rewards in zip(episodes.obs, episodes.actions, episodes.rewards, strict=True):
            parts.append(_episode(len(parts), obs, actions, rewards, reset_action, space))
            collected += len(obs)
        block += 1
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
