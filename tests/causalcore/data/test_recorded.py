"""The recorded-demonstrations layout: a good file read exactly, every bad file refused in one line naming the problem."""

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from causalcore.data.paths import file_sha256
from causalcore.data.recorded import RecordedError, read_recorded

ENV = "gym:CartPole-v1"  # 4 observation numbers, Discrete(2) actions
BOX_ENV = "gym:Pendulum-v1"  # 3 observation numbers, Box(-2, 2, (1,)) actions


def table(episode, step, obs, action, **extra) -> pa.Table:
    columns = {"episode": pa.array(episode, pa.int64()), "step": pa.array(step, pa.int64()), "obs": obs, "action": action, **extra}
    return pa.table(columns)


def fixed(values: np.ndarray) -> pa.FixedSizeListArray:
    values = np.asarray(values, dtype=np.float32)
    return pa.FixedSizeListArray.from_arrays(pa.array(values.reshape(-1)), values.shape[1])


def good(n_episodes=5, length=4, d=4, **extra) -> pa.Table:
    episode = np.repeat(np.arange(n_episodes), length)
    step = np.tile(np.arange(length), n_episodes)
    obs = np.arange(len(episode) * d, dtype=np.float32).reshape(-1, d) / 10
    return table(episode, step, fixed(obs), pa.array(np.arange(len(episode)) % 2, pa.int64()), **extra)


def write(tmp_path, t: pa.Table, name="demos.parquet"):
    path = tmp_path / name
    pq.write_table(t, path)
    return path


def test_a_good_file_is_read_exactly_with_the_last_fifth_of_episodes_held_out(tmp_path):
    path = write(tmp_path, good())
    demos = read_recorded(path, ENV)
    assert demos.obs.shape == (20, 4) and demos.obs.dtype == np.float32
    np.testing.assert_array_equal(demos.obs[3], np.array([12, 13, 14, 15], dtype=np.float32) / 10)
    np.testing.assert_array_equal(demos.action, np.arange(20) % 2)
    # 5 episodes: round(0.2 * 5) = 1 held out, the last (rows 16..19).
    np.testing.assert_array_equal(np.flatnonzero(demos.held_out), [16, 17, 18, 19])
    assert demos.n_train == 16 and demos.discrete and demos.sha256 == file_sha256(path)
    train = demos.part(False, 6)
    assert len(train) == 6 and train.states("confounded").shape == (6, 4)  # the observation is the whole state
    np.testing.assert_array_equal(train.obs, demos.obs[:6])


def test_a_held_out_column_chooses_the_held_out_rows(tmp_path):
    mask = np.zeros(20, dtype=bool)
    mask[4:8] = True
    demos = read_recorded(write(tmp_path, good(held_out=pa.array(mask))), ENV)
    np.testing.assert_array_equal(demos.held_out, mask)
    np.testing.assert_array_equal(demos.part(False, 5).obs, demos.obs[[0, 1, 2, 3, 8]])


def test_continuous_actions_are_fixed_size_lists(tmp_path):
    t = good(d=3).set_column(3, "action", fixed(np.linspace(-2, 2, 20)[:, None]))
    demos = read_recorded(write(tmp_path, t), BOX_ENV)
    assert demos.action.shape == (20, 1) and not demos.discrete


def ragged_obs() -> pa.Table:
    t = good()
    obs = [list(map(float, range(4)))] * 20
    obs[7] = [0.0, 1.0, 2.0]
    return t.set_column(2, "obs", pa.array(obs, pa.list_(pa.float32())))


def with_steps(step) -> pa.Table:
    t = good()
    return t.set_column(1, "step", pa.array(step, pa.int64()))


def shuffled_episodes() -> pa.Table:
    t = good()
    episode = np.repeat(np.arange(5), 4)
    episode[8:12] = 0  # episode 0 again after episode 1
    return t.set_column(0, "episode", pa.array(episode, pa.int64()))


@pytest.mark.parametrize(
    "make, env, match",
    [
        (lambda: good().drop_columns(["action"]), ENV, "missing column action"),
        (lambda: good().drop_columns(["episode", "step"]), ENV, "missing columns episode, step"),
        (ragged_obs, ENV, "ragged obs: row 0 has 4 numbers, row 7 has 3"),
        (lambda: good(d=3), ENV, "obs has 3 numbers a step, the gym:CartPole-v1 observation has 4"),
        (lambda: good().set_column(3, "action", pa.array(np.full(20, 2), pa.int64())), ENV, "action 2 at row 0 is outside"),
        (lambda: good().set_column(3, "action", pa.array(np.zeros(20), pa.float64())), ENV, "column action must be integers"),
        (lambda: good(d=3), BOX_ENV, "column action must be a fixed-size list of 1 floats"),
        (lambda: good(d=3).set_column(3, "action", fixed(np.zeros((20, 2)))), BOX_ENV, "action has 2 numbers a step"),
        (lambda: good(d=3).set_column(3, "action", fixed(np.full((20, 1), 3.0))), BOX_ENV, "outside the gym:Pendulum-v1 action space bounds"),
        (shuffled_episodes, ENV, "episodes out of order at row 8 (episode 0 after 1)"),
        (lambda: with_steps(np.r_[[0, 2, 1, 3], np.tile(np.arange(4), 4)]), ENV, "steps out of order at row 1 (episode 0: step 2 where 1 was due)"),
        (lambda: with_steps(np.tile(np.arange(1, 5), 5)), ENV, "steps out of order at row 0"),
        (lambda: good(n_episodes=1), ENV, "one episode only"),
        (lambda: good(held_out=pa.array(np.ones(20, dtype=bool))), ENV, "held_out marks every row"),
        (lambda: good().set_column(2, "obs", fixed(np.full((20, 4), np.nan))), ENV, "NaN or infinite"),
        (lambda: good().set_column(2, "obs", pa.array(["a"] * 20)), ENV, "column obs must be a list of floats"),
    ],
)
def test_bad_files_are_refused_in_one_line(tmp_path, make, env, match):
    with pytest.raises(RecordedError) as err:
        read_recorded(write(tmp_path, make()), env)
    message = str(err.value)
    assert match in message and "\n" not in message, message


def test_a_missing_or_foreign_file_is_refused(tmp_path):
    with pytest.raises(RecordedError, match="no such demonstrations file"):
        read_recorded(tmp_path / "absent.parquet", ENV)
    (tmp_path / "notes.parquet").write_text("not parquet")
    with pytest.raises(RecordedError, match="not a readable Parquet file"):
        read_recorded(tmp_path / "notes.parquet", ENV)
