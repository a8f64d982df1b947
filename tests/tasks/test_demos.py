"""Demonstrations of (env, seed, demonstrator, n) are the same whatever else the sweep holds."""

import numpy as np
import pyarrow.parquet as pq
import pytest

from causalcore.data.experts import read_manifest
from causalcore.data.paths import experts_dir
from tasks.demos import generate_demos


def _pool(tmp_path, env: str, demonstrator: str, sizes: list[int], seed: int) -> dict:
    """The training pool of ``seed`` in a sweep over ``sizes`` (the flow collects the largest), as columns."""
    path = tmp_path / f"{env}-{demonstrator}-{'-'.join(map(str, sizes))}.parquet"
    generate_demos.fn(env, "train", max(sizes), seed, "standard", str(experts_dir()), "sha", str(path), demonstrator)
    return pq.read_table(path).to_pydict()


@pytest.mark.parametrize(
    "env, demonstrator, sweeps",
    [
        ("mountaincar", "greedy", ([300, 1000], [300, 1000, 3000])),
        ("hopper", "sampled", ([300, 1200], [300, 1200, 3000])),
    ],
)
def test_two_sweeps_train_on_the_same_samples_of_a_seed_and_size(tmp_path, env, demonstrator, sweeps):
    if env not in read_manifest(experts_dir()):
        pytest.skip(f"no {env} expert in experts/manifest.json")
    small, large = (_pool(tmp_path, env, demonstrator, sizes, seed=3) for sizes in sweeps)
    shared = sorted(set(sweeps[0]) & set(sweeps[1]))
    for n in shared:  # an imitator of size n reads the pool's first n rows
        for column in small:
            np.testing.assert_array_equal(np.asarray(small[column][:n]), np.asarray(large[column][:n]), err_msg=f"{column}, n={n}")
    assert len(small["step"]) == max(sweeps[0]) and len(large["step"]) == max(sweeps[1])
