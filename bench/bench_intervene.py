"""Wall time of the intervention study (`ccil intervene`) from a cold results root, method by method.

The study's shared steps run first, alone: the demonstrations, the BC references, R_random and the
graph-conditional policy, timed as `--method true-graph` (which adds only a few evaluation episodes).
Then each method runs in turn in the same root, so its time is what it adds on top of the cached shared
steps; the total is what `ccil intervene --env ENV` with these methods costs cold. Every run is the real
command line in a subprocess (start-up included), on the embedded Prefect default.

Quote it with the load it ran under (`uptime` is printed before and after).

Measured (Hopper, `--seeds 1`, the default methods, 20 evaluation episodes, 2 cores, the Atari training paused, load
1.0-1.3): shared steps 184.6 s, dropout 39.6, dagger 171.7, policy-execution 33.0, expert-query 29.5,
policy-execution-refits 140.8 (its 8 refits and the search): 599.1 s cold for one seed. The 10-seed default study
(`ccil intervene --env hopper --seeds 10`, its pools and references cached, networks and refits retrained) took 3,817 s
beside the Atari training at nice 19.
Run: .venv/bin/python bench/bench_intervene.py [--env hopper --seeds 1 --eval-episodes 20 --methods M1,M2]
(default methods: what `ccil intervene --env ENV` runs with --method all, the true graph first)
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path


def timed(argv: list[str]) -> float:
    start = time.perf_counter()
    done = subprocess.run(argv, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    if done.returncode != 0:
        sys.exit(f"{' '.join(argv)} failed: {done.stderr.strip().splitlines()[-1] if done.stderr.strip() else done.returncode}")
    return time.perf_counter() - start


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--env", default="hopper")
    parser.add_argument("--seeds", default="1")
    parser.add_argument("--eval-episodes", default="20")
    parser.add_argument("--methods", default=None)
    args = parser.parse_args()
    if args.methods is None:
        from causalcore.envs.environments import get_spec
        from flows.cli.intervene import parse_methods
        from flows.intervention_checks import refit_candidates_fit

        image = get_spec(args.env).state == "image"
        args.methods = ",".join(m for m in parse_methods("all", image, not image and refit_candidates_fit(args.env, None)) if m != "true-graph")
    ccil = str(Path(sys.executable).parent / "ccil")
    print(f"load before: {os.getloadavg()[0]:.2f} (1-min average), {os.cpu_count()} cores")
    with tempfile.TemporaryDirectory(prefix="ccil-bench-intervene-") as root:
        common = ["intervene", "--env", args.env, "--seeds", args.seeds, "--eval-episodes", args.eval_episodes, "--out", root]
        times = {"shared steps (true-graph)": timed([ccil, *common, "--method", "true-graph"])}
        for method in args.methods.split(","):
            times[method] = timed([ccil, *common, "--method", method])
    print(f"ccil intervene --env {args.env} --seeds {args.seeds} --eval-episodes {args.eval_episodes}, cold:")
    for name, seconds in times.items():
        print(f"  {name:<28}{seconds:8.1f} s")
    print(f"  {'total':<28}{sum(times.values()):8.1f} s")
    print(f"load after: {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
