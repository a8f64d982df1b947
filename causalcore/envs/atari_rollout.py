"""Batched Atari episodes: many emulators stepped together, one policy call per step (thesis ch. 3).

Each step hands the policy both views of every running game (``AtariObs``):
the expert's 84x84x4 stack and the imitator's un-drawn 32x32 frame pair with
the previous action, and, when asked, another view of the same frames
(``causalcore.envs.frame_views``: 64x64 max-pooled, say) for a representation
that sees more than the imitator. Episode ``j`` of a run with seed ``s`` resets with
``episode_seed(s, j)`` (``causalcore.envs.rollout``): every policy evaluated
with the same seed meets the same no-op starts.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import NamedTuple

import gymnasium as gym
import numpy as np

from causalcore.envs.atari import (
    EXPERT_SIZE,
    EXPERT_STACK,
    MAX_EPISODE_STEPS,
    check_start,
    downsample,
    make_eval_env,
)
from causalcore.envs.environments import get_spec
from causalcore.envs.frame_views import check_view, frame_view
from causalcore.envs.rollout import Episodes, episode_seed


class AtariObs(NamedTuple):
    """One step of a batch of episodes, in both views."""

    expert_frames: np.ndarray | None  # uint8 [B, 84, 84, 4], newest frame last (None: imitator-only runs)
    frames: np.ndarray  # uint8 [B, 2, 32, 32], (previous, current), un-drawn
    prev_action: np.ndarray  # int64 [B]
    episode: np.ndarray | None = None  # int64 [B], each game's index in its run (a policy per game: pi_mix)
    view: np.ndarray | None = None  # uint8 [B, 2, S, S], (previous, current) in the run's frame view, un-drawn (None: not asked)


AtariActFn = Callable[[AtariObs], np.ndarray]


@dataclass
class _Slot:
    env: gym.Env
    episode: int = -1
    # The expert's last 4 frames, kept channel-first [4, 84, 84] so the shift is one contiguous copy.
    stack: np.ndarray = field(default_factory=lambda: np.zeros((EXPERT_STACK, EXPERT_SIZE, EXPERT_SIZE), np.uint8))
    previous: np.ndarray | None = None  # [32, 32]
    current: np.ndarray | None = None  # [32, 32]
    prev_action: int = 0
    ret: float = 0.0
    length: int = 0
    ram: np.ndarray | None = None  # uint8 [128], the emulator's RAM when ``current`` was shown (recording only)
    trace: tuple[list, list, list, list, list, list] | None = None  # frames, prev actions, actions, rewards, RAM, views
    view: tuple[int, str] | None = None  # (size, downsample) of the extra view kept beside the imitator's frames
    view_previous: np.ndarray | None = None  # [S, S]
    view_current: np.ndarray | None = None  # [S, S]

    def _view_of(self, obs: np.ndarray) -> np.ndarray | None:
        return None if self.view is None else frame_view(obs[None, :, :, 0], *self.view)[0]  # [S, S]

    def reset(self, episode: int, seed: int, reset_action: int, record: bool) -> None:
        obs, _ = self.env.reset(seed=episode_seed(seed, episode))
        self.episode, self.ret, self.length, self.prev_action = episode, 0.0, 0, reset_action
        self.stack[...] = 0  # SB3 VecFrameStack: zeros before the first frame
        self.stack[-1] = obs[..., 0]
        self.current = downsample(obs)
        self.previous = self.current  # no earlier frame: the first frame twice
        self.view_current = self.view_previous = self._view_of(obs)
        self.trace = ([], [], [], [], [], []) if record else None
        self.ram = self._read_ram() if record else None

    def _read_ram(self) -> np.ndarray:
        return self.env.unwrapped.ale.getRAM().copy()  # [128]; the emulator reuses its buffer

    def step(self, action: int) -> bool:
        """Play one agent step (4 emulator frames); True when the game is over."""
        if self.trace is not None:
            self.trace[0].append(self.current)
            self.trace[1].append(self.prev_action)
            self.trace[2].append(action)
            self.trace[4].append(self.ram)
            self.trace[5].append(self.view_current)
        obs, reward, terminated, truncated, _ = self.env.step(action)
        self.ret += float(reward)
        self.length += 1
        if self.trace is not None:
            self.trace[3].append(float(reward))
        self.stack[:-1] = self.stack[1:]  # [4, 84, 84], oldest frame out (numpy handles the overlap)
        self.stack[-1] = obs[..., 0]
        self.previous, self.current = self.current, downsample(obs)
        self.view_previous, self.view_current = self.view_current, self._view_of(obs)
        self.prev_action = action
        if self.trace is not None:
            self.ram = self._read_ram()  # after the frame skip: the RAM of the last emulator frame of ``current``
        return bool(terminated or truncated)

    def recorded(self) -> EpisodeTrace:
        frames, prevs, actions, rewards, ram, views = self.trace
        return EpisodeTrace(
            self.episode,
            np.stack(frames),  # [T, 32, 32]
            np.asarray(prevs, dtype=np.int64),
            np.asarray(actions, dtype=np.int64),
            np.asarray(rewards, dtype=np.float32),
            np.stack(ram),  # [T, 128]
            None if self.view is None else np.stack(views),  # [T, S, S]
        )


@dataclass(frozen=True)
class EpisodeTrace:
    """A recorded episode: the imitator's view of every step."""

    episode: int
    frames: np.ndarray  # uint8 [T, 32, 32], frame t of step t (the state is (frame[t-1], frame[t]))
    prev_action: np.ndarray  # int64 [T]
    action: np.ndarray  # int64 [T]
    reward: np.ndarray  # float32 [T]
    ram: np.ndarray  # uint8 [T, 128], the emulator's RAM at frame t (``causalcore.envs.atari_ram`` reads it)
    view: np.ndarray | None = None  # uint8 [T, S, S], frame t in the run's extra view (None: none asked)


NextEpisode = Callable[[list[_Slot]], "int | None"]  # running games -> index of the next game, or None


FinishEpisode = Callable[[_Slot, "EpisodeTrace | None"], bool]  # a finished game -> stop everything?


def _drive(
    env: str,
    act: AtariActFn,
    n_slots: int,
    seed: int,
    next_episode: NextEpisode,
    finish: FinishEpisode,
    *,
    max_steps: int,
    record: bool,
    expert_view: bool = True,
    view: tuple[int, str] | None = None,
) -> None:
    """Step up to ``n_slots`` emulators together, one ``act`` call per step for all of them.

    A free emulator starts the game ``next_episode(running)`` names (None: stay
    idle); ``finish`` is told of every finished game and returns True to stop.
    Without ``expert_view`` the 84x84x4 stacks are not handed to ``act`` (None). ``view``
    (size, downsample): ``AtariObs.view`` holds the frames in that view too, and so do the traces.
    """
    if max_steps <= 0:
        raise ValueError(f"max_steps must be positive, got {max_steps}")
    if view is not None:
        check_view(*view)
        view = (int(view[0]), str(view[1]))
    reset_action = int(get_spec(env).reset_action)
    slots = [_Slot(make_eval_env(env), view=view) for _ in range(n_slots)]
    active: list[_Slot] = []
    try:
        for slot in slots:
            j = next_episode(active)
            if j is None:
                break
            slot.reset(j, seed, reset_action, record)
            active.append(slot)
        while active:
            obs = AtariObs(
                # [B, 4, 84, 84] -> a channel-last view [B, 84, 84, 4] (SB3 transposes it back, no copy lost)
                expert_frames=np.stack([s.stack for s in active]).transpose(0, 2, 3, 1) if expert_view else None,
                frames=np.stack([np.stack([s.previous, s.current]) for s in active]),  # [B, 2, 32, 32]
                prev_action=np.array([s.prev_action for s in active], dtype=np.int64),  # [B]
                episode=np.array([s.episode for s in active], dtype=np.int64),  # [B]
                view=None if view is None else np.stack([np.stack([s.view_previous, s.view_current]) for s in active]),  # [B, 2, S, S]
            )
            actions = np.asarray(act(obs)).reshape(-1)  # [B]
            if len(actions) != len(active):
                raise ValueError(f"the policy returned {len(actions)} actions for {len(active)} games")
            done = [slot.step(int(a)) or slot.length >= max_steps for slot, a in zip(active, actions, strict=True)]
            running = [s for s, d in zip(active, done, strict=True) if not d]
            for slot in (s for s, d in zip(active, done, strict=True) if d):
                if finish(slot, slot.recorded() if record else None):
                    return
                j = next_episode(running)
                if j is not None:
                    slot.reset(j, seed, reset_action, record)
                    running.append(slot)
            active = running
    finally:
        for slot in slots:
            slot.env.close()


def run_atari_episodes(
    env: str,
    act: AtariActFn,
    n_episodes: int,
    seed: int,
    *,
    max_steps: int = MAX_EPISODE_STEPS,
    max_parallel: int = 64,
    expert_view: bool = True,
    progress: Callable[[int], None] | None = None,
    view: tuple[int, str] | None = None,
) -> Episodes:
    """Run ``n_episodes`` full games, up to ``max_parallel`` at a time, one ``act`` call per step.

    Episode j resets with seed ``episode_seed(seed, j)``: every policy evaluated
    with the same seed meets the same no-op starts (common random numbers).
    A game still running after ``max_steps`` steps ends there (its partial return counts).
    ``view`` (size, downsample): ``act`` also gets the frames in that view (``AtariObs.view``).
    """
    if n_episodes <= 0:
        raise ValueError(f"n_episodes must be positive, got {n_episodes}")
    returns = np.zeros(n_episodes)
    lengths = np.zeros(n_episodes, dtype=np.int64)
    launched = 0

    def next_episode(_running: list[_Slot]) -> int | None:
        nonlocal launched
        if launched >= n_episodes:
            return None
        launched += 1
        return launched - 1

    def finish(slot: _Slot, _trace: EpisodeTrace | None) -> bool:
        returns[slot.episode], lengths[slot.episode] = slot.ret, slot.length
        if progress is not None:
            progress(1)
        return False

    n_slots = min(max_parallel, n_episodes)
    _drive(env, act, n_slots, seed, next_episode, finish, max_steps=max_steps, record=False, expert_view=expert_view, view=view)
    return Episodes(returns, lengths)


def expert_act(expert) -> AtariActFn:
    """An ``AtariActFn`` of an expert acting on its own view (``Expert.act`` on [B, 84, 84, 4])."""
    return lambda obs: expert.act(obs.expert_frames)


def evaluate_atari_expert(
    expert, n_episodes: int, seed: int, start: str = "standard", *, max_steps: int = MAX_EPISODE_STEPS
) -> Episodes:
    """The expert's full-game returns (the raw game score, unclipped), mean ± std in the manifest."""
    check_start(start)
    return run_atari_episodes(expert.env, expert_act(expert), n_episodes, seed, max_steps=max_steps)
