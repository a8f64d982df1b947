"""``ccil mdp``: the confusing MDP of chapter 2 (Fig 2.5, 2.6), solved exactly."""

from __future__ import annotations

import argparse
import time

from flows.cli.common import OUT, UsageError, results_root_of
from flows.report import print_mdp_run, print_one_imitator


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
    root = results_root_of(args)
    from flows.api_server import prefect_api
    from flows.mdp import confusing_mdp_flow

    started = time.perf_counter()
    with prefect_api():
        result = confusing_mdp_flow(resolution=resolution, half_range=half_range, flip_prob=mdp.flip_prob, seed=args.seed, out=str(root))
    print_mdp_run(result, time.perf_counter() - started)
    return 0
