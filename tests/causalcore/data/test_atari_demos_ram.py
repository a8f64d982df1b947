"""The RAM beside each Atari demonstration state is the emulator's at the state's newest frame."""

import numpy as np
import pytest

from causalcore.data import seeds
from causalcore.data.atari_demos import load_ram, write_atari_demos
from causalcore.data.demonstrations import load_demos, save_demos
from causalcore.data.tables import ResultsError
from causalcore.envs.atari import downsample, make_eval_env
from causalcore.envs.atari_ram import object_coordinates
from causalcore.envs.rollout import episode_seed

UP, DOWN = 2, 3  # Pong's RIGHT and LEFT move the player's paddle up and down
SEED, STEPS = 5, 150

pytestmark = pytest.mark.slow  # a Pong emulator: seconds


def paddle_sweeps(frames84: np.ndarray) -> np.ndarray:
    """A scripted player (one game at a time): 15 steps up, 15 down, over and over."""
    paddle_sweeps.calls += 1
    return np.full(len(frames84), UP if (paddle_sweeps.calls // 15) % 2 == 0 else DOWN)


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    paddle_sweeps.calls = -1
    path = write_atari_demos("pong", paddle_sweeps, STEPS, seed=SEED, path=tmp_path_factory.mktemp("d") / "d.parquet", max_steps=STEPS)
    return load_demos(path), load_ram(path), path


def test_replaying_the_game_reads_the_same_ram_beside_the_same_frames(recorded):
    """An independent replay from the episode's seed and the recorded actions: RAM and frame agree at every step."""
    demos, ram, _ = recorded
    assert ram.shape == (STEPS, 128) and ram.dtype == np.uint8 and len(np.unique(ram, axis=0)) > STEPS // 2
    env = make_eval_env("pong")
    frame, _ = env.reset(seed=episode_seed(seeds.demo_seed(SEED), 0))
    try:
        for t, action in enumerate(demos.action):
            np.testing.assert_array_equal(demos.obs[t, 1], downsample(frame))
            np.testing.assert_array_equal(ram[t], env.unwrapped.ale.getRAM(), err_msg=f"step {t}")
            frame, *_ = env.step(int(action))
    finally:
        env.close()


def _paddle_row(frames32: np.ndarray) -> np.ndarray:
    """The player's paddle centre (rows) in the newest 32x32 frames, from the pixels: [n].

    The paddle is drawn at columns 27-28 between the walls (rows 6-28); the background there is 87.
    """
    band = np.abs(frames32[:, 6:29, 27:29].astype(float) - 87).sum(axis=2)  # [n, 23]
    return (band * np.arange(6, 29)).sum(axis=1) / np.maximum(band.sum(axis=1), 1e-9)


def _line_r2(x: np.ndarray, y: np.ndarray) -> float:
    design = np.c_[x, np.ones_like(x)]
    residual = y - design @ np.linalg.lstsq(design, y, rcond=None)[0]
    return 1 - (residual**2).sum() / ((y - y.mean()) ** 2).sum()


def test_the_paddle_y_in_ram_moves_with_the_paddle_rows_of_its_own_frame(recorded):
    """RAM byte 51 is a line in the paddle's pixel rows of the same state's newest frame, and fits worse one step off."""
    demos, ram, _ = recorded
    ram_y = object_coordinates("pong", ram)["player_y"][0]
    rows = _paddle_row(demos.obs[:, 1])
    assert np.ptp(ram_y) > 100  # the sweeps cross the screen
    aligned = _line_r2(ram_y, rows)
    assert aligned > 0.95
    assert np.corrcoef(ram_y, rows)[0, 1] > 0  # down the screen in RAM is down in the frame
    for lag in (1, 2):
        assert _line_r2(ram_y[:-lag], rows[lag:]) < aligned - 0.02  # the RAM of the previous state
        assert _line_r2(ram_y[lag:], rows[:-lag]) < aligned - 0.02  # the RAM of the next state


def test_a_file_without_ram_says_so(recorded, tmp_path):
    demos, _, _ = recorded
    save_demos(demos, tmp_path / "old.parquet")  # the demonstration columns only
    with pytest.raises(ResultsError, match="no RAM recorded"):
        load_ram(tmp_path / "old.parquet")


def test_ram_reads_a_prefix(recorded):
    _, ram, path = recorded
    np.testing.assert_array_equal(load_ram(path, max_rows=40), ram[:40])
    with pytest.raises(ValueError, match="only 150 exist"):
        load_ram(path, max_rows=151)
