"""Atari Pong, Enduro and UpNDown: frames, demonstrations, the imitator and its evaluation (thesis ch. 3).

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
``causalcore.digits``), so both settings are cloned from the very same expert
trajectories (a paired comparison, as for vector states).
"""

from __future__ import annotations

import functools
import os
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import NamedTuple

import cv2
import gymnasium as gym
import numpy as np
import pyarrow.parquet as pq
import torch
from torch import nn

from causalcore.bc import BCConfig, BCResult
from causalcore.data import Demonstrations, demo_schema
from causalcore.digits import draw_actions_
from causalcore.envs import check_setting, get_spec, register_atari
from causalcore.rollout import Episodes, episode_seed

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
        raise ValueError(f"{env} has vector states; causalcore.atari serves pong, enduro and upndown")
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


# --- batched episodes ------------------------------------------------------------------


class AtariObs(NamedTuple):
    """One step of a batch of episodes, in both views."""

    expert_frames: np.ndarray | None  # uint8 [B, 84, 84, 4], newest frame last (None: imitator-only runs)
    frames: np.ndarray  # uint8 [B, 2, 32, 32], (previous, current), un-drawn
    prev_action: np.ndarray  # int64 [B]
    episode: np.ndarray | None = None  # int64 [B], each game's index in its run (a policy per game: pi_mix)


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
    trace: tuple[list, list, list, list] | None = None  # frames, prev actions, actions, rewards

    def reset(self, episode: int, seed: int, reset_action: int, record: bool) -> None:
        obs, _ = self.env.reset(seed=episode_seed(seed, episode))
        self.episode, self.ret, self.length, self.prev_action = episode, 0.0, 0, reset_action
        self.stack[...] = 0  # SB3 VecFrameStack: zeros before the first frame
        self.stack[-1] = obs[..., 0]
        self.current = downsample(obs)
        self.previous = self.current  # no earlier frame: the first frame twice
        self.trace = ([], [], [], []) if record else None

    def step(self, action: int) -> bool:
        """Play one agent step (4 emulator frames); True when the game is over."""
        if self.trace is not None:
            self.trace[0].append(self.current)
            self.trace[1].append(self.prev_action)
            self.trace[2].append(action)
        obs, reward, terminated, truncated, _ = self.env.step(action)
        self.ret += float(reward)
        self.length += 1
        if self.trace is not None:
            self.trace[3].append(float(reward))
        self.stack[:-1] = self.stack[1:]  # [4, 84, 84], oldest frame out (numpy handles the overlap)
        self.stack[-1] = obs[..., 0]
        self.previous, self.current = self.current, downsample(obs)
        self.prev_action = action
        return bool(terminated or truncated)

    def recorded(self) -> EpisodeTrace:
        frames, prevs, actions, rewards = self.trace
        return EpisodeTrace(
            self.episode,
            np.stack(frames),  # [T, 32, 32]
            np.asarray(prevs, dtype=np.int64),
            np.asarray(actions, dtype=np.int64),
            np.asarray(rewards, dtype=np.float32),
        )


@dataclass(frozen=True)
class EpisodeTrace:
    """A recorded episode: the imitator's view of every step."""

    episode: int
    frames: np.ndarray  # uint8 [T, 32, 32], frame t of step t (the state is (frame[t-1], frame[t]))
    prev_action: np.ndarray  # int64 [T]
    action: np.ndarray  # int64 [T]
    reward: np.ndarray  # float32 [T]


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
) -> None:
    """Step up to ``n_slots`` emulators together, one ``act`` call per step for all of them.

    A free emulator starts the game ``next_episode(running)`` names (None: stay
    idle); ``finish`` is told of every finished game and returns True to stop.
    Without ``expert_view`` the 84x84x4 stacks are not handed to ``act`` (None).
    """
    if max_steps <= 0:
        raise ValueError(f"max_steps must be positive, got {max_steps}")
    reset_action = int(get_spec(env).reset_action)
    slots = [_Slot(make_eval_env(env)) for _ in range(n_slots)]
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
) -> Episodes:
    """Run ``n_episodes`` full games, up to ``max_parallel`` at a time, one ``act`` call per step.

    Episode j resets with seed ``episode_seed(seed, j)``: every policy evaluated
    with the same seed meets the same no-op starts (common random numbers).
    A game still running after ``max_steps`` steps ends there (its partial return counts).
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
    _drive(env, act, n_slots, seed, next_episode, finish, max_steps=max_steps, record=False, expert_view=expert_view)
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


# --- demonstrations -------------------------------------------------------------------


def frame_demo_schema():
    """The demonstration schema for frames: uint8 obs [2, 32, 32], one discrete previous action."""
    schema = demo_schema(STATE_SHAPE, np.uint8, 1, True)
    note = b"state t = (frame[t-1], frame[t]), state 0 = (frame[0], frame[0]); no digit drawn"
    return schema.with_metadata({**schema.metadata, b"frames": note})


def _episode_demos(trace: EpisodeTrace, rows: int) -> Demonstrations:
    t = min(rows, len(trace.action))
    return Demonstrations(
        episode=np.full(t, trace.episode, dtype=np.int32),
        step=np.arange(t, dtype=np.int32),
        obs=pair_frames(trace.frames[:t]),  # [t, 2, 32, 32]
        prev_action=trace.prev_action[:t, None].astype(np.float32),  # [t, 1]
        action=trace.action[:t],
        reward=trace.reward[:t],
    )


def write_atari_demos(
    env: str,
    act: Callable[[np.ndarray], np.ndarray],
    n_samples: int,
    seed: int,
    path: str | Path,
    *,
    start: str = "standard",
    max_steps: int = MAX_EPISODE_STEPS,
    max_parallel: int = 16,
    samples_per_game: int = 1000,
    progress: Callable[[int], None] | None = None,
) -> Path:
    """Write ``n_samples`` expert samples from whole games to Parquet, episode by episode.

    ``act`` maps the expert's frames [B, 84, 84, 4] to actions (``Expert.act``).
    Each finished game is appended as it ends (the samples never sit in memory
    together) to a temporary file, renamed into place once complete; the last
    game is cut at ``n_samples`` rows, so sizes are prefixes of whole games.
    One emulator runs per ``samples_per_game`` requested samples (at most
    ``max_parallel``), and a new game starts only while the games written and
    running may still fall short of ``n_samples`` (little is played in vain).
    """
    check_image_env(env)
    check_start(start)
    if n_samples <= 0:
        raise ValueError(f"the number of demonstrations must be positive, got {n_samples}")
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    os.close(fd)
    schema = frame_demo_schema()
    written = 0
    launched = 0
    lengths: list[int] = []

    def next_episode(running: list[_Slot]) -> int | None:
        nonlocal launched
        typical = int(np.mean(lengths)) if lengths else 0  # a running game will likely last this long
        if written + sum(max(s.length, typical) for s in running) >= n_samples:
            return None
        launched += 1
        return launched - 1

    try:
        # zstd without dictionaries: pixels gain nothing from a dictionary, and write ~3x faster without.
        with pq.ParquetWriter(tmp, schema, compression="zstd", use_dictionary=False) as writer:

            def finish(slot: _Slot, trace: EpisodeTrace | None) -> bool:
                nonlocal written
                lengths.append(slot.length)
                part = _episode_demos(trace, n_samples - written)
                writer.write_table(part.to_arrow().replace_schema_metadata(schema.metadata))
                written += len(part)
                if progress is not None:
                    progress(len(part))
                return written >= n_samples

            n_slots = max(1, min(max_parallel, -(-n_samples // samples_per_game)))
            act_fn = lambda obs: act(obs.expert_frames)  # noqa: E731
            _drive(env, act_fn, n_slots, seed * 7919, next_episode, finish, max_steps=max_steps, record=True)
        if written < n_samples:
            raise RuntimeError(f"{env}: collected {written} of {n_samples} demonstrations")
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


# --- the imitator -----------------------------------------------------------------------


class AtariCNN(nn.Module):
    """The thesis's "6 layer convolutional neural network" on [2, 32, 32] frames.

    Four 3x3 convolutions (the first at full resolution, so the 3x5 digit's
    single pixels reach the network; then three of stride 2: 32 -> 16 -> 8 -> 4)
    and two linear layers, ReLU between; logits over the game's actions,
    trained with cross-entropy. Input uint8 pixels are scaled to [0, 1].
    """

    kind = "atari-cnn"

    def __init__(self, n_actions: int, *, channels: tuple[int, ...] = (16, 32, 32, 64), hidden: int = 256):
        super().__init__()
        if n_actions <= 1:
            raise ValueError(f"an Atari imitator needs at least 2 actions, got {n_actions}")
        if len(channels) != 4:
            raise ValueError(f"channels must name 4 convolutions, got {channels}")
        self.n_actions, self.channels, self.hidden = n_actions, tuple(channels), hidden
        self.discrete = True
        c1, c2, c3, c4 = channels
        self.net = nn.Sequential(
            nn.Conv2d(N_FRAMES, c1, 3, stride=1, padding=1), nn.ReLU(),  # [B, c1, 32, 32]
            nn.Conv2d(c1, c2, 3, stride=2, padding=1), nn.ReLU(),  # [B, c2, 16, 16]
            nn.Conv2d(c2, c3, 3, stride=2, padding=1), nn.ReLU(),  # [B, c3, 8, 8]
            nn.Conv2d(c3, c4, 3, stride=2, padding=1), nn.ReLU(),  # [B, c4, 4, 4]
            nn.Flatten(),  # [B, 16 * c4]
            nn.Linear(16 * c4, hidden), nn.ReLU(),  # [B, hidden]
            nn.Linear(hidden, n_actions),  # [B, A]
        )  # fmt: skip

    def forward(self, frames: torch.Tensor) -> torch.Tensor:
        """frames: [B, 2, 32, 32] uint8 (or floats in [0, 255]) -> logits [B, A]."""
        x = frames.to(torch.float32) / 255.0  # [B, 2, 32, 32]
        return self.net(x)

    def config(self) -> dict:
        return dict(kind=self.kind, n_actions=self.n_actions, channels=list(self.channels), hidden=self.hidden)

    @classmethod
    def from_config(cls, config: dict) -> AtariCNN:
        return cls(config["n_actions"], channels=tuple(config["channels"]), hidden=config["hidden"])


def seeded_cnn_init_(module: nn.Module, generator: torch.Generator) -> None:
    """PyTorch's default init of Conv2d and Linear layers, drawn from ``generator`` (never the global seed)."""
    import math

    for layer in module.modules():
        if isinstance(layer, nn.Conv2d | nn.Linear):
            nn.init.kaiming_uniform_(layer.weight, a=math.sqrt(5), generator=generator)
            fan_in = layer.weight[0].numel()
            bound = 1 / math.sqrt(fan_in)
            nn.init.uniform_(layer.bias, -bound, bound, generator=generator)


def _check_frames(demos: Demonstrations) -> None:
    if demos.obs.dtype != np.uint8 or demos.obs.shape[1:] != STATE_SHAPE:
        raise ValueError(
            f"Atari demonstrations hold uint8 frames [n, 2, 32, 32], got {demos.obs.dtype} {demos.obs.shape}; "
            "regenerate them with causalcore.atari.write_atari_demos"
        )
    if not demos.discrete:
        raise ValueError("Atari demonstrations have discrete actions")


def _shared_tensor(array: np.ndarray) -> torch.Tensor:
    """A tensor on the array's memory (no copy). Arrow-backed arrays are read-only; they are only read here."""
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)  # "The given NumPy array is not writable"
        return torch.from_numpy(np.ascontiguousarray(array))


def train_atari_bc(
    demos: Demonstrations, setting: str, *, n_actions: int, config: BCConfig, seed: int
) -> BCResult:
    """Behavioural cloning of the CNN on one setting's states (cross-entropy, Adam).

    The frames stay one uint8 array (shared with torch, no float copy of the
    data set: 800,000 samples are 1.6 GB); each minibatch is gathered, drawn
    with the previous action if confounded, and scaled to [0, 1] on its own.
    ``config``'s steps, batch_size, learning_rate and weight_decay apply
    (``hidden`` and ``n_layers`` describe the vector MLP); minibatches and the
    initialization come from ``torch.Generator(seed)``.
    """
    check_setting(setting)
    _check_frames(demos)
    if config.graphs != "all-ones":
        raise ValueError(f"image behavioural cloning is plain BC (graphs 'all-ones'), got {config.graphs!r}")
    if len(demos) == 0:
        raise ValueError("behavioural cloning needs at least one demonstration")
    frames = _shared_tensor(demos.obs)  # [n, 2, 32, 32] uint8, no copy
    prev = torch.as_tensor(demos.prev_action[:, 0], dtype=torch.long)  # [n]
    target = torch.as_tensor(demos.action, dtype=torch.long)  # [n]
    generator = torch.Generator().manual_seed(seed)
    with torch.random.fork_rng(devices=[]):  # the layers' default init would advance the global RNG
        model = AtariCNN(n_actions)
    seeded_cnn_init_(model, generator)
    optimizer = torch.optim.Adam(model.parameters(), lr=config.learning_rate, weight_decay=config.weight_decay)
    n = len(frames)
    batch = min(config.batch_size, n)
    model.train()
    start = time.perf_counter()
    for _ in range(config.steps):
        idx = torch.randint(0, n, (batch,), generator=generator)  # [B]
        x = imitator_states(frames[idx], prev[idx], setting, n_actions)  # [B, 2, 32, 32] uint8
        loss = nn.functional.cross_entropy(model(x), target[idx])
        optimizer.zero_grad(set_to_none=True)
        loss.backward()
        optimizer.step()
    elapsed = time.perf_counter() - start
    model.eval()
    train_loss = atari_dataset_loss(model, demos, setting)
    return BCResult(model=model, train_loss=train_loss, samples_per_second=config.steps * batch / max(elapsed, 1e-9))


@torch.no_grad()
def atari_dataset_loss(model: AtariCNN, demos: Demonstrations, setting: str, *, batch_rows: int = 1024) -> float:
    """Mean cross-entropy over a data set, in chunks of ``batch_rows`` (never a float copy of it)."""
    _check_frames(demos)
    total = 0.0
    for lo in range(0, len(demos), batch_rows):
        hi = min(lo + batch_rows, len(demos))
        frames = _shared_tensor(demos.obs[lo:hi])  # [b, 2, 32, 32]
        prev = torch.as_tensor(demos.prev_action[lo:hi, 0], dtype=torch.long)  # [b]
        x = imitator_states(frames, prev, setting, model.n_actions)
        target = torch.as_tensor(demos.action[lo:hi], dtype=torch.long)
        total += float(nn.functional.cross_entropy(model(x), target, reduction="sum"))
    return total / len(demos)


class ImitatorPolicy:
    """The batched, greedy act function of an imitator on its own 32x32 two-frame state.

    Confounded: the digit drawn is the imitator's *own* previous action (what
    the emulator ran), not the expert's: where their choices part, the
    imitator meets states the demonstrations never showed (ch. 3).
    """

    def __init__(self, model: AtariCNN, setting: str):
        self.model, self.setting = model, check_setting(setting)

    @torch.no_grad()
    def __call__(self, obs: AtariObs) -> np.ndarray:
        x = imitator_states(torch.from_numpy(obs.frames), torch.from_numpy(obs.prev_action), self.setting, self.model.n_actions)
        return self.model(x).argmax(dim=-1).numpy()  # [B]


def evaluate_atari_imitator(
    model: AtariCNN,
    env: str,
    setting: str,
    n_episodes: int,
    seed: int,
    start: str = "standard",
    *,
    max_steps: int = MAX_EPISODE_STEPS,
) -> np.ndarray:
    """Full-game returns of the imitator [n_episodes], all games batched (one forward pass per step)."""
    check_start(start)
    model.eval()
    policy = ImitatorPolicy(model, setting)
    return run_atari_episodes(env, policy, n_episodes, seed, max_steps=max_steps, expert_view=False).returns


def clone_and_score_atari(
    env: str,
    setting: str,
    train: Demonstrations,
    test: Demonstrations,
    *,
    bc: BCConfig,
    seed: int,
    n_eval_episodes: int,
    start: str = "standard",
    max_steps: int = MAX_EPISODE_STEPS,
):
    """``causalcore.diagnosis.clone_and_score`` for a game: train, held-out loss, reward."""
    from causalcore.diagnosis import ImitatorScore, eval_seed

    check_image_env(env)
    check_start(start)
    actions = n_actions(env)
    result = train_atari_bc(train, setting, n_actions=actions, config=bc, seed=seed)
    test_loss = atari_dataset_loss(result.model, test, setting)
    returns = evaluate_atari_imitator(result.model, env, setting, n_eval_episodes, eval_seed(seed), start, max_steps=max_steps)
    return ImitatorScore(result.train_loss, test_loss, float(np.mean(returns)), float(np.std(returns)), result.model)
