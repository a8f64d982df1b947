"""Atari throughput (thesis ch. 3): demonstrations, behavioural cloning and evaluation against the bare emulator.

Prints, for Pong on this machine:
- raw emulator: agent steps/s of SB3's AtariWrapper (4 emulator frames each) under random actions;
- demonstration generation: samples/s of ``write_atari_demos`` (the expert's CNN on 84x84x4
  frames, 32x32 two-frame states, streamed to Parquet);
- BC training: samples/s of ``train_atari_bc`` on [2, 32, 32] uint8 states, both settings;
- imitator evaluation: agent steps/s of ``evaluate_atari_imitator`` (games batched, one
  forward pass per step) against the raw emulator stepping the same number of games.

The expert is the newest checkpoint in checkpoints/pong/ if one exists, else an untrained
PPO CnnPolicy (throughput does not depend on how well it plays, only on game lengths).
Run: .venv/bin/python bench/bench_atari.py [--threads 1]
"""

from __future__ import annotations

import argparse
import tempfile
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import torch

from causalcore.data.atari_demos import write_atari_demos
from causalcore.data.demonstrations import load_demos
from causalcore.data.expert_configs import ATARI_PPO
from causalcore.data.experts import Expert, make_training_env
from causalcore.data.paths import PROJECT_ROOT
from causalcore.envs.atari import make_eval_env, n_actions
from causalcore.envs.atari_rollout import run_atari_episodes
from causalcore.envs.environments import get_spec
from causalcore.imitation.atari_cnn import ImitatorPolicy
from causalcore.imitation.bc import BCConfig, train_atari_bc

GAME = "pong"


def expert() -> tuple[Expert, str]:
    from stable_baselines3 import PPO

    ckpts = sorted(
        (PROJECT_ROOT / "checkpoints" / GAME).glob("ckpt_*_steps.zip"), key=lambda p: int(p.stem.split("_")[1])
    )
    for path in reversed(ckpts):
        try:
            return Expert(env=GAME, model=PPO.load(str(path), device="cpu")), path.name
        except Exception:  # still being written
            continue
    venv = make_training_env(get_spec(GAME), replace(ATARI_PPO, n_envs=1), seed=0)
    model = PPO("CnnPolicy", venv, seed=0, device="cpu")
    venv.close()
    return Expert(env=GAME, model=model), "untrained PPO"


def raw_emulator(n_games: int, steps: int) -> float:
    """Agent steps/s of the bare AtariWrapper, ``n_games`` games stepped in turn, random actions."""
    envs = [make_eval_env(GAME) for _ in range(n_games)]
    rng = np.random.default_rng(0)
    for i, env in enumerate(envs):
        env.reset(seed=i)
    start = time.perf_counter()
    for _ in range(steps):
        for env in envs:
            _, _, terminated, truncated, _ = env.step(int(rng.integers(env.action_space.n)))
            if terminated or truncated:
                env.reset()
    elapsed = time.perf_counter() - start
    for env in envs:
        env.close()
    return n_games * steps / elapsed


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--threads", type=int, default=1, help="torch threads (1 is fastest on a small shared machine)")
    parser.add_argument("--demos", type=int, default=3000, help="demonstration samples to generate")
    parser.add_argument("--bc-steps", type=int, default=150)
    parser.add_argument("--games", type=int, default=8, help="games evaluated together")
    parser.add_argument("--eval-steps", type=int, default=400, help="steps per evaluated game (cap)")
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    print(f"Atari throughput, {GAME}, {args.threads} torch thread(s); agent steps = 4 emulator frames each")

    raw1 = raw_emulator(1, 1500)
    print(f"  raw emulator (AtariWrapper), 1 game       : {raw1:8.0f} steps/s  ({4 * raw1:.0f} emulator frames/s)")

    exp, which = expert()
    with tempfile.TemporaryDirectory(prefix="ccil-bench-atari-") as tmp:
        start = time.perf_counter()
        path = write_atari_demos(GAME, exp.act, args.demos, seed=0, path=Path(tmp) / "demos.parquet")
        gen = args.demos / (time.perf_counter() - start)
        print(f"  demonstration generation ({which:>13}): {gen:8.0f} samples/s  ({path.stat().st_size / args.demos:.0f} B/sample on disk)")
        start = time.perf_counter()
        demos = load_demos(path)
        print(f"  demonstration loading (Parquet, chunked)   : {len(demos) / (time.perf_counter() - start):8.0f} samples/s")

    config = BCConfig(steps=args.bc_steps, batch_size=64)
    models = {}
    for setting in ("original", "confounded"):
        result = train_atari_bc(demos, setting, n_actions=n_actions(GAME), config=config, seed=0)
        models[setting] = result.model
        print(f"  BC training, {setting:<10} (batch 64)      : {result.samples_per_second:8.0f} samples/s  (on [2, 32, 32] uint8)")

    start = time.perf_counter()
    policy = ImitatorPolicy(models["confounded"], "confounded")
    episodes = run_atari_episodes(GAME, policy, args.games, seed=0, max_steps=args.eval_steps, expert_view=False)
    steps = episodes.total_steps
    elapsed = time.perf_counter() - start
    raw = raw_emulator(args.games, 300)
    print(f"  imitator evaluation, {args.games} games batched       : {steps / elapsed:8.0f} steps/s  ({steps} steps, confounded: digit drawn each step)")
    print(f"  raw emulator, {args.games} games in turn              : {raw:8.0f} steps/s  -> evaluation at {100 * steps / elapsed / raw:.0f}% of the bare emulator")


if __name__ == "__main__":
    main()
