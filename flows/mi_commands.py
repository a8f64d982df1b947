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
    print_table(spec.name, rows)
    print(f"\ntable:  {mi_table_path(root, spec.name, demonstrator)}")
    print(f"wall time: {time.perf_counter() - started:.1f} s")
    return 0


def print_table(env: str, rows: list[dict]) -> None:
    from causalcore.representation.mutual_information import THESIS_TABLE_4_1

    thesis = env == "mountaincar"
    header = f"\n{'variable':<16}{'cause':<8}{'I(X;A) bits':>13}{'I(X;A|S_t-1,A_t-1) bits':>26}"
    print(header + (f"{'thesis I(X;A)':>16}{'thesis cond.':>14}" if thesis else ""))
    for r in rows:
        mi, cmi = (round(v, 3) + 0.0 for v in (r["mi"], r["conditional_mi"]))  # + 0.0: no "-0.000"
        line = f"{r['variable']:<16}{'yes' if r['is_cause'] else 'no':<8}{mi:>13.3f}{cmi:>26.3f}"
        if thesis and r["variable"] in THESIS_TABLE_4_1:
            thesis_mi, thesis_cmi = THESIS_TABLE_4_1[r["variable"]]
            line += f"{thesis_mi:>16.3f}{thesis_cmi:>14.3f}"
        print(line)
