"""How far has an Atari expert got? Evaluate the newest checkpoint while training runs.

Loads the newest ``ckpt_<N>_steps.zip`` under ``checkpoints/<game>/`` (the
folder ``ccil expert train --env <game>`` writes; an archive still being
written is skipped for the one before it) and plays full games with it under
the evaluation protocol of the manifest (SB3 AtariWrapper, unclipped rewards,
no life-loss resets, 4 stacked frames, greedy actions).

Run: .venv/bin/python bench/atari_expert_status.py --game pong [--episodes 10] [--max-steps 27000]

It runs on 1 torch thread by default: next to a training run on a small
machine, more threads fight over the cores and are many times slower.
"""

from __future__ import annotations

import argparse
import re
import sys
import time
from pathlib import Path

import numpy as np
import torch

from causalcore.data.experts import Expert
from causalcore.data.paths import PROJECT_ROOT
from causalcore.envs.atari import MAX_EPISODE_STEPS
from causalcore.envs.atari_rollout import evaluate_atari_expert
from causalcore.envs.environments import REGISTRY


def checkpoints(folder: Path) -> list[tuple[int, Path]]:
    """(steps, path) of every checkpoint, newest first."""
    found = []
    for path in folder.glob("ckpt_*_steps.zip"):
        match = re.fullmatch(r"ckpt_(\d+)_steps\.zip", path.name)
        if match:
            found.append((int(match.group(1)), path))
    return sorted(found, reverse=True)


def load_newest(folder: Path):
    from stable_baselines3 import PPO

    for steps, path in checkpoints(folder):
        try:
            return steps, path, PPO.load(str(path), device="cpu")
        except Exception as exc:  # a zip still being written by the trainer
            print(f"skipping {path.name}: {type(exc).__name__}: {str(exc)[:80]}", file=sys.stderr)
    return None


def main(argv: list[str] | None = None) -> int:
    games = sorted(name for name, spec in REGISTRY.items() if spec.state == "image")
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--game", default="pong", choices=games)
    parser.add_argument("--checkpoints", default=None, help="checkpoint folder (default: checkpoints/GAME)")
    parser.add_argument("--episodes", type=int, default=10, help="full games to play (the manifest uses 30)")
    parser.add_argument("--max-steps", type=int, default=MAX_EPISODE_STEPS, help="agent steps per game at most")
    parser.add_argument("--seed", type=int, default=10_000)
    parser.add_argument("--threads", type=int, default=1, help="torch threads")
    args = parser.parse_args(argv)
    if args.episodes <= 0 or args.max_steps <= 0 or args.threads <= 0:
        parser.error("--episodes, --max-steps and --threads must be positive")
    torch.set_num_threads(args.threads)
    folder = Path(args.checkpoints) if args.checkpoints else PROJECT_ROOT / "checkpoints" / args.game
    newest = load_newest(folder)
    if newest is None:
        print(f"{args.game}: no readable checkpoint in {folder} yet (ckpt_<N>_steps.zip)", file=sys.stderr)
        return 1
    steps, path, model = newest
    start = time.perf_counter()
    episodes = evaluate_atari_expert(Expert(env=args.game, model=model), args.episodes, args.seed, max_steps=args.max_steps)
    wall = time.perf_counter() - start
    capped = int(np.sum(episodes.lengths >= args.max_steps))
    print(
        f"{args.game} {path.name}: {steps} steps, return {episodes.returns.mean():.1f} ± {episodes.returns.std():.1f} "
        f"(std over {args.episodes} full games; min {episodes.returns.min():.0f}, max {episodes.returns.max():.0f}; "
        f"mean length {episodes.lengths.mean():.0f} steps{f', {capped} capped at {args.max_steps}' if capped else ''}; "
        f"{wall:.0f} s)"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
