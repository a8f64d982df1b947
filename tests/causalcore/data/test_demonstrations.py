import numpy as np
import pytest

from causalcore.data.demonstrations import Demonstrations, load_demos, save_demos
from causalcore.data.tables import ResultsError, read_table, write_rows


def _demos(discrete=True, n=10):
    rng = np.random.default_rng(0)
    return Demonstrations(
        episode=np.repeat([0, 1], n // 2).astype(np.int32),
        step=np.tile(np.arange(n // 2), 2).astype(np.int32),
        obs=rng.normal(size=(n, 2)).astype(np.float32),
        prev_action=rng.integers(0, 3, size=(n, 1)).astype(np.float32) if discrete else rng.normal(size=(n, 3)).astype(np.float32),
        action=rng.integers(0, 3, size=n) if discrete else rng.normal(size=(n, 3)).astype(np.float32),
        reward=-np.ones(n, dtype=np.float32),
    )


@pytest.mark.parametrize("discrete", [True, False])
def test_parquet_round_trip(tmp_path, discrete):
    demos = _demos(discrete)
    back = load_demos(save_demos(demos, tmp_path / "d.parquet"))
    for name in ("episode", "step", "obs", "prev_action", "action", "reward"):
        np.testing.assert_array_equal(getattr(back, name), getattr(demos, name))
    assert back.discrete == discrete
    head = load_demos(tmp_path / "d.parquet", max_rows=4)
    np.testing.assert_array_equal(head.obs, demos.obs[:4])


def test_states_per_setting():
    demos = _demos()
    assert demos.states("original").shape == (10, 2)
    confounded = demos.states("confounded")
    np.testing.assert_array_equal(confounded[:, 2], demos.prev_action[:, 0])


def test_validation_names_the_problem():
    d = _demos()
    with pytest.raises(ValueError, match="action has 9 rows, obs has 10"):
        Demonstrations(episode=d.episode, step=d.step, obs=d.obs, prev_action=d.prev_action, action=d.action[:9], reward=d.reward)


def test_truncated_parquet_is_a_one_line_error(tmp_path):
    path = save_demos(_demos(), tmp_path / "d.parquet")
    path.write_bytes(path.read_bytes()[:40])
    with pytest.raises(ResultsError, match="not a readable Parquet file") as err:
        load_demos(path)
    assert "\n" not in str(err.value)


def test_result_rows_round_trip(tmp_path):
    row = dict(env="mountaincar", setting="original", n_demos=100, seed=0, train_loss=0.1, test_loss=0.2,
               reward=-120.0, reward_std=5.0, expert_reward=-105.0, n_eval_episodes=10, start="standard")
    write_rows("diagnosis", [row], tmp_path / "diagnosis" / "a.parquet")
    write_rows("diagnosis", [{**row, "seed": 1}], tmp_path / "diagnosis" / "b.parquet")
    df = read_table("diagnosis", tmp_path / "diagnosis")
    assert sorted(df.seed) == [0, 1] and df.reward.tolist() == [-120.0, -120.0]
    with pytest.raises(ValueError, match="lack columns"):
        write_rows("diagnosis", [{"env": "x"}], tmp_path / "c.parquet")
    assert not list(tmp_path.glob("*.tmp"))


def test_an_extra_column_gets_its_default_where_a_file_predates_it(tmp_path):
    import pyarrow as pa

    row = dict(env="hopper", setting="original", n_demos=10, seed=0, train_loss=0.1, test_loss=0.2, reward=1.0,
               reward_std=0.0, expert_reward=2.0, n_eval_episodes=1, start="standard")
    write_rows("diagnosis", [row], tmp_path / "old.parquet")  # written before the column existed
    write_rows("diagnosis", [{**row, "seed": 1, "demonstrator": "sampled"}], tmp_path / "new.parquet", extra={"demonstrator": pa.string()})
    df = read_table("diagnosis", tmp_path, extra={"demonstrator": "greedy"}).sort_values("seed")
    assert df.demonstrator.tolist() == ["greedy", "sampled"]
    assert read_table("diagnosis", tmp_path, extra=("demonstrator",)).demonstrator.isna().sum() == 1


def test_latest_keeps_the_newest_run_of_each_key(tmp_path):
    import os

    row = dict(env="hopper", setting="original", n_demos=10, seed=0, train_loss=0.1, test_loss=0.2, reward=1.0,
               reward_std=0.0, expert_reward=2.0, n_eval_episodes=1, start="standard")
    write_rows("diagnosis", [row], tmp_path / "seed0-old-config.parquet")
    write_rows("diagnosis", [{**row, "reward": 5.0}], tmp_path / "seed0-new-config.parquet")
    write_rows("diagnosis", [{**row, "seed": 1, "reward": 7.0}], tmp_path / "seed1.parquet")
    os.utime(tmp_path / "seed0-old-config.parquet", (1_000_000, 1_000_000))  # written long before the others
    keys = ("env", "setting", "n_demos", "seed")
    df = read_table("diagnosis", tmp_path, latest=keys).sort_values("seed")
    assert df.reward.tolist() == [5.0, 7.0] and df.attrs["stale_files"] == 1
    assert "_written" not in df.columns and "_file" not in df.columns
    assert len(read_table("diagnosis", tmp_path)) == 3  # without ``latest``: every row
    assert read_table("diagnosis", tmp_path / "none", latest=keys).empty
