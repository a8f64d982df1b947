"""Subcommand ``ccil compare``: every method of one environment in one table (chapter 5)."""

from __future__ import annotations

import argparse
import time

from flows.api_server import prefect_api
from flows.cli import OUT, check_results_root, positive_int

STUDY_ENVS = ("mountaincar", "hopper", "pong", "enduro", "upndown")


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("compare", parents=[OUT], help="compare every method on one environment: reward, episodes, queries, graph")
    p.add_argument("--env", default="mountaincar", help=f"{', '.join(STUDY_ENVS)} or gym:ENV_ID")
    p.add_argument("--n-demos", type=positive_int, default=None, help="demonstrations of the runs to compare (default: the study's)")
    p.set_defaults(handler=run_compare)


def run_compare(args) -> int:
    from causalcore.data.paths import results_root
    from causalcore.envs.environments import get_spec

    spec = get_spec(args.env)
    root = check_results_root(results_root(args.out), must_exist=True)
    from flows.compare import compare_flow

    started = time.perf_counter()
    with prefect_api():
        result = compare_flow(env=spec.name, out=str(root), n_demos=args.n_demos)
    print()
    print(result["markdown"])
    print(f"\n{result['found']} of {result['methods']} methods found; table: {result['parquet']}, {result['markdown_path']}")
    print(f"wall time: {time.perf_counter() - started:.1f} s")
    return 0
