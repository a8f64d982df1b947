"""``ccil reliance``: does each confounded Atari imitator of a stored diagnosis act on the drawn previous action?"""

from __future__ import annotations

import argparse
import time

from flows.cli.common import EXPERTS, OUT, positive_int, results_root_of
from flows.report import print_reliance_run


def register(sub: argparse._SubParsersAction) -> None:
    reliance = sub.add_parser(
        "reliance", parents=[OUT, EXPERTS],
        help="the previous action's digit swapped on held-out states: does each stored confounded Atari imitator follow it?",
    )
    reliance.add_argument("--env", default="pong", help="pong, enduro or upndown (a stored diagnosis of it)")
    reliance.add_argument("--states", type=positive_int, default=2000, help="held-out states per imitator")
    reliance.add_argument("--imitator-view", default="", metavar="VIEW",
                          help="the imitators of a `ccil diagnose --imitator-view VIEW` run (32max; default: those on their own frames)")
    reliance.set_defaults(handler=run_reliance)


def run_reliance(args) -> int:
    from causalcore.data.paths import experts_dir
    from causalcore.studies.diagnosis import imitator_view_name
    from flows.api_server import prefect_api
    from flows.reliance import (
        check_reliance,
        held_out_pool,
        reliance_flow,
        reliance_table_path,
        stored_pairs,
    )

    spec = check_reliance(args.env, args.states)
    view = imitator_view_name(spec.name, args.imitator_view)
    root = results_root_of(args, must_exist=True)
    # Before any flow starts, one line if the diagnosis stored nothing to score.
    test = held_out_pool(root, spec.name, str(experts_dir(args.experts)), view)
    stored_pairs(root, spec.name, view)
    started = time.perf_counter()
    with prefect_api():
        rows = reliance_flow(env=spec.name, n_states=args.states, out=str(root), experts=str(experts_dir(args.experts)), test_path=test,
                             imitator_view=view)
    print_reliance_run(spec.name, rows, reliance_table_path(root, spec.name, view), time.perf_counter() - started)
    return 0
