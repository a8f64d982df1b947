"""Atari Pong, Enduro and UpNDown: the emulators and the two views of their frames (thesis ch. 3).

One emulator, two views of it. The expert (PPO, SB3's CnnPolicy) sees what it
was trained on: SB3's ``AtariWrapper`` (no-op starts, frame skip 4 with
max-pooling, 84x84 grey) and the last 4 frames stacked channel-last, zeros
before the first frame of an episode as in SB3's ``VecFrameStack``. The
imitator sees "32 by 32 pixel visual input" with "two frames from the
simulator" concatenated "so that the agent can infer e.g. velocities" (ch. 3):
each 84x84 frame resized to 32x32 with ``cv2.INTER_AREA``, the state at step
t being ``(frame[t-1], frame[t])``, uint8 [2, 32, 32].

Episode-boundary convention: at reset there is no earlier frame, so the first
state is ``(frame[0], frame[0])`` (the frame repeated), and the previous
action is the environment's ``reset_action`` (NOOP, 0). Episodes are full
games (``terminal_on_life_loss=False``) with unclipped rewards, capped at
``MAX_EPISODE_STEPS`` agent steps (108,000 emulator frames, the standard
30-minute Atari limit) or a smaller ``max_steps`` for CPU budgets.

``original`` and ``confounded`` share one demonstration file of un-drawn
frames plus the previous action; the confounded state is drawn from it per
batch ("the white digit indicates the past action", Fig 3.2;
``causalcore.envs.digits``), so both settings are cloned from the very same expert
trajectories (a paired comparison, as for vector states). The batched episode
driver is ``causalcore.envs.atari_rollout``, the demonstrations
``causalcore.data.atari_demos``, the imitator ``causalcore.imitation.atari_cnn``.
"""

from __future__ import annotations

import functools

import cv2
import gymnasium as gym
import numpy as np
import torch

from causalcore.envs.digits import draw_actions_
from causalcore.envs.environments import check_setting, get_spec, register_atari

FRAME_SIZE = 32  # imitator frames are FRAME_SIZE x FRAME_SIZE grey
N_FRAMES = 2  # consecutive frames per imitator state (an MDP state, ch. 3)
EXPERT_SIZE = 84  # the expert's frames (SB3 AtariWrapper)
EXPERT_STACK = 4  # the expert's stacked frames (SB3 VecFrameStack)
MAX_EPISODE_STEPS = 27_000  # agent steps = 108,000 emulator frames (30 minutes of play)
STATE_SHAPE = (N_FRAMES, FRAME_SIZE, FRAME_SIZE)


# --- environments ----------------------------------------------------------------


def check_image_env(env: str) -> str:
    spec = get_spec(env)
    if spec.state != "image":
        raise ValueError(f"{env} has vector states; causalcore.envs.atari serves pong, enduro and upndown")
    return env


def check_start(start: str) -> None:
    if start != "standard":
        raise ValueError(f"Atari games start with random no-ops only; use start 'standard', not {start!r}")


def make_ale(gym_id: str, **kwargs) -> gym.Env:
    """A raw ALE environment, registering the ROMs first.

    Module-level so that subprocess vectorized environments (SB3's
    SubprocVecEnv, spawned or forkserver) can import and call it: a child
    process has not imported ``ale_py`` and would not know the Atari ids.
    """
    register_atari()
    return gym.make(gym_id, **kwargs)


def make_eval_env(env: str) -> gym.Env:
    """The evaluation environment of expert and imitator: SB3's AtariWrapper, full games, raw rewards."""
    from stable_baselines3.common.atari_wrappers import AtariWrapper

    spec = get_spec(check_image_env(env))
    return AtariWrapper(make_ale(spec.gym_id, **spec.make_kwargs), clip_reward=False, terminal_on_life_loss=False)


@functools.cache
def n_actions(env: str) -> int:
    """The number of discrete actions of a game (Pong 6, Enduro 9, UpNDown 6)."""
    probe = make_ale(get_spec(check_image_env(env)).gym_id)
    try:
        return int(probe.action_space.n)
    finally:
        probe.close()


def downsample(frame: np.ndarray) -> np.ndarray:
    """The imitator's frame from the expert's: uint8 [84, 84] (or [84, 84, 1]) -> [32, 32]."""
    frame = np.asarray(frame)
    if frame.ndim == 3:
        frame = frame[..., 0]
    return cv2.resize(frame, (FRAME_SIZE, FRAME_SIZE), interpolation=cv2.INTER_AREA)


def pair_frames(frames: np.ndarray) -> np.ndarray:
    """The states of one episode from its frames: [T, 32, 32] -> [T, 2, 32, 32].

    State t is (frame[t-1], frame[t]); state 0 is (frame[0], frame[0]).
    """
    prev = np.concatenate([frames[:1], frames[:-1]], axis=0)  # [T, 32, 32]
    return np.stack([prev, frames], axis=1)  # [T, 2, 32, 32]


def imitator_states(frames, prev_action, setting: str, n_actions: int):
    """The imitator's input in a setting: the frames, with the previous action drawn if confounded.

    frames: uint8 [B, 2, 32, 32] (numpy or torch); prev_action: [B] action indices.
    Returns a new array of the same type (the input is left un-drawn).
    """
    check_setting(setting)
    out = frames.clone() if isinstance(frames, torch.Tensor) else np.array(frames, copy=True)
    if setting == "confounded":
        draw_actions_(out, prev_action, n_actions)
    return out
