"""Atari demonstrations: the expert's games written to Parquet game by game, as un-drawn 32x32 frame pairs.

Both settings share the file: the confounded state is drawn from it per batch
(``causalcore.envs.atari.imitator_states``), so their comparison is paired.
Beside each state, column ``ram`` holds the emulator's 128 bytes of RAM at the
step whose frame is the state's newest (``ale.getRAM()``): the ground truth of
the representation probes (``causalcore.envs.atari_ram``), read by ``load_ram``.
Files written with a ``view`` (``causalcore.envs.frame_views``, 64x64 max-pooled
say) hold, in column ``view``, the state's newest frame in that view, taken from
the same 84x84 frame as the imitator's; ``load_view`` pairs them into states.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import replace
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from causalcore.data import seeds
from causalcore.data.atomic import atomic_path
from causalcore.data.demonstrations import (
    Demonstrations,
    demo_schema,
    iter_demo_batches,
    read_parquet_metadata,
)
from causalcore.data.tables import ResultsError
from causalcore.envs.atari import (
    MAX_EPISODE_STEPS,
    STATE_SHAPE,
    check_image_env,
    check_start,
    pair_frames,
)
from causalcore.envs.atari_ram import RAM_SIZE
from causalcore.envs.atari_rollout import EpisodeTrace, _drive, _Slot
from causalcore.envs.frame_views import IMITATOR_VIEW, pair_states, view_name

RAM_TYPE = pa.list_(pa.uint8(), RAM_SIZE)


def frame_demo_schema(view: tuple[int, str] | None = None):
    """The demonstration schema for frames: uint8 obs [2, 32, 32], one discrete previous action, uint8 ram [128];
    with a ``view`` other than the imitator's, uint8 view [S * S] (frame t in that view) and its name in the metadata."""
    schema = demo_schema(STATE_SHAPE, np.uint8, 1, True).append(pa.field("ram", RAM_TYPE))
    note = b"state t = (frame[t-1], frame[t]), state 0 = (frame[0], frame[0]); no digit drawn; ram at frame[t]"
    meta = {**schema.metadata, b"frames": note}
    name = None if view is None else view_name(*view)
    if name is not None:
        schema = schema.append(pa.field("view", pa.list_(pa.uint8(), view[0] * view[0])))
        meta[b"view"] = name.encode()
    return schema.with_metadata(meta)


def _episode_table(trace: EpisodeTrace, rows: int, schema: pa.Schema) -> pa.Table:
    t = min(rows, len(trace.action))
    demos = Demonstrations(
        episode=np.full(t, trace.episode, dtype=np.int32),
        step=np.arange(t, dtype=np.int32),
        obs=pair_frames(trace.frames[:t]),  # [t, 2, 32, 32]
        prev_action=trace.prev_action[:t, None].astype(np.float32),  # [t, 1]
        action=trace.action[:t],
        reward=trace.reward[:t],
    )
    ram = pa.FixedSizeListArray.from_arrays(pa.array(trace.ram[:t].reshape(-1), type=pa.uint8()), RAM_SIZE)  # [t, 128]
    table = demos.to_arrow().append_column(schema.field("ram"), ram)
    if "view" in schema.names:
        size = trace.view.shape[-1]
        view = pa.FixedSizeListArray.from_arrays(pa.array(trace.view[:t].reshape(-1), type=pa.uint8()), size * size)  # [t, S*S]
        table = table.append_column(schema.field("view"), view)
    return table.replace_schema_metadata(schema.metadata)


def load_view(path: str | Path, size: int, downsample: str, max_rows: int | None = None) -> np.ndarray:
    """The states of an Atari demonstration file in the view it was written with: uint8 [n, 2, S, S], in row order.

    State t is (frame[t-1], frame[t]) of its game, the first state its frame twice, as the imitator's.
    """
    name = view_name(size, downsample)
    meta = read_parquet_metadata(path)
    stored = (meta.metadata or {}).get(b"view", b"").decode()
    if name is None or stored != name:
        raise ResultsError(f"{path}: its states are stored in view {stored or 'none (the 32x32 imitator frames only)'}, "
                           f"not {name or '32area'}; write the demonstrations with that view")  # fmt: skip
    n = meta.num_rows if max_rows is None else max_rows
    if n > meta.num_rows:
        raise ValueError(f"{path}: asked for {n} rows, only {meta.num_rows} exist")
    frames = np.empty((n, size, size), np.uint8)
    step = np.empty(n, np.int64)
    read = 0
    for batch in iter_demo_batches(path, columns=["view", "step"]):
        take = min(batch.num_rows, n - read)
        frames[read : read + take] = batch.column(0).flatten().to_numpy(zero_copy_only=False)[: take * size * size].reshape(take, size, size)
        step[read : read + take] = batch.column(1).to_numpy()[:take]
        read += take
        if read >= n:
            break
    return pair_states(frames, step)  # [n, 2, S, S]


def in_view(demos: Demonstrations, path: str | Path, view: tuple[int, str]) -> Demonstrations:
    """The same samples (``path``'s first rows, as loaded) with their states in ``view``; unchanged in the imitator's own frames."""
    if tuple(view) == IMITATOR_VIEW:
        return demos
    return replace(demos, obs=load_view(path, *view, max_rows=len(demos)))


def load_ram(path: str | Path, max_rows: int | None = None) -> np.ndarray:
    """The RAM beside each state of an Atari demonstration file, in row order: uint8 [n, 128]."""
    meta = read_parquet_metadata(path)
    if "ram" not in meta.schema.to_arrow_schema().names:
        raise ResultsError(f"{path}: no RAM recorded beside its frames (written before RAM was); delete it and rerun")
    n = meta.num_rows if max_rows is None else max_rows
    if n > meta.num_rows:
        raise ValueError(f"{path}: asked for {n} RAM rows, only {meta.num_rows} exist")
    out = np.empty((n, RAM_SIZE), np.uint8)
    read = 0
    for batch in iter_demo_batches(path, columns=["ram"]):
        take = min(batch.num_rows, n - read)
        out[read : read + take] = batch.column(0).flatten().to_numpy(zero_copy_only=False)[: take * RAM_SIZE].reshape(take, RAM_SIZE)
        read += take
        if read >= n:
            break
    return out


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
    view: tuple[int, str] | None = None,
) -> Path:
    """Write ``n_samples`` expert samples from whole games to Parquet, episode by episode.

    ``act`` maps the expert's frames [B, 84, 84, 4] to actions (``Expert.act``).
    Each finished game is appended as it ends (the samples never sit in memory
    together) to a temporary file, renamed into place once complete; the last
    game is cut at ``n_samples`` rows, so sizes are prefixes of whole games.
    One emulator runs per ``samples_per_game`` requested samples (at most
    ``max_parallel``), and a new game starts only while the games written and
    running may still fall short of ``n_samples`` (little is played in vain).
    ``view`` (size, downsample): each state's frames in that view too (column ``view``, ``load_view``).
    """
    check_image_env(env)
    check_start(start)
    if n_samples <= 0:
        raise ValueError(f"the number of demonstrations must be positive, got {n_samples}")
    path = Path(path)
    schema = frame_demo_schema(view)
    view = view if "view" in schema.names else None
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

    with atomic_path(path) as tmp:
        # zstd without dictionaries: pixels gain nothing from a dictionary, and write ~3x faster without.
        with pq.ParquetWriter(tmp, schema, compression="zstd", use_dictionary=False) as writer:

            def finish(slot: _Slot, trace: EpisodeTrace | None) -> bool:
                nonlocal written
                lengths.append(slot.length)
                part = _episode_table(trace, n_samples - written, schema)
                writer.write_table(part)
                written += part.num_rows
                if progress is not None:
                    progress(part.num_rows)
                return written >= n_samples

            n_slots = max(1, min(max_parallel, -(-n_samples // samples_per_game)))
            act_fn = lambda obs: act(obs.expert_frames)  # noqa: E731
            _drive(env, act_fn, n_slots, seeds.demo_seed(seed), next_episode, finish, max_steps=max_steps, record=True, view=view)
        if written < n_samples:
            raise RuntimeError(f"{env}: collected {written} of {n_samples} demonstrations")
    return path
