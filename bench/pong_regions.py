"""Pong's suspects as regions of the frame (issue 18): the graph-conditional CNN over the score band and the
digit's patch (``causalcore.imitation.region_cnn``), against BC on the same frames in both settings.

Per seed, on 32x32 max-pooled frames (the view where `ccil diagnose --imitator-view 32max` finds Pong's
confusion, at 25,000 and 50,000 samples):

- a training pool of ``--size`` samples (the expert's greedy games from that seed) and the held-out set,
  written into ``--pools`` unless already there;
- BC original and BC confounded: the CNN imitator with Pong's BC settings, as the diagnosis trains it;
- the region network, trained with the same settings (``--region-epochs``: other passes over the data) on the
  confounded states, each sample under one of the four graphs over (score, digit), drawn uniformly; its training and held-out
  losses and its reward on each graph.

Every policy of a seed plays the same ``--games`` full games (the diagnosis's evaluation seeds). The true graph
keeps the score and drops the digit (10); 11 is plain BC confounded's input, 00 drops both.

Run (one job at a time, the machine has 2 cores):
  OMP_NUM_THREADS=1 .venv/bin/python bench/pong_regions.py --size 25000 --seeds 0,1,2 --games 10 \
      --pools /tmp/pong_region_pools --out /tmp/pong_regions.parquet
"""

from __future__ import annotations

import argparse
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import pandas as pd

from causalcore.data import experts as core_experts
from causalcore.data.atari_demos import in_view, write_atari_demos
from causalcore.data.collection import demonstrator_policy
from causalcore.data.demonstrations import load_demos
from causalcore.data.paths import experts_dir
from causalcore.data.seeds import HELD_OUT
from causalcore.envs.atari_rollout import run_atari_episodes
from causalcore.imitation.region_cnn import RegionGraphPolicy, region_dataset_loss, train_region_bc
from causalcore.representation.regions import pong_regions, region_graphs
from causalcore.studies.defaults import bc_config
from causalcore.studies.diagnosis import clone_and_score_atari, eval_seed

VIEW = (32, "max")
N_TEST = 5000


def pool(folder: Path, role: str, seed: int, n: int) -> Path:
    """The expert's demonstrations (with the max-pooled view stored beside), generated once.

    The diagnosis's pool of a seed is this call with ``n`` its sweep's largest size (``tasks.demos``): a
    dataset is the pool's first samples, and a smaller pool's games are not those (games are written as they
    finish, and fewer are started), so ``--pool-size`` 200000 gives the datasets of the 32max diagnosis.
    """
    path = folder / f"{role}-seed{seed}-n{n}-view32max.parquet"
    if not path.exists():
        folder.mkdir(parents=True, exist_ok=True)
        act = demonstrator_policy(core_experts.load_expert("pong", str(experts_dir())), "greedy", seed)
        write_atari_demos("pong", act, n, seed=seed, path=str(path), start="standard", view=VIEW)
    return path


def one_seed(seed: int, size: int, games: int, folder: Path, region_epochs: float | None = None, *, pool_size: int | None = None,
             with_bc: bool = True, train_graphs: np.ndarray | None = None) -> list[dict]:
    train_path, test_path = pool(folder, "train", seed, pool_size or size), pool(folder, "test", HELD_OUT, N_TEST)
    train = in_view(load_demos(train_path, max_rows=size), train_path, VIEW)
    test = in_view(load_demos(test_path), test_path, VIEW)
    bc = bc_config("pong")
    rows = []
    for setting in ("original", "confounded") if with_bc else ():
        start = time.perf_counter()
        score = clone_and_score_atari("pong", setting, train, test, bc=bc, seed=seed, n_eval_episodes=games, view=VIEW)
        rows.append(dict(seed=seed, n_demos=size, policy=f"BC {setting}", graph="", epochs=score.bc_epochs, train_loss=score.train_loss,
                         test_loss=score.test_loss, reward=score.reward,
                         seconds=time.perf_counter() - start))
        print(rows[-1], flush=True)
    start = time.perf_counter()
    regions, graphs = pong_regions(6), region_graphs()
    region_bc = bc if region_epochs is None else replace(bc, epochs=region_epochs)
    model = train_region_bc(train.obs, train.prev_action[:, 0], train.action, n_actions=6, regions=regions,
                            graphs=graphs if train_graphs is None else train_graphs, config=region_bc, seed=seed)
    trained = time.perf_counter() - start
    for graph in graphs:
        start = time.perf_counter()
        returns = run_atari_episodes("pong", RegionGraphPolicy(model, graph), games, eval_seed(seed), expert_view=False, view=VIEW).returns
        bits = "".join(str(int(b)) for b in graph)
        rows.append(dict(seed=seed, n_demos=size, policy="regions", graph=bits, epochs=region_bc.epochs,
                         train_loss=region_dataset_loss(model, train.obs, train.prev_action[:, 0], train.action, graph),
                         test_loss=region_dataset_loss(model, test.obs, test.prev_action[:, 0], test.action, graph),
                         reward=float(np.mean(returns)), seconds=time.perf_counter() - start + (trained if bits == "00" else 0.0)))
        print(rows[-1], flush=True)
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--size", type=int, default=25000)
    parser.add_argument("--seeds", default="0,1,2")
    parser.add_argument("--games", type=int, default=10)
    parser.add_argument("--pools", type=Path, default=Path("/tmp/pong_region_pools"))
    parser.add_argument("--out", type=Path, default=None)
    parser.add_argument("--pool-size", type=int, default=None,
                        help="draw each seed's pool this large and train on its first --size samples (the diagnosis's datasets: its largest size)")
    parser.add_argument("--no-bc", action="store_true", help="skip BC (its levels are the diagnosis's rows on the same datasets)")
    parser.add_argument("--region-epochs", type=float, default=None, help="the region network's passes over the data (default: BC's, 30)")
    parser.add_argument("--train-graphs", default=None, metavar="BITS,...",
                        help="the graphs the region network trains under, drawn uniformly from this list (repeat one to draw it more "
                             "often: 11,11,11,01,01,01,10,00 keeps the digit on 3 samples in 4); default: each of the four once")
    args = parser.parse_args()
    train_graphs = None if args.train_graphs is None else np.array([[float(b) for b in g] for g in args.train_graphs.split(",")], dtype=np.float32)
    rows = [row for seed in (int(s) for s in args.seeds.split(",")) for row in one_seed(seed, args.size, args.games, args.pools, args.region_epochs,
                                                                                  pool_size=args.pool_size, with_bc=not args.no_bc,
                                                                                  train_graphs=train_graphs)]
    df = pd.DataFrame(rows)
    if args.out is not None:
        df.to_parquet(args.out)
    table = df.assign(name=df.policy + np.where(df.graph == "", "", " " + df.graph)).pivot_table(index="name", columns="seed", values="reward")
    table["mean"], table["s.e."] = table.mean(axis=1), table.std(axis=1, ddof=1) / np.sqrt(table.shape[1])
    print(table.round(2).to_string())


if __name__ == "__main__":
    main()
