"""Does the imitator's view of the frames decide whether the digit confuses it? (thesis ch. 3, issue 17)

The diagnosis's imitator sees 32x32 frames averaged from the expert's 84x84 ones
(``cv2.INTER_AREA``), which dims Pong's ball to a quarter of its contrast
(``causalcore.envs.frame_views``). If the previous action helps the confounded
imitator because it stands in for what its faint frames hide, a view that keeps
the ball should help the original imitator more than the confounded one.

For each seed this writes one pool of the shipped expert's greedy demonstrations
(the diagnosis's games: same seeds, same held-out pool) carrying a second view of
every frame, then clones both settings on each asked view with the diagnosis's
Atari BC defaults (``causalcore.studies.defaults.bc_config``), and scores each
imitator by its held-out loss and its return over full games (the diagnosis's
evaluation seeds). The same network, the same samples, only the view differs.

Prints one row per (view, setting, seed), then mean and standard error over seeds
and the gap original - confounded per view; with ``--results`` also writes the
rows to Parquet.

Run: OMP_NUM_THREADS=1 .venv/bin/python bench/atari_imitator_view.py --game pong --samples 50000 --seeds 0,1,2 \
     --views 32area,32max [--pool-samples 50000] [--eval-episodes 10] [--results rows.parquet]
"""

from __future__ import annotations

import argparse
import hashlib
import tempfile
import time
from pathlib import Path

import numpy as np
import pandas as pd
import torch

from causalcore.data import seeds
from causalcore.data.atari_demos import in_view, write_atari_demos
from causalcore.data.demonstrations import Demonstrations, load_demos
from causalcore.data.experts import load_expert
from causalcore.data.paths import PROJECT_ROOT
from causalcore.envs.frame_views import IMITATOR_VIEW, frames_label, parse_view
from causalcore.studies.defaults import bc_config
from causalcore.studies.diagnosis import clone_and_score_atari
from causalcore.studies.statistics import standard_error

HELD_OUT_SAMPLES = 5000  # the diagnosis's held-out pool


def action_digest(demos: Demonstrations) -> str:
    """A short hash of the action column: equal to a stored diagnosis pool's when the games are the same."""
    return hashlib.sha256(np.ascontiguousarray(demos.action, dtype=np.int64).tobytes()).hexdigest()[:12]


def clone_in_view(args, train: Demonstrations, test: Demonstrations, view: tuple[int, str], setting: str, seed: int, bc) -> dict:
    """The diagnosis's clone-and-score of one setting on the states of one view, as a row."""
    start = time.perf_counter()
    score = clone_and_score_atari(args.game, setting, train, test, bc=bc, seed=seed, n_eval_episodes=args.eval_episodes,
                                  max_steps=args.max_steps, view=view)  # fmt: skip
    return dict(game=args.game, view=frames_label(view), setting=setting, seed=seed, n_demos=len(train),
                bc_steps=score.bc_steps, train_loss=score.train_loss, test_loss=score.test_loss,
                reward=score.reward, reward_std=score.reward_std,
                n_eval_episodes=args.eval_episodes, seconds=time.perf_counter() - start)  # fmt: skip


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--game", default="pong", choices=["pong", "enduro", "upndown"])
    parser.add_argument("--samples", type=int, default=50_000)
    parser.add_argument("--pool-samples", type=int, default=None,
                        help="write pools this large and clone on their first --samples (the diagnosis's nested sizes: its 10,000 are "
                             "the first of its 50,000-sample pool)")  # fmt: skip
    parser.add_argument("--seeds", default="0,1,2")
    parser.add_argument("--views", default="32area,32max", help="comma-separated: 32area (the imitator's own), 32max")
    parser.add_argument("--eval-episodes", type=int, default=10)
    parser.add_argument("--max-steps", type=int, default=27_000, help="agent steps per evaluation game at most")
    parser.add_argument("--bc-epochs", type=float, default=None, help="passes over the data (default: the diagnosis's)")
    parser.add_argument("--experts", default=str(PROJECT_ROOT / "experts"))
    parser.add_argument("--results", default=None, help="Parquet file for the rows")
    parser.add_argument("--threads", type=int, default=1)
    args = parser.parse_args()
    torch.set_num_threads(args.threads)

    views = [parse_view(v) for v in args.views.split(",")]
    for view in views:
        if view[0] != 32:
            raise SystemExit(f"the CNN imitator reads 32x32 states; {frames_label(view)} does not fit it")
    extra = next((v for v in views if v != IMITATOR_VIEW), None)
    if sum(v != IMITATOR_VIEW for v in views) > 1:
        raise SystemExit("one view besides the imitator's own per run: a pool carries one extra view")
    expert = load_expert(args.game, args.experts)
    bc = bc_config(args.game, None if args.bc_epochs is None else {"epochs": args.bc_epochs})
    pool = max(args.samples, args.pool_samples or 0)
    rows = []
    with tempfile.TemporaryDirectory(prefix="ccil-view-") as tmp:
        start = time.perf_counter()
        test_path = write_atari_demos(args.game, expert.act, HELD_OUT_SAMPLES, seed=seeds.HELD_OUT, path=Path(tmp) / "test.parquet", view=extra)
        test = load_demos(test_path)
        print(f"held-out pool: {len(test)} samples in {time.perf_counter() - start:.0f} s, actions {action_digest(test)}", flush=True)
        for seed in (int(s) for s in args.seeds.split(",")):
            start = time.perf_counter()
            path = write_atari_demos(args.game, expert.act, pool, seed=seed, path=Path(tmp) / f"train-{seed}.parquet", view=extra)
            train = load_demos(path, max_rows=args.samples)
            print(f"seed {seed}: {len(train)} samples in {time.perf_counter() - start:.0f} s, actions {action_digest(train)}", flush=True)
            for view in views:
                train_v, test_v = in_view(train, path, view), in_view(test, test_path, view)
                for setting in ("original", "confounded"):
                    row = clone_in_view(args, train_v, test_v, view, setting, seed, bc)
                    rows.append(row)
                    print(f"  {row['view']:<10} {setting:<10} seed {seed}: train loss {row['train_loss']:.4f}  held-out "
                          f"{row['test_loss']:.4f}  reward {row['reward']:6.1f} (std {row['reward_std']:.1f})  {row['seconds']:.0f} s", flush=True)  # fmt: skip
    table = pd.DataFrame(rows)
    if args.results:
        table.to_parquet(args.results, index=False)
    report(table)


def report(table: pd.DataFrame) -> None:
    print("\nmean (standard error) over seeds")
    for view, by_view in table.groupby("view", sort=False):
        rewards = {}
        for setting, rows in by_view.groupby("setting", sort=False):
            reward, loss = rows["reward"], rows["test_loss"]
            rewards[setting] = rows.set_index("seed")["reward"]
            print(f"  {view:<10} {setting:<10} reward {reward.mean():6.1f} ({standard_error(reward):.1f})  "
                  f"held-out loss {loss.mean():.4f} ({standard_error(loss):.4f})  {len(rows)} seeds")
        gap = (rewards["original"] - rewards["confounded"]).dropna()
        print(f"  {view:<10} gap original - confounded, paired by seed: {gap.mean():.1f} ({standard_error(gap):.1f})")


if __name__ == "__main__":
    main()
