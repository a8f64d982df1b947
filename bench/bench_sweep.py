"""Wall time of one diagnosis sweep on threads vs a two-worker Dask LocalCluster (cold caches).

Each runner gets its own empty results root, so both compute every task; the
time is the whole `ccil diagnose` process (start-up and, for Dask, the
cluster's start included). The rows must agree: the seeds decide them.

Run: .venv/bin/python bench/bench_sweep.py [--sizes 100,300,1000 --seeds 2 --eval-episodes 10 --bc-steps 500]
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", default="100,300,1000")
    parser.add_argument("--seeds", default="2")
    parser.add_argument("--eval-episodes", default="10")
    parser.add_argument("--bc-steps", default="500")
    parser.add_argument("--workers", type=int, default=2, help="Dask workers (the `dask` runner uses one per core)")
    args = parser.parse_args()
    sweep = ["--sizes", args.sizes, "--seeds", args.seeds, "--eval-episodes", args.eval_episodes, "--bc-steps", args.bc_steps]
    n_tasks = len(args.sizes.split(",")) * int(args.seeds) * 2
    ccil = Path(sys.executable).parent / "ccil"
    print(f"diagnosis sweep on mountaincar: {n_tasks} imitators ({' '.join(sweep)}), {os.cpu_count()} cores")
    tables = {}
    with tempfile.TemporaryDirectory(prefix="ccil-bench-sweep-") as tmp:
        env = {**os.environ, "PREFECT_HOME": str(Path(tmp) / "prefect-home"), "PREFECT_SERVER_ANALYTICS_ENABLED": "false",
               "PREFECT_SERVER_EPHEMERAL_STARTUP_TIMEOUT_SECONDS": "180"}  # as `ccil` sets it: loaded machines are slow
        env["CCIL_DASK_WORKERS"] = str(args.workers)  # a LocalCluster of exactly this many single-threaded workers
        # A first flow migrates the fresh PREFECT_HOME's database: not part of either sweep's time.
        warm = "from prefect import flow; flow(name='warm-up')(lambda: None)()"
        subprocess.run([sys.executable, "-c", warm], env=env, check=True, capture_output=True)
        for runner in ("threads", "dask"):
            out = Path(tmp) / runner
            start = time.perf_counter()
            subprocess.run([str(ccil), "diagnose", *sweep, "--task-runner", runner, "--out", str(out)], env=env,
                           check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
            wall = time.perf_counter() - start
            label = runner if runner == "threads" else f"dask ({args.workers} workers)"
            print(f"  {label:<18} {wall:7.1f} s wall")
            from causalcore.data.tables import read_table

            tables[runner] = read_table("diagnosis", out / "diagnosis").sort_values(["setting", "n_demos", "seed"]).reset_index(drop=True)
    same = tables["threads"].equals(tables["dask"])
    print(f"  rows identical on both runners: {same}")
    if not same:
        raise SystemExit(1)


if __name__ == "__main__":
    main()
