"""The ``ccil mdp`` subcommand: the confusing MDP of chapter 2 (Fig 2.5, 2.6), and ``ccil results mdp``."""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from flows.api_server import prefect_api
from flows.cli import OUT, UsageError, check_results_root

# Imitators whose nearest grid point ``ccil results mdp`` reports.
LANDMARKS = {"expert-like (10, 0)": (10.0, 0.0), "confused (-8, 10)": (-8.0, 10.0), "light follower (0, 10)": (0.0, 10.0)}


def register(sub: argparse._SubParsersAction) -> None:
    mdp = sub.add_parser(
        "mdp", parents=[OUT],
        help="the confusing MDP of chapter 2, solved exactly: grid table, Fig 2.6 and Fig 2.5",
        description="Without --alpha/--beta: run the confusing-mdp flow over a grid of imitators "
        "sigmoid(alpha P + beta L). With --alpha A --beta B: print the three numbers of one imitator.",
    )
    mdp.add_argument("--resolution", type=int, default=None, help="grid points per side (default 101)")
    mdp.add_argument("--range", dest="half_range", type=float, default=None, help="grid over [-R, R]^2 (default 10)")
    mdp.add_argument("--flip-prob", type=float, default=0.01, help="probability that the person appears/disappears per step (default 0.01)")
    mdp.add_argument("--alpha", type=float, default=None, help="one imitator's person parameter (inf allowed)")
    mdp.add_argument("--beta", type=float, default=None, help="one imitator's brake-light parameter")
    mdp.add_argument("--seed", type=int, default=0, help="seed of the sampled Fig 2.5 trajectories")
    mdp.set_defaults(handler=run_mdp)


def run_mdp(args) -> int:
    from causalcore.envs.confusing_mdp import ConfusingMDP, check_grid

    mdp = ConfusingMDP(flip_prob=args.flip_prob)  # one-line ValueError on a bad flip probability
    if (args.alpha is None) != (args.beta is None):
        raise UsageError("give both --alpha and --beta (one imitator), or neither (the grid)")
    if args.alpha is not None:
        if args.resolution is not None or args.half_range is not None:
            raise UsageError("--alpha/--beta evaluate one imitator; --resolution and --range belong to the grid")
        return print_one_imitator(mdp, args.alpha, args.beta)

    resolution = 101 if args.resolution is None else args.resolution
    half_range = 10.0 if args.half_range is None else args.half_range
    check_grid(resolution, half_range)
    from causalcore.data.paths import results_root

    root = check_results_root(results_root(args.out))
    from flows.mdp import confusing_mdp_flow

    started = time.perf_counter()
    with prefect_api():
        result = confusing_mdp_flow(resolution=resolution, half_range=half_range, flip_prob=mdp.flip_prob, seed=args.seed, out=str(root))
    print(f"\n{'imitator':<22}{'demo accuracy':>15}{'roll-out accuracy':>19}{'reward/step':>13}")
    for r in result["summary"]:
        print(f"{r['imitator']:<22}{100 * r['demo_accuracy']:>14.2f}%{100 * r['rollout_accuracy']:>18.2f}%{r['reward']:>13.3f}")
    print(f"\ntable:   {result['grid']} ({result['rows']} imitators)")
    for figure in result["figures"]:
        print(f"figure:  {figure}")
    print(f"wall time: {time.perf_counter() - started:.1f} s")
    return 0


def print_one_imitator(mdp, alpha: float, beta: float) -> int:
    from causalcore.envs.confusing_mdp import evaluate

    metrics = evaluate(mdp, alpha, beta)
    print(f"imitator sigmoid({alpha:g} P + {beta:g} L), flip probability {mdp.flip_prob:g}, exact stationary values:")
    print(f"  demo accuracy      {100 * float(metrics.demo_accuracy):.4f}%")
    print(f"  roll-out accuracy  {100 * float(metrics.rollout_accuracy):.4f}%")
    print(f"  reward per step    {float(metrics.reward):.4f}")
    return 0


def print_mdp_results(root: str | Path) -> None:
    """``ccil results mdp``: the stored grid at a few landmark imitators (nearest grid point), its worst, its confused share."""
    from causalcore.data.tables import read_table
    from causalcore.envs.confusing_mdp import (
        CONFUSED_DEMO_MIN,
        CONFUSED_ROLLOUT_MAX,
        causally_confused,
    )

    root = Path(root)
    grid = read_table("confusing_mdp", root / "confusing_mdp")
    if grid.empty:
        raise UsageError(f"no confusing_mdp grid under {root}; run `ccil mdp --out {root}` first")
    n_alpha, n_beta = grid.alpha.nunique(), grid.beta.nunique()
    print(f"confusing MDP grid: {len(grid)} imitators ({n_alpha} x {n_beta}), "
          f"alpha in [{grid.alpha.min():g}, {grid.alpha.max():g}], beta in [{grid.beta.min():g}, {grid.beta.max():g}]")
    print(f"\n{'imitator':<26}{'alpha':>8}{'beta':>8}{'demo acc.':>11}{'roll-out acc.':>15}{'reward/step':>13}")
    picks = {name: ((grid.alpha - a) ** 2 + (grid.beta - b) ** 2).idxmin() for name, (a, b) in LANDMARKS.items()}
    picks["worst reward on the grid"] = grid.reward.idxmin()
    picks["best reward on the grid"] = grid.reward.idxmax()
    for name, index in picks.items():
        r = grid.loc[index]
        print(f"{name:<26}{r.alpha:>8.2f}{r.beta:>8.2f}{100 * r.demo_accuracy:>10.2f}%{100 * r.rollout_accuracy:>14.2f}%{r.reward:>13.3f}")
    confused = causally_confused(grid.demo_accuracy, grid.rollout_accuracy)
    print(f"\ncausally confused (demo accuracy >= {100 * CONFUSED_DEMO_MIN:g}%, roll-out accuracy <= "
          f"{100 * CONFUSED_ROLLOUT_MAX:g}%): {100 * confused.mean():.1f}% of the grid")
