"""Pong's object reader as the causal variables: its probe against the RAM, and BC over it in both settings (issue 18).

Per seed, on that seed's stored training pool with the 32x32 max-pooled view
(written by `ccil diagnose --env pong --imitator-view 32max`, so the same games
as the diagnosis rows):

- the probe: each object variable of ``causalcore.representation.objects``
  against its RAM coordinate, a linear fit on the pool's first games, R² on its
  last whole games (25% of the states, ``probes.held_out_split``), on the
  states where both the RAM and the reader have a ball; the digit's read-back
  exactness;
- BC over the reader's numbers at each size: the original setting (no digit
  drawn) and the confounded one (the digit drawn and read back), both on the
  all-ones graph, and the graph-conditional policy of the intervention study
  (uniform graphs over the five objects, eq. 4.1) on the confounded samples,
  played on the true graph (the digit dropped) and on the all-ones graph. Each
  plays ``--games`` full games from the same starts (common random numbers).

``--inputs`` instead asks what the expert's movement (up, down or stay: Pong's six actions
fold into three) depends on: an MLP of the same size per input, fitted on the
first ``--sizes`` samples of a pool and scored on the held-out set, for the
objects' positions alone (the first reader's numbers), the objects with their
extents and the ball's cells, those with the two scores (RAM bytes 13 and 14,
an oracle) or with the score band's pixels, the reader's numbers (objects and
each score's brightness), the field's pixels (rows 6-28 of both frames) and every pixel.

Run (one at a time, the machine is shared; pools from the diagnosis sweep):
  OMP_NUM_THREADS=1 nice -n 5 .venv/bin/python bench/pong_objects.py --pools results/demos/pong/standard \
      --sizes 25000,50000 --seeds 0,1,2,3,4 --games 10 --out /tmp/pong_objects.parquet
  OMP_NUM_THREADS=1 nice -n 5 .venv/bin/python bench/pong_objects.py --pools results/demos/pong/standard \
      --inputs --sizes 50000 --seeds 0 --out /tmp/pong_inputs.parquet
"""

from __future__ import annotations

import argparse
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import pandas as pd
import torch

from causalcore.data.atari_demos import load_ram, load_view
from causalcore.data.demonstrations import load_demos
from causalcore.envs.atari_ram import object_coordinates
from causalcore.imitation.bc import BCConfig, graph_conditional, train_bc
from causalcore.representation.latents import LatentAtari, latent_demos, latent_states
from causalcore.representation.objects import (
    OBJECTS,
    VIEW,
    PongObjects,
    object_of,
    true_object_graph,
    variable_names,
)
from causalcore.representation.probes import held_out_split, r2_score, ridge_fit
from causalcore.search.suspects import SuspectSubsets

N_ACTIONS = 6
EVAL_SEED = 777_000  # the games' starts, the same for every policy and seed


def pool_path(pools: Path, seed: int, size: int) -> Path:
    """The pool the diagnosis rows of that seed were cloned from (sizes are its prefixes)."""
    found = sorted(pools.glob(f"train-seed{seed}-n{size}-*-view32max.parquet"))
    if len(found) != 1:
        raise SystemExit(f"{pools}: {len(found)} 32max training pools of seed {seed} and size {size}; "
                         "run ccil diagnose --env pong --imitator-view 32max with that largest size first")
    return found[0]


def probe(reader: PongObjects, path: Path, n: int) -> dict:
    demos = load_demos(path, max_rows=n)
    states, ram = load_view(path, *VIEW, max_rows=n), load_ram(path, max_rows=n)
    z = latent_demos(demos, reader, setting="confounded", n_actions=N_ACTIONS, states=states).obs
    names = variable_names()
    train, test = held_out_split(demos.episode)
    has_ball = z[:, names.index("ball_present")] > 0
    out = {"digit_exact": float(np.mean(np.rint(z[:, -1] * N_ACTIONS - 1) == demos.prev_action[:, 0]))}
    for name, (coordinate, present) in object_coordinates("pong", ram).items():
        ok = present.astype(bool) & (has_ball if name.startswith("ball") else True)
        x = z[:, names.index(name), None]
        fit = ridge_fit(x[train & ok], coordinate[train & ok])
        out[f"r2_{name}"] = r2_score(coordinate[test & ok], fit.predict(x[test & ok]))
    return out


def returns(reader: PongObjects, model, setting: str, graph, games: int) -> float:
    game = LatentAtari("pong", reader, setting=setting, view=VIEW)
    return float(game.run(game.policy(model, graph), games, EVAL_SEED).returns.mean())


def clone(reader: PongObjects, path: Path, n: int, seed: int, games: int, epochs: float, suspects: tuple[int, ...] | None = None) -> list[dict]:
    demos = load_demos(path, max_rows=n)
    states = load_view(path, *VIEW, max_rows=n)
    config = BCConfig(hidden=256, batch_size=128, epochs=epochs)
    rows = []
    # Each setting's variables once: the two confounded fits read the same ones.
    variables = {setting: latent_states(latent_demos(demos, reader, setting=setting, n_actions=N_ACTIONS, states=states))
                 for setting in ("original", "confounded")}
    fits = [("original", "all-ones"), ("confounded", "all-ones"), ("confounded", "uniform")]
    if suspects is not None:  # the network trained on the suspects' subsets alone, as the study's --suspect does
        fits = [("confounded", "suspects " + ",".join(OBJECTS[i] for i in suspects))]
    for setting, graphs in fits:
        z = variables[setting]
        started = time.perf_counter()
        trained_on = config if graphs == "all-ones" else graph_conditional(config)
        if suspects is not None:
            trained_on = replace(trained_on, graphs="listed", listed=SuspectSubsets(len(OBJECTS), suspects).bit_strings(), keep=None)
        fit = train_bc(z, demos.action, discrete=True, n_actions=N_ACTIONS, seed=seed, episodes=demos.episode, groups=reader.groups,
                       config=trained_on)
        seconds = time.perf_counter() - started
        played = {"all-ones": None} if graphs == "all-ones" else {"all-ones": None, "true": true_object_graph()}
        for graph_name, graph in played.items():
            started = time.perf_counter()
            rows.append(dict(seed=seed, n=n, setting=setting, trained_on=graphs, played_on=graph_name, train_loss=fit.train_loss,
                             reward=returns(reader, fit.model, setting, graph, games), fit_s=seconds, play_s=time.perf_counter() - started))
            print(rows[-1], flush=True)
    return rows


MOVEMENT = np.array([0, 0, 1, 2, 1, 2])  # NOOP, FIRE -> stay; RIGHT, RIGHTFIRE -> up; LEFT, LEFTFIRE -> down


def movement_accuracy(x: np.ndarray, y: np.ndarray, x_test: np.ndarray, y_test: np.ndarray, epochs: int, seed: int) -> dict:
    """Held-out accuracy and loss of a 2x256 MLP (standardized inputs, Adam 1e-3, batch 128) predicting the movement."""
    mean, std = x.mean(0), x.std(0) + 1e-6
    xs, xt = (torch.tensor((a - mean) / std, dtype=torch.float32) for a in (x, x_test))
    ys, yt = torch.tensor(MOVEMENT[y]), torch.tensor(MOVEMENT[y_test])
    torch.manual_seed(seed)
    net = torch.nn.Sequential(torch.nn.Linear(x.shape[1], 256), torch.nn.ReLU(), torch.nn.Linear(256, 256), torch.nn.ReLU(), torch.nn.Linear(256, 3))
    optimizer = torch.optim.Adam(net.parameters(), 1e-3)
    for _ in range(epochs):
        for idx in torch.randperm(len(xs)).split(128):
            loss = torch.nn.functional.cross_entropy(net(xs[idx]), ys[idx])
            optimizer.zero_grad()
            loss.backward()
            optimizer.step()
    with torch.no_grad():
        logits = net(xt)
        return {"test_accuracy": float((logits.argmax(1) == yt).float().mean()), "test_loss": float(torch.nn.functional.cross_entropy(logits, yt)),
                "train_accuracy": float((net(xs).argmax(1) == ys).float().mean())}


POSITIONS = ("ball_x", "ball_y", "ball_present", "player_y", "enemy_y")  # the first reader's numbers (positions alone)


def inputs_check(reader: PongObjects, pools: Path, path: Path, n: int, seed: int, epochs: int) -> list[dict]:
    test_path = next(iter(sorted(pools.glob("test-*-view32max.parquet"))))
    names = variable_names()
    positions = [names.index(f"{prefix}{v}") for prefix in ("prev_", "") for v in POSITIONS]
    frame_objects = [i for i, name in enumerate(names) if object_of(name) in ("ball", "player", "enemy")]
    sets = {}
    for name, p, rows in (("train", path, n), ("test", test_path, None)):
        demos = load_demos(p, max_rows=rows)
        states, ram = load_view(p, *VIEW, max_rows=rows), load_ram(p, max_rows=rows).astype(np.float32)
        z = latent_demos(demos, reader, setting="original", n_actions=N_ACTIONS, states=states).obs[:, :-1]  # no digit drawn
        pixels = states.astype(np.float32) / 255
        sets[name] = (demos.action, {
            "object positions": z[:, positions],
            "objects (positions, extents, ball's cells)": z[:, frame_objects],
            "objects + scores (RAM bytes 13, 14: an oracle)": np.c_[z[:, frame_objects], ram[:, [13, 14]]],
            "objects + the score band's pixels": np.c_[z[:, frame_objects], pixels[:, 1, 0:3, 4:].reshape(len(pixels), -1)],
            "the reader (objects + each score's brightness)": z,
            "field pixels": pixels[:, :, 6:29].reshape(len(pixels), -1),
            "all pixels": pixels.reshape(len(pixels), -1),
        })  # fmt: skip
    (y, train), (y_test, test) = sets["train"], sets["test"]
    rows = []
    for name in train:
        rows.append({"seed": seed, "n": n, "inputs": name, **movement_accuracy(train[name], y, test[name], y_test, epochs, seed)})
        print(rows[-1], flush=True)
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--pools", type=Path, default=Path("results/demos/pong/standard"))
    parser.add_argument("--pool-size", type=int, default=100_000, help="the largest size of the diagnosis sweep whose pools to read")
    parser.add_argument("--sizes", default="25000,50000")
    parser.add_argument("--seeds", default="0,1,2,3,4")
    parser.add_argument("--games", type=int, default=10)
    parser.add_argument("--epochs", type=float, default=30.0, help="passes over the samples per BC fit")
    parser.add_argument("--probe-states", type=int, default=30_000)
    parser.add_argument("--inputs", action="store_true", help="what the expert's movement depends on, instead of the games")
    parser.add_argument("--suspects", default=None, help="object indices (0 ball .. 4 digit), comma-separated: instead of the three "
                        "fits, the graph-conditional network trained on these objects' subsets alone (the others kept), as --suspect does")
    parser.add_argument("--out", type=Path, required=True)
    args = parser.parse_args()
    torch.set_num_threads(1)
    reader = PongObjects(N_ACTIONS)
    sizes, seeds = [int(s) for s in args.sizes.split(",")], [int(s) for s in args.seeds.split(",")]
    suspects = None if args.suspects is None else tuple(int(i) for i in args.suspects.split(","))
    if args.inputs:
        rows = [r for seed in seeds for n in sizes for r in inputs_check(reader, args.pools, pool_path(args.pools, seed, args.pool_size), n, seed, 15)]
        pd.DataFrame(rows).to_parquet(args.out)
        print(pd.DataFrame(rows).groupby("inputs")[["test_accuracy", "test_loss", "train_accuracy"]].agg(["mean", "sem"]).round(3).to_string())
        return
    probes, rows = [], []
    for seed in seeds:
        path = pool_path(args.pools, seed, args.pool_size)
        probes.append({"seed": seed, "pool": path.name, **probe(reader, path, args.probe_states)})
        print(probes[-1], flush=True)
        for n in sizes:
            rows.extend(clone(reader, path, n, seed, args.games, args.epochs, suspects))
            pd.DataFrame(rows).to_parquet(args.out)
    pd.DataFrame(probes).to_parquet(args.out.with_suffix(".probe.parquet"))
    print(pd.DataFrame(probes).describe().loc[["mean", "std", "min"]].round(3).to_string())
    table = pd.DataFrame(rows).groupby(["n", "setting", "trained_on", "played_on"]).reward.agg(["mean", "sem", "count"])
    print(table.round(2).to_string())


if __name__ == "__main__":
    main()
