"""``ccil compare``: every method of one environment in one table (chapter 5)."""

from __future__ import annotations

import argparse
import time

from flows.cli.common import OUT, STUDY_ENV, UsageError, positive_int, results_root_of
from flows.report import print_comparison


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("compare", parents=[OUT, STUDY_ENV], help="compare every method on one environment: reward, episodes, queries, graph")
    p.add_argument("--n-demos", type=positive_int, default=None, help="demonstrations of the runs to compare (default: the study's)")
    p.add_argument("--suspect", default=None, metavar="VARS",
                   help="the study whose searches ran over these suspects, as `ccil intervene --suspect` names them (default: the environment's)")
    p.add_argument("--representation", choices=["vae", "objects", "regions"], default=None,
                   help="Atari: the study over these variables, as `ccil intervene --representation` (default: vae); over the objects "
                        "the BC lines are BC over the objects, over the regions the CNN on the max-pooled frames they lie on")
    p.add_argument("--pool-size", type=positive_int, default=None, metavar="N",
                   help="Atari: the study on the first --n-demos samples of N-sample draws, as `ccil intervene --pool-size` (default: "
                        "draws of the study's own size)")
    p.set_defaults(handler=run_compare)


def run_compare(args) -> int:
    from causalcore.envs.environments import get_spec
    from flows.api_server import prefect_api
    from flows.compare import compare_flow

    spec = get_spec(args.env)
    if args.pool_size is not None and spec.state != "image":
        raise UsageError(f"--pool-size applies to Atari games (pong, enduro, upndown), not {spec.name}")
    if args.representation is not None and spec.state != "image":
        raise UsageError(f"--representation applies to Atari games (pong, enduro, upndown), not {spec.name}")
    if args.suspect is not None:
        from causalcore.studies.comparison import study_suspects_label

        try:
            study_suspects_label(spec.name, args.suspect, args.representation or "vae")
        except ValueError as exc:
            raise UsageError(str(exc)) from None
    root = results_root_of(args, must_exist=True)
    started = time.perf_counter()
    with prefect_api():
        result = compare_flow(env=spec.name, out=str(root), n_demos=args.n_demos, suspects=args.suspect, representation=args.representation,
                              pool_size=args.pool_size)
    print_comparison(result, time.perf_counter() - started)
    return 0
