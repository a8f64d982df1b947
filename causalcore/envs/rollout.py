"""Batched episodes: many environments stepped together, one policy call per step.

The policy is a function from a batch of observations to a batch of actions,
so an imitator, an expert, or many graphs at once cost one forward pass per
time step instead of one per environment. Episode ``j`` of a run with seed
``s`` resets with seed ``episode_seed(s, j)``: every policy evaluated with the
same seed meets the same start states (common random numbers).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import gymnasium as gym
import numpy as np

ActFn = Callable[[np.ndarray], np.ndarray]


def episode_seed(seed: int, episode: int) -> int:
    return (seed * 1_000_003 + episode) % (2**31 - 1)


@dataclass(frozen=True)
class Episodes:
    """The outcome of a batch of episodes; transitions only when recorded."""

    returns: np.ndarray  # [n_episodes]
    lengths: np.ndarray  # [n_episodes]
    obs: list[np.ndarray] | None = None  # per episode: [T, *obs_shape]
    actions: list[np.ndarray] | None = None  # per episode: [T] or [T, k]
    rewards: list[np.ndarray] | None = None  # per episode: [T]

    @property
    def mean_return(self) -> float:
        return float(np.mean(self.returns))

    @property
    def total_steps(self) -> int:
        return int(np.sum(self.lengths))


def run_episodes(
    make_env: Callable[[], gym.Env],
    act: ActFn | list[ActFn],
    n_episodes: int,
    seed: int,
    *,
    record: bool = False,
    max_parallel: int = 64,
    progress: Callable[[int], None] | None = None,
    first_episode: int = 0,
) -> Episodes:
    """Run ``n_episodes`` episodes, up to ``max_parallel`` environments at a time.

    Episode ``k`` of the call is episode ``first_episode + k`` of the seed's stream (its reset seed).

    ``act`` is one batched policy, or one per episode (the policy of episode j
    is ``act[j]``; episodes sharing a policy are still batched together).
    """
    if n_episodes <= 0:
        raise ValueError(f"n_episodes must be positive, got {n_episodes}")
    policies = act if isinstance(act, list) else None
    if policies is not None and len(policies) != n_episodes:
        raise ValueError(f"got {len(policies)} policies for {n_episodes} episodes")
    returns = np.zeros(n_episodes)
    lengths = np.zeros(n_episodes, dtype=np.int64)
    buffers: dict[str, list] = {"obs": [None] * n_episodes, "actions": [None] * n_episodes, "rewards": [None] * n_episodes}
    envs = [make_env() for _ in range(min(max_parallel, n_episodes))]
    try:
        next_episode = 0
        slots: list[dict | None] = [None] * len(envs)

        def start(slot: int) -> None:
            nonlocal next_episode
            if next_episode >= n_episodes:
                slots[slot] = None
                return
            obs, _ = envs[slot].reset(seed=episode_seed(seed, first_episode + next_episode))
            slots[slot] = {"episode": next_episode, "obs": obs, "trace": ([], [], []) if record else None}
            next_episode += 1

        for slot in range(len(envs)):
            start(slot)
        while any(s is not None for s in slots):
            active = [i for i, s in enumerate(slots) if s is not None]
            actions = _act(policies, act, [slots[i] for i in active])
            for i, action in zip(active, actions, strict=True):
                state = slots[i]
                obs, reward, terminated, truncated, _ = envs[i].step(_env_action(envs[i], action))
                j = state["episode"]
                returns[j] += reward
                lengths[j] += 1
                if record:
                    state["trace"][0].append(state["obs"])
                    state["trace"][1].append(action)
                    state["trace"][2].append(reward)
                state["obs"] = obs
                if terminated or truncated:
                    if record:
                        o, a, r = state["trace"]
                        buffers["obs"][j] = np.stack(o)
                        buffers["actions"][j] = np.stack(a)
                        buffers["rewards"][j] = np.asarray(r, dtype=np.float32)
                    if progress is not None:
                        progress(1)
                    start(i)
    finally:
        for env in envs:
            env.close()
    if record:
        return Episodes(returns, lengths, buffers["obs"], buffers["actions"], buffers["rewards"])
    return Episodes(returns, lengths)


def _act(policies: list[ActFn] | None, act, states: list[dict]) -> list[np.ndarray]:
    if policies is None:
        return list(act(np.stack([s["obs"] for s in states])))
    # Group episodes by policy so that each distinct policy is one batched call.
    out: list = [None] * len(states)
    groups: dict[int, list[int]] = {}
    for k, s in enumerate(states):
        groups.setdefault(id(policies[s["episode"]]), []).append(k)
    for members in groups.values():
        policy = policies[states[members[0]]["episode"]]
        actions = policy(np.stack([states[k]["obs"] for k in members]))
        for k, a in zip(members, actions, strict=True):
            out[k] = a
    return out


def _env_action(env: gym.Env, action):
    if isinstance(env.action_space, gym.spaces.Discrete):
        return int(action)
    return np.asarray(action, dtype=np.float32)


def random_policy(space: gym.Space, seed: int) -> ActFn:
    """A uniformly random policy, the zero of normalized scores."""
    rng = np.random.default_rng(seed)

    def act(obs: np.ndarray) -> np.ndarray:
        n = len(obs)
        if isinstance(space, gym.spaces.Discrete):
            return rng.integers(space.start, space.start + space.n, size=n)
        return rng.uniform(space.low, space.high, size=(n, *space.shape)).astype(np.float32)

    return act
