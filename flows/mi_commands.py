"""Subcommand ``ccil mi``: the mutual-information diagnosis (thesis Table 4.1)."""

from __future__ import annotations

import argparse
import time

from flows.api_server import prefect_api
from flows.cli import (
    DEMONSTRATOR,
    EXPERTS,
    OUT,
    START,
    UsageError,
    check_results_root,
    positive_int,
)
from flows.report import print_mi_table


def register(sub: argparse._SubParsersAction) -> None:
    mi = sub.add_parser("mi", parents=[OUT, EXPERTS, START, DEMONSTRATOR], help="mutual information of each confounded state variable with the action (Table 4.1)")
    mi.add_argument("--env", default="mountaincar", help="mountaincar, hopper or gym:ENV_ID (vector states)")
    mi.add_argument("--samples", type=positive_int, default=10_000, help="expert demonstrations (samples) to estimate from")
    mi.add_argument("--k", type=positive_int, default=3, help="nearest neighbours of the estimator")
    mi.add_argument("--seed", type=int, default=0, help="seed of the demonstration episodes")
    mi.set_defaults(handler=run_mi)


def run_mi(args) -> int:
    from causalcore.data.collection import check_demonstrator
    from causalcore.data.experts import verify_expert
    from causalcore.data.paths import experts_dir, results_root
    from causalcore.envs.environments import get_spec
    from causalcore.studies.defaults import default_demonstrator

    spec = get_spec(args.env)
    if spec.state == "image":
        raise UsageError(f"{spec.name}: the mutual-information diagnosis needs vector states (Atari latents are not available yet)")
    if args.k >= args.samples:
        raise UsageError(f"--k must be smaller than --samples, got k={args.k}, samples={args.samples}")
    demonstrator = check_demonstrator(args.demonstrator or default_demonstrator(spec.name), spec.name)
    verify_expert(spec.name, experts_dir(args.experts))
    root = check_results_root(results_root(args.out))

    from flows.mutual_information import mi_table_path, mutual_information_flow

    started = time.perf_counter()
    with prefect_api():
        rows = mutual_information_flow(
            env=spec.name, n_samples=args.samples, k=args.k, seed=args.seed, start=args.start,
            out=str(root), experts=str(experts_dir(args.experts)), demonstrator=demonstrator,
        )
    print(f"\n{spec.name}, {demonstrator} demonstrations ({args.samples} samples, k = {args.k}):")
    print_mi_table(spec.name, rows)
    print(f"\ntable:  {mi_table_path(root, spec.name, demonstrator)}")
    print(f"wall time: {time.perf_counter() - started:.1f} s")
    return 0


