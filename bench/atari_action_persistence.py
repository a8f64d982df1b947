"""What the previous-action digit can teach an Atari imitator: how well the previous action alone predicts the next
one in the demonstrations, per game (issue 17, item 2).

For each game's stored pools (``results/demos/GAME/standard``: the diagnosis' seed-independent training pools and its
held-out pool), on the training pool's first N samples for each requested size:

- ``repeat``: the share of steps whose action equals the previous one;
- ``prior acc``: the held-out accuracy of always answering the training pool's most frequent action;
- ``prev acc``: the held-out accuracy of answering, for each previous action, the training pool's most frequent next
  action (the best any imitator reading the digit alone can do);
- ``H(a)`` and ``H(a | prev)``: the entropies (bits) of the held-out actions under the training pool's action
  frequencies and under its previous-to-next frequencies (add-one smoothed), i.e. the information the digit carries.

A confounded imitator's shortcut pays where ``prev acc`` is far above ``prior acc``. Reads only what a diagnosis
stored; no environment is run.

Run: .venv/bin/python bench/atari_action_persistence.py [RESULTS_ROOT] [--games pong,enduro] [--sizes 10000,50000]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq


def read_actions(path: Path, n: int | None = None) -> tuple[np.ndarray, np.ndarray]:
    table = pq.read_table(path, columns=["prev_action", "action"])
    # prev_action is stored as a one-float list (the action index; causalcore.data.demonstrations), action as an integer.
    prev = np.asarray(table.column("prev_action").combine_chunks().flatten().to_numpy(), dtype=np.int64)
    act = np.asarray(table.column("action").to_numpy(), dtype=np.int64)
    return (prev[:n], act[:n]) if n is not None else (prev, act)


def persistence(train: tuple[np.ndarray, np.ndarray], test: tuple[np.ndarray, np.ndarray], n_actions: int) -> dict:
    (p_tr, a_tr), (p_te, a_te) = train, test
    joint = np.ones((n_actions, n_actions))  # [prev, next], add-one smoothed
    np.add.at(joint, (p_tr, a_tr), 1)
    marginal = joint.sum(axis=0) / joint.sum()
    conditional = joint / joint.sum(axis=1, keepdims=True)
    return {
        "repeat": float((p_tr == a_tr).mean()),
        "prior acc": float((a_te == int(np.argmax(np.bincount(a_tr, minlength=n_actions)))).mean()),
        "prev acc": float((a_te == joint.argmax(axis=1)[p_te]).mean()),
        "H(a)": float(-np.log2(marginal[a_te]).mean()),
        "H(a | prev)": float(-np.log2(conditional[p_te, a_te]).mean()),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("root", nargs="?", default="results")
    parser.add_argument("--games", default="pong,enduro,upndown")
    parser.add_argument("--sizes", default="10000,50000")
    args = parser.parse_args()
    sizes = [int(s) for s in args.sizes.split(",")]
    print(f"{'game':8s} {'pool':34s} {'samples':>8s} {'repeat':>7s} {'prior acc':>9s} {'prev acc':>9s} {'H(a)':>6s} {'H(a | prev)':>11s}")
    for game in args.games.split(","):
        folder = Path(args.root) / "demos" / game / "standard"
        tests, trains = sorted(folder.glob("test-*.parquet")), sorted(folder.glob("train-*.parquet"))
        if not tests or not trains:
            print(f"{game:8s} no stored pools under {folder}")
            continue
        test = read_actions(tests[0])
        for path in trains:
            for n in sizes:
                train = read_actions(path, n)
                if len(train[0]) < n:
                    continue
                n_actions = int(max(train[0].max(), train[1].max(), test[0].max(), test[1].max())) + 1
                row = persistence(train, test, n_actions)
                print(f"{game:8s} {path.name[:34]:34s} {n:8d} {row['repeat']:7.3f} {row['prior acc']:9.3f} {row['prev acc']:9.3f} "
                      f"{row['H(a)']:6.2f} {row['H(a | prev)']:11.2f}")


if __name__ == "__main__":
    main()
