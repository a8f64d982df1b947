"""The tiny sweep on a two-worker Dask LocalCluster: the same rows as on threads, and the same cache.

The workers are spawned processes: they import the tasks afresh, read and
write results through the results root's storage block, and talk to the
flow's API.
"""

import pandas as pd

from causalcore.data.paths import experts_dir
from causalcore.data.tables import read_table

TINY = dict(env="mountaincar", sizes=[40, 80], seeds=2, start="standard", n_eval_episodes=2, n_test=200, bc={"steps": 30})
KEYS = ["setting", "n_demos", "seed"]


def _sweep(out, runner: str) -> pd.DataFrame:
    from flows.diagnosis import diagnosis_flow
    from flows.runners import make_task_runner

    state = diagnosis_flow.with_options(task_runner=make_task_runner(runner, n_workers=2))(
        **TINY, out=str(out), experts=str(experts_dir()), return_state=True
    )
    assert state.is_completed(), state
    return read_table("diagnosis", out / "diagnosis", env="mountaincar").sort_values(KEYS).reset_index(drop=True)


def _forget_seed(out, seed: int) -> None:
    """Delete the rows of one seed and their cache records: the next run must recompute them."""
    from prefect.results import ResultRecord

    for record in (out / ".prefect").glob("*"):
        try:
            result = ResultRecord.deserialize(record.read_bytes()).result
        except Exception:
            continue
        if isinstance(result, dict) and result.get("seed") == seed and "setting" in result:
            record.unlink()
    for row in (out / "diagnosis").rglob(f"*-seed{seed}-*"):
        row.unlink()


def test_a_two_worker_cluster_gives_the_rows_of_threads_and_reads_their_cache(prefect_harness, tmp_path):
    out = tmp_path / "results"
    on_threads = _sweep(out, "threads")
    assert len(on_threads) == 2 * 2 * 2

    # Seed 1 forgotten: the cluster's workers recompute it and take seed 0 from the cache.
    _forget_seed(out, seed=1)
    kept = {p: p.stat().st_mtime_ns for p in (out / "diagnosis").rglob("*-seed0-*.parquet")}
    assert len(kept) == 4
    on_dask = _sweep(out, "dask")
    assert {p: p.stat().st_mtime_ns for p in kept} == kept  # cache hits, read by the workers
    assert len(list((out / "diagnosis").rglob("*-seed1-*.parquet"))) == 4  # recomputed on the workers
    # The same numbers: seeds, not workers or threads, decide them.
    pd.testing.assert_frame_equal(on_dask, on_threads)
