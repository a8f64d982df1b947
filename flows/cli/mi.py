"""``ccil mi``: the mutual-information diagnosis (thesis Table 4.1)."""

from __future__ import annotations

import argparse
import time

from flows.cli.common import DEMONSTRATOR, EXPERTS, OUT, START, positive_int, results_root_of
from flows.report import print_mi_run


def register(sub: argparse._SubParsersAction) -> None:
    mi = sub.add_parser("mi", parents=[OUT, EXPERTS, START, DEMONSTRATOR], help="mutual information of each confounded state variable with the action (Table 4.1)")
    mi.add_argument("--env", default="mountaincar", help="mountaincar, hopper, gym:ENV_ID (vector states), or an Atari game (its previous action's row)")
    mi.add_argument("--samples", type=positive_int, default=10_000, help="expert demonstrations (samples) to estimate from")
    mi.add_argument("--k", type=positive_int, default=3, help="nearest neighbours of the estimator (vector states)")
    mi.add_argument("--seed", type=int, default=0, help="seed of the demonstration episodes")
    mi.set_defaults(handler=run_mi)


def run_mi(args) -> int:
    from causalcore.data.experts import verify_expert
    from causalcore.data.paths import experts_dir
    from causalcore.envs.environments import get_spec
    from flows.api_server import prefect_api
    from flows.mutual_information import check_mi_study, mi_table_path, mutual_information_flow

    spec = get_spec(args.env)
    demonstrator = check_mi_study(spec.name, args.samples, args.k, args.demonstrator)
    verify_expert(spec.name, experts_dir(args.experts))
    root = results_root_of(args)
    started = time.perf_counter()
    with prefect_api():
        rows = mutual_information_flow(
            env=spec.name, n_samples=args.samples, k=args.k, seed=args.seed, start=args.start,
            out=str(root), experts=str(experts_dir(args.experts)), demonstrator=demonstrator,
        )
    print_mi_run(spec.name, demonstrator, args.samples, args.k, rows, mi_table_path(root, spec.name, demonstrator), time.perf_counter() - started)
    return 0
