"""A frame view stored beside the imitator's Atari frames (64x64 max-pooled) is taken from the same 84x84 frames."""

import numpy as np
import pytest

from causalcore.data import seeds
from causalcore.data.atari_demos import load_view, write_atari_demos
from causalcore.data.demonstrations import load_demos
from causalcore.data.tables import ResultsError
from causalcore.envs.atari import downsample, make_eval_env
from causalcore.envs.atari_rollout import run_atari_episodes
from causalcore.envs.rollout import episode_seed

SEED, STEPS = 7, 60
UP, DOWN = 2, 3

pytestmark = pytest.mark.slow  # a Pong emulator: seconds


def sweeps(frames84: np.ndarray) -> np.ndarray:
    sweeps.calls += 1
    return np.full(len(frames84), UP if (sweeps.calls // 10) % 2 == 0 else DOWN)


def _max_pool(frame84: np.ndarray, size: int) -> np.ndarray:
    """Adaptive max-pooling written out: output pixel i covers rows floor(84 i / S) .. ceil(84 (i + 1) / S) - 1."""
    out = np.zeros((size, size), np.uint8)
    edges = [(84 * i // size, -(-84 * (i + 1) // size)) for i in range(size)]
    for i, (r0, r1) in enumerate(edges):
        for j, (c0, c1) in enumerate(edges):
            out[i, j] = frame84[r0:r1, c0:c1].max()
    return out


def _replay(actions: np.ndarray) -> list[np.ndarray]:
    """The 84x84 frame of every step of game 0, replayed from its seed and the recorded actions."""
    env = make_eval_env("pong")
    frame, _ = env.reset(seed=episode_seed(seeds.demo_seed(SEED), 0))
    frames = []
    try:
        for action in actions:
            frames.append(frame[..., 0].copy())
            frame, *_ = env.step(int(action))
    finally:
        env.close()
    return frames


@pytest.fixture(scope="module")
def written(tmp_path_factory):
    sweeps.calls = -1
    folder = tmp_path_factory.mktemp("v")
    path = write_atari_demos("pong", sweeps, STEPS, seed=SEED, path=folder / "v.parquet", max_steps=STEPS, view=(64, "max"))
    sweeps.calls = -1
    plain = write_atari_demos("pong", sweeps, STEPS, seed=SEED, path=folder / "p.parquet", max_steps=STEPS)
    return path, plain


def test_the_view_beside_each_state_is_the_max_pooled_84x84_frame_of_the_same_step(written):
    path, _ = written
    demos, view = load_demos(path), load_view(path, 64, "max")
    assert view.shape == (STEPS, 2, 64, 64) and view.dtype == np.uint8
    frames = _replay(demos.action)
    for t, frame in enumerate(frames):
        np.testing.assert_array_equal(demos.obs[t, 1], downsample(frame))  # the imitator's frame of the same step
        np.testing.assert_array_equal(view[t, 1], _max_pool(frame, 64), err_msg=f"step {t}")
        np.testing.assert_array_equal(view[t, 0], _max_pool(frames[max(t - 1, 0)], 64))  # (frame[t-1], frame[t]); state 0 twice
    assert view[:, 1].max() > 200  # the ball and paddles at full brightness, not averaged away
    np.testing.assert_array_equal(load_view(path, 64, "max", max_rows=20), view[:20])


def test_the_view_leaves_the_imitator_s_demonstrations_as_they_were(written):
    path, plain = written
    with_view, without = load_demos(path), load_demos(plain)
    np.testing.assert_array_equal(with_view.obs, without.obs)
    np.testing.assert_array_equal(with_view.action, without.action)
    with pytest.raises(ResultsError, match="stored in view none"):
        load_view(plain, 64, "max")
    with pytest.raises(ResultsError, match="stored in view 64max, not 32max"):
        load_view(path, 32, "max")


def test_rollouts_hand_the_policy_the_same_view_of_the_frames_it_acts_on():
    seen = []

    def act(obs):
        seen.append((obs.expert_frames[0, :, :, -1].copy(), obs.expert_frames[0, :, :, -2].copy(), obs.view[0].copy(), obs.frames[0].copy()))
        return np.zeros(len(obs.frames), np.int64)

    run_atari_episodes("pong", act, 1, seed=3, max_steps=12, view=(64, "max"))
    assert len(seen) == 12
    for t, (newest, older, view, frames) in enumerate(seen):
        np.testing.assert_array_equal(view[1], _max_pool(newest, 64))
        np.testing.assert_array_equal(view[0], _max_pool(newest if t == 0 else older, 64))
        np.testing.assert_array_equal(frames[1], downsample(newest))
