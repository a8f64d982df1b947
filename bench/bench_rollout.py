"""Imitator evaluation throughput: batched rollouts against the raw simulator's steps/s.

Raw: one environment stepped with a fixed action, no policy. Batched: 50 episodes
of an untrained imitator (policy cost is the same as a trained one's).
Run: .venv/bin/python bench/bench_rollout.py
"""

from __future__ import annotations

import time

import numpy as np
import torch

from causalcore.envs.environments import make_env
from causalcore.envs.rollout import run_episodes
from causalcore.imitation.graph_conditional import GraphConditionalMLP, GraphPolicy


def raw_steps_per_second(env_name: str, steps: int) -> float:
    env = make_env(env_name)
    env.reset(seed=0)
    action = env.action_space.sample()
    start = time.perf_counter()
    for _ in range(steps):
        _, _, term, trunc, _ = env.step(action)
        if term or trunc:
            env.reset()
    return steps / (time.perf_counter() - start)


def imitator_steps_per_second(env_name: str, setting: str, n_episodes: int) -> float:
    env = make_env(env_name, setting)
    n_vars = env.observation_space.shape[0]
    discrete = hasattr(env.action_space, "n")
    n_out = int(env.action_space.n) if discrete else env.action_space.shape[0]
    model = GraphConditionalMLP(n_vars, n_out, discrete=discrete).eval()
    start = time.perf_counter()
    episodes = run_episodes(lambda: make_env(env_name, setting), GraphPolicy(model), n_episodes, seed=0)
    return episodes.total_steps / (time.perf_counter() - start)


def demo_steps_per_second(env_name: str, n_samples: int) -> float | None:
    """Expert demonstration generation (the shipped expert acting, transitions recorded)."""
    from causalcore.data.collection import collect_demos
    from causalcore.data.experts import load_expert, read_manifest
    from causalcore.data.paths import experts_dir

    if env_name not in read_manifest(experts_dir()):
        return None
    expert = load_expert(env_name, experts_dir())
    start = time.perf_counter()
    collect_demos(env_name, expert.act, n_samples, seed=0)
    return n_samples / (time.perf_counter() - start)


def main() -> None:
    torch.set_num_threads(1)
    for env_name in ("mountaincar", "hopper"):
        raw = raw_steps_per_second(env_name, 20_000)
        demo = demo_steps_per_second(env_name, 5_000)
        if demo is not None:
            print(f"{env_name:<12} demonstrations raw simulator {raw:>9,.0f} steps/s | expert demonstration generation {demo:>9,.0f} steps/s ({demo / raw:.0%} of raw)")
        for setting in ("original", "confounded"):
            ours = imitator_steps_per_second(env_name, setting, 50)
            print(f"{env_name:<12} {setting:<11} raw simulator {raw:>9,.0f} steps/s | batched imitator evaluation {ours:>9,.0f} env steps/s ({ours / raw:.0%} of raw)")


if __name__ == "__main__":
    np.seterr(all="ignore")
    main()
