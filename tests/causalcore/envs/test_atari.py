"""Atari (thesis ch. 3): the drawn digit, two-frame states, chunked frame Parquet, a tiny imitator end to end."""

from __future__ import annotations

import functools
from dataclasses import replace

import numpy as np
import pytest
import torch

from causalcore.data.atari_demos import write_atari_demos
from causalcore.data.demonstrations import Demonstrations, load_demos, save_demos
from causalcore.data.paths import experts_dir
from causalcore.data.tables import ResultsError
from causalcore.envs.atari import downsample, imitator_states, make_eval_env, n_actions
from causalcore.envs.atari_rollout import AtariObs, run_atari_episodes
from causalcore.envs.digits import draw_actions, patch_shape, patches, read_action
from causalcore.envs.environments import REGISTRY
from causalcore.envs.rollout import episode_seed
from causalcore.imitation.atari_cnn import AtariCNN
from causalcore.imitation.bc import BCConfig, train_atari_bc
from causalcore.studies import diagnosis
from causalcore.studies.diagnosis import clone_and_score_atari

GAMES = ("pong", "enduro", "upndown")


pytestmark = [pytest.mark.usefixtures("one_torch_thread"), pytest.mark.slow]  # Atari emulators, SB3 experts and CNN training: tens of seconds together


@pytest.fixture(scope="module")
def real_frames() -> dict[str, np.ndarray]:
    """One imitator frame [32, 32] per game, after 60 random steps (the pipeline's own downsampling)."""
    frames = {}
    rng = np.random.default_rng(0)
    for game in GAMES:
        env = make_eval_env(game)
        obs, _ = env.reset(seed=0)
        for _ in range(60):
            obs, *_ = env.step(int(rng.integers(env.action_space.n)))
        frames[game] = downsample(obs)
        env.close()
    return frames


# --- the digit -------------------------------------------------------------------------------


@pytest.mark.parametrize("n_actions", [6, 9, 18])
def test_every_action_has_a_distinct_digit(n_actions):
    table = patches(n_actions).reshape(n_actions, -1)  # [A, rows * cols]
    distance = (table[:, None] != table[None]).sum(-1)  # [A, A]
    off_diagonal = distance[~np.eye(n_actions, dtype=bool)]
    assert off_diagonal.min() >= 1, "two actions draw the same patch"
    assert set(np.unique(table)) <= {0, 255}, "the digit is white on black"
    assert patch_shape(n_actions) == ((6, 4) if n_actions <= 10 else (6, 8))


@pytest.mark.parametrize("game", GAMES)
def test_digit_reads_back_from_real_downsampled_frames(game, real_frames):
    n = n_actions(game)
    frame = real_frames[game]  # [32, 32], downsampled from the emulator as in the pipeline
    assert read_action(frame, n) is None, "the original frame must show no digit"
    state = np.stack([frame, frame])  # [2, 32, 32]
    for action in range(n):
        drawn = draw_actions(state, action, n)
        assert [read_action(f, n) for f in drawn] == [action, action]
        # Only the corner changes: the rest of the frame is the game's.
        rows, cols = patch_shape(n)
        np.testing.assert_array_equal(drawn[:, rows:], state[:, rows:])
        np.testing.assert_array_equal(drawn[:, :, cols:], state[:, :, cols:])
    # Two-digit numbers for 18-action games read back too, numpy and torch alike.
    batch = np.repeat(state[None], 18, axis=0)  # [18, 2, 32, 32]
    ours = draw_actions(batch, np.arange(18), 18)
    theirs = draw_actions(torch.from_numpy(batch), torch.arange(18), 18).numpy()
    np.testing.assert_array_equal(ours, theirs)
    assert [read_action(s[1], 18) for s in ours] == list(range(18))


def test_confounded_states_draw_prev_action_and_original_do_not(real_frames):
    frames = np.stack([np.stack([real_frames["pong"]] * 2)] * 6)  # [6, 2, 32, 32]
    untouched = frames.copy()
    prev = np.arange(6)
    confounded = imitator_states(frames, prev, "confounded", 6)
    original = imitator_states(frames, prev, "original", 6)
    assert [read_action(s[0], 6) for s in confounded] == list(range(6))
    np.testing.assert_array_equal(original, frames)
    np.testing.assert_array_equal(frames, untouched, err_msg="the stored frames stay un-drawn")
    with pytest.raises(ValueError, match=r"actions must lie in 0\.\.5"):
        imitator_states(frames, np.full(6, 6), "confounded", 6)


# --- two consecutive frames, and the expert's view of the same emulator -------------------------


def test_two_frame_states_at_episode_boundaries(tmp_path):
    """State t is (frame[t-1], frame[t]); at reset both are the first frame; prev_action starts at NOOP."""
    calls: list[AtariObs] = []

    def act(obs: AtariObs) -> np.ndarray:
        calls.append(obs)
        return np.array([(len(calls) * 7) % 6])  # a fixed, varied action sequence

    # Through the demonstration writer: 2 whole games of 25 steps, the third cut at 10 (one emulator).
    def expert_frames_act(frames84: np.ndarray) -> np.ndarray:
        return act(AtariObs(frames84, np.zeros((len(frames84), 2, 32, 32), np.uint8), np.zeros(len(frames84), np.int64)))

    path = write_atari_demos("pong", expert_frames_act, 60, seed=3, path=tmp_path / "d.parquet", max_steps=25)
    d = load_demos(path)
    assert len(d) == 60 and list(np.unique(d.episode)) == [0, 1, 2]
    for e in range(3):
        rows = np.flatnonzero(d.episode == e)
        obs, prev, action = d.obs[rows], d.prev_action[rows, 0], d.action[rows]
        np.testing.assert_array_equal(obs[0, 0], obs[0, 1])  # reset: the first frame twice
        np.testing.assert_array_equal(obs[1:, 0], obs[:-1, 1])  # then the previous frame
        assert prev[0] == REGISTRY["pong"].reset_action and (prev[1:] == action[:-1]).all()
        # The frames are the emulator's: replay the episode from its seed and compare.
        env = make_eval_env("pong")
        frame, _ = env.reset(seed=episode_seed(3 * 7919, int(e)))
        for t, a in enumerate(action):
            np.testing.assert_array_equal(obs[t, 1], downsample(frame))
            frame, *_ = env.step(int(a))
        env.close()
    # The expert's stack (SB3 VecFrameStack convention): zeros before the first frame, newest last.
    first, second = calls[0].expert_frames[0], calls[1].expert_frames[0]  # [84, 84, 4]
    assert not first[..., :3].any() and first[..., 3].any()
    np.testing.assert_array_equal(second[..., 2], first[..., 3])
    np.testing.assert_array_equal(downsample(second[..., 3]), d.obs[1, 1])


def test_batched_evaluation_meets_the_same_starts():
    seen = []

    def act(obs: AtariObs) -> np.ndarray:
        seen.append(obs.frames.copy())
        return np.zeros(len(obs.frames), dtype=np.int64)

    episodes = run_atari_episodes("pong", act, 3, seed=5, max_steps=12, max_parallel=2)
    assert list(episodes.lengths) == [12, 12, 12]  # capped
    alone = run_atari_episodes("pong", act, 1, seed=5, max_steps=12)
    assert alone.returns[0] == episodes.returns[0]
    np.testing.assert_array_equal(seen[0][0], seen[-12][0])  # episode 0 starts alike, batched or alone


# --- chunked Parquet of frames ----------------------------------------------------------------


def _frame_demos(n: int) -> Demonstrations:
    rng = np.random.default_rng(1)
    base = rng.integers(0, 256, size=(64, 2, 32, 32), dtype=np.uint8)
    return Demonstrations(
        episode=(np.arange(n) // 1000).astype(np.int32),
        step=(np.arange(n) % 1000).astype(np.int32),
        obs=base[np.arange(n) % 64] ^ (np.arange(n) % 251).astype(np.uint8)[:, None, None, None],  # [n, 2, 32, 32]
        prev_action=rng.integers(0, 6, size=(n, 1)).astype(np.float32),
        action=rng.integers(0, 6, size=n),
        reward=rng.normal(size=n).astype(np.float32),
    )


def test_frames_round_trip_in_chunks(tmp_path):
    demos = _frame_demos(10_000)  # more than two of the loader's 4,096-row chunks
    path = save_demos(demos, tmp_path / "frames.parquet")
    for rows in (None, 100, 5_000):
        back = load_demos(path, max_rows=rows)
        n = rows or len(demos)
        assert back.obs.dtype == np.uint8 and back.obs.shape == (n, 2, 32, 32)
        assert back.obs.flags.owndata and back.obs.flags.writeable, "one array of its own, filled chunk by chunk"
        for name in ("episode", "step", "obs", "prev_action", "action", "reward"):
            np.testing.assert_array_equal(getattr(back, name), getattr(demos, name)[:n])
    with pytest.raises(ValueError, match="asked for 10001 demonstrations, only 10000 exist"):
        load_demos(path, max_rows=10_001)
    with pytest.raises(ValueError, match="image demonstrations are drawn per setting"):
        back.states("original")
    truncated = tmp_path / "cut.parquet"
    truncated.write_bytes(path.read_bytes()[: path.stat().st_size // 2])
    with pytest.raises(ResultsError, match="not a readable Parquet file"):
        load_demos(truncated)


def test_demo_writer_leaves_nothing_half_written(tmp_path):
    calls = []

    def failing_act(frames84: np.ndarray) -> np.ndarray:
        calls.append(1)
        if len(calls) > 30:
            raise RuntimeError("expert crashed")
        return np.zeros(len(frames84), dtype=np.int64)

    with pytest.raises(RuntimeError, match="expert crashed"):
        write_atari_demos("pong", failing_act, 100, seed=0, path=tmp_path / "d.parquet", max_steps=20)
    assert list(tmp_path.iterdir()) == []
    with pytest.raises(ValueError, match="use start 'standard'"):
        write_atari_demos("pong", failing_act, 10, seed=0, path=tmp_path / "d.parquet", start="wide")
    with pytest.raises(ValueError, match="vector states"):
        write_atari_demos("mountaincar", failing_act, 10, seed=0, path=tmp_path / "d.parquet")


# --- the imitator, end to end -----------------------------------------------------------------


def test_pong_imitator_trains_and_plays_end_to_end(tmp_path, untrained_expert, monkeypatch):
    from causalcore.imitation.serialize import load_policy, save_policy
    from causalcore.studies.diagnosis import clone_and_score

    path = write_atari_demos("pong", untrained_expert.act, 240, seed=0, path=tmp_path / "train.parquet", max_steps=120)
    test_path = write_atari_demos("pong", untrained_expert.act, 60, seed=1, path=tmp_path / "test.parquet", max_steps=60)
    train, test = load_demos(path, max_rows=200), load_demos(test_path)
    bc = BCConfig(steps=4, batch_size=16)
    # The diagnosis dispatches image environments to causalcore.envs.atari; cap the games for the CPU.
    monkeypatch.setattr(diagnosis, "clone_and_score_atari", functools.partial(clone_and_score_atari, max_steps=40))
    rng_before = torch.random.get_rng_state()
    scores = {s: clone_and_score("pong", s, train, test, bc=bc, seed=0, n_eval_episodes=1, start="standard") for s in ("original", "confounded")}
    assert torch.equal(rng_before, torch.random.get_rng_state()), "training must not touch the global seed"
    for score in scores.values():
        assert isinstance(score.model, AtariCNN)
        assert np.isfinite([score.train_loss, score.test_loss, score.reward]).all()
        assert score.train_loss >= 0 and score.test_loss >= 0
    # Same seed and config, same network; and the saved imitator loads back into the same policy.
    again = train_atari_bc(train, "original", n_actions=6, config=bc, seed=0)
    for a, b in zip(again.model.state_dict().values(), scores["original"].model.state_dict().values(), strict=True):
        assert torch.equal(a, b)
    save_policy(again.model, tmp_path / "imitator.pt")
    loaded = load_policy(tmp_path / "imitator.pt")
    x = torch.from_numpy(test.obs[:8])
    assert torch.equal(loaded(x), again.model(x))
    with pytest.raises(ValueError, match="plain BC"):
        train_atari_bc(train, "original", n_actions=6, config=BCConfig(graphs="uniform"), seed=0)


def test_the_digit_is_legible_to_the_imitator(real_frames):
    """An expert that repeats its previous action: only the confounded imitator can read it off the frames."""
    rng = np.random.default_rng(0)
    n = 400
    prev = rng.integers(0, 6, n)
    frame = real_frames["pong"]
    obs = np.stack([frame, frame])[None].repeat(n, axis=0)  # [n, 2, 32, 32]
    demos = Demonstrations(
        episode=np.zeros(n, np.int32), step=np.arange(n, dtype=np.int32), obs=obs,
        prev_action=prev[:, None].astype(np.float32), action=prev.astype(np.int64), reward=np.zeros(n, np.float32),
    )
    bc = BCConfig(steps=120, batch_size=32)
    losses = {s: train_atari_bc(demos, s, n_actions=6, config=bc, seed=0).train_loss for s in ("original", "confounded")}
    assert losses["confounded"] < 0.1 < 1.5 < losses["original"], losses  # chance is ln 6 = 1.79


def test_training_env_builds_in_subprocesses(monkeypatch):
    """On a many-core (GPU) machine the emulators run in SubprocVecEnv children, which must find the ROMs."""
    from stable_baselines3.common.vec_env import SubprocVecEnv

    from causalcore.data import expert_configs, experts
    from causalcore.envs.environments import get_spec

    monkeypatch.setattr(experts.os, "cpu_count", lambda: 16)
    venv = experts.make_training_env(get_spec("pong"), replace(expert_configs.ATARI_PPO, n_envs=2), seed=0)
    try:
        assert isinstance(venv.venv, SubprocVecEnv)
        assert venv.reset().shape == (2, 84, 84, 4)
    finally:
        venv.close()


def test_shipped_atari_experts_load_and_pass_checksums():
    from causalcore.data.experts import load_expert, read_manifest

    folder = experts_dir()
    games = [g for g in read_manifest(folder) if g in REGISTRY and REGISTRY[g].state == "image"]
    if not games:
        pytest.skip(f"no Atari expert in {folder}/manifest.json yet (train one with `ccil expert train --env pong`)")
    for game in games:
        expert = load_expert(game, folder)  # checksum verified before unpickling
        action = expert.act(np.zeros((2, 84, 84, 4), dtype=np.uint8))
        assert action.shape == (2,) and 0 <= action.min() and action.max() < n_actions(game)


def test_bad_input_gets_one_line_errors():
    with pytest.raises(ValueError, match="max_steps must be positive"):
        run_atari_episodes("pong", lambda o: np.zeros(len(o.frames)), 1, seed=0, max_steps=0)
    with pytest.raises(ValueError, match="n_episodes must be positive"):
        run_atari_episodes("pong", lambda o: np.zeros(len(o.frames)), 0, seed=0)
    vector = Demonstrations(
        episode=np.zeros(3, np.int32), step=np.arange(3, dtype=np.int32), obs=np.zeros((3, 2), np.float32),
        prev_action=np.zeros((3, 1), np.float32), action=np.zeros(3, np.int64), reward=np.zeros(3, np.float32),
    )
    with pytest.raises(ValueError, match=r"uint8 frames \[n, 2, 32, 32\]"):
        train_atari_bc(vector, "original", n_actions=6, config=BCConfig(), seed=0)
