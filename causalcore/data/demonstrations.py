"""Expert demonstrations: a validated container and its Arrow schema.

One demonstration table serves both settings. Each row holds the original
state, the previous action and the expert's action; the ``confounded`` state
is the original state with the previous action appended. Both settings thus
see the very same expert trajectories, so their comparison is paired.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from causalcore.data.tables import ResultsError, read_parquet, write_parquet_atomic
from causalcore.envs.environments import check_setting


def demo_schema(obs_shape: tuple[int, ...], obs_dtype: np.dtype, action_size: int, discrete: bool) -> pa.Schema:
    """The Arrow schema of a demonstration table; shapes live in its metadata."""
    obs_type = pa.uint8() if np.dtype(obs_dtype) == np.uint8 else pa.float32()
    action_type = pa.int64() if discrete else pa.list_(pa.float32(), action_size)
    return pa.schema(
        [
            ("episode", pa.int32()),
            ("step", pa.int32()),
            ("obs", pa.list_(obs_type, int(np.prod(obs_shape)))),
            ("prev_action", pa.list_(pa.float32(), action_size)),
            ("action", action_type),
            ("reward", pa.float32()),
        ],
        metadata={
            "obs_shape": ",".join(map(str, obs_shape)),
            "discrete": "1" if discrete else "0",
        },
    )


@dataclass(frozen=True, kw_only=True)
class Demonstrations:
    """State-action pairs from expert episodes, in time order.

    obs: [n, *obs_shape] float32 (vector) or uint8 (frames); prev_action:
    [n, k] float32; action: [n] int64 (discrete) or [n, k] float32.
    """

    episode: np.ndarray
    step: np.ndarray
    obs: np.ndarray
    prev_action: np.ndarray
    action: np.ndarray
    reward: np.ndarray

    def __post_init__(self) -> None:
        n = len(self.obs)
        for name in ("episode", "step", "prev_action", "action", "reward"):
            if len(getattr(self, name)) != n:
                raise ValueError(f"demonstrations: {name} has {len(getattr(self, name))} rows, obs has {n}")
        if self.prev_action.ndim != 2:
            raise ValueError(f"demonstrations: prev_action must be [n, k], got shape {self.prev_action.shape}")
        if self.action.ndim not in (1, 2):
            raise ValueError(f"demonstrations: action must be [n] or [n, k], got shape {self.action.shape}")

    def __len__(self) -> int:
        return len(self.obs)

    @property
    def discrete(self) -> bool:
        return self.action.ndim == 1

    @property
    def n_episodes(self) -> int:
        return len(np.unique(self.episode))

    def head(self, n: int) -> Demonstrations:
        """The first ``n`` samples (datasets of growing size are nested)."""
        if n > len(self):
            raise ValueError(f"asked for {n} demonstrations, only {len(self)} exist")
        return Demonstrations(**{k: getattr(self, k)[:n] for k in _FIELDS})

    def states(self, setting: str) -> np.ndarray:
        """The imitator's input in a setting: [n, d] for vector states."""
        check_setting(setting)
        if self.obs.dtype == np.uint8:
            raise ValueError("image demonstrations are drawn per setting; use causalcore.envs.atari")
        if setting == "original":
            return self.obs.astype(np.float32, copy=False)
        return np.concatenate([self.obs, self.prev_action], axis=1).astype(np.float32, copy=False)

    def to_arrow(self) -> pa.Table:
        n = len(self)
        schema = demo_schema(self.obs.shape[1:], self.obs.dtype, self.prev_action.shape[1], self.discrete)
        obs_flat = np.ascontiguousarray(self.obs.reshape(n, -1))
        columns = [
            pa.array(self.episode.astype(np.int32)),
            pa.array(self.step.astype(np.int32)),
            _fixed_list(obs_flat, schema.field("obs").type),
            _fixed_list(self.prev_action.astype(np.float32), schema.field("prev_action").type),
            pa.array(self.action.astype(np.int64))
            if self.discrete
            else _fixed_list(self.action.astype(np.float32), schema.field("action").type),
            pa.array(self.reward.astype(np.float32)),
        ]
        return pa.Table.from_arrays(columns, schema=schema)

    @classmethod
    def from_arrow(cls, table: pa.Table) -> Demonstrations:
        meta = table.schema.metadata or {}
        if b"obs_shape" not in meta:
            raise ResultsError("not a demonstration table (no obs_shape metadata)")
        obs_shape = tuple(int(x) for x in meta[b"obs_shape"].decode().split(","))
        n = table.num_rows
        discrete = meta.get(b"discrete") == b"1"
        action = table.column("action")
        return cls(
            episode=table.column("episode").to_numpy(),
            step=table.column("step").to_numpy(),
            obs=_unlist(table.column("obs")).reshape(n, *obs_shape),
            prev_action=_unlist(table.column("prev_action")).reshape(n, -1),
            action=action.to_numpy() if discrete else _unlist(action).reshape(n, -1),
            reward=table.column("reward").to_numpy(),
        )


_FIELDS = ("episode", "step", "obs", "prev_action", "action", "reward")


def _fixed_list(values: np.ndarray, type_: pa.DataType) -> pa.FixedSizeListArray:
    flat = pa.array(values.reshape(-1), type=type_.value_type)
    return pa.FixedSizeListArray.from_arrays(flat, type_.list_size)


def _unlist(column: pa.ChunkedArray) -> np.ndarray:
    chunks = [chunk.flatten().to_numpy(zero_copy_only=False) for chunk in column.chunks]
    return np.concatenate(chunks) if chunks else np.zeros(0, dtype=np.float32)


def save_demos(demos: Demonstrations, path: str | Path) -> Path:
    return write_parquet_atomic(demos.to_arrow(), path)


def load_demos(path: str | Path, max_rows: int | None = None) -> Demonstrations:
    """Read demonstrations; with ``max_rows``, only the first rows are read from disk.

    Frames (uint8 obs) are read chunk by chunk into arrays allocated once, so
    the pixels sit in memory once (800,000 Atari samples are 1.6 GB).
    """
    if _holds_frames(path):
        return _load_frames(path, max_rows)
    if max_rows is None:
        return Demonstrations.from_arrow(read_parquet(path))
    batches = []
    read = 0
    for batch in iter_demo_batches(path, batch_rows=min(max_rows, 65536)):
        batches.append(batch.slice(0, max_rows - read))
        read += batches[-1].num_rows
        if read >= max_rows:
            break
    if read < max_rows:
        raise ValueError(f"{path}: asked for {max_rows} demonstrations, only {read} exist")
    return Demonstrations.from_arrow(pa.Table.from_batches(batches))


def _holds_frames(path: str | Path) -> bool:
    schema = read_parquet_metadata(path).schema.to_arrow_schema()
    return "obs" in schema.names and schema.field("obs").type.value_type == pa.uint8()


def _load_frames(path: str | Path, max_rows: int | None, batch_rows: int = 4096) -> Demonstrations:
    meta = read_parquet_metadata(path)
    n = meta.num_rows if max_rows is None else max_rows
    if n > meta.num_rows:
        raise ValueError(f"{path}: asked for {n} demonstrations, only {meta.num_rows} exist")
    out: dict[str, np.ndarray] | None = None
    read = 0
    for batch in iter_demo_batches(path, batch_rows=batch_rows, columns=list(_FIELDS)):  # not the RAM beside Atari frames
        take = min(batch.num_rows, n - read)
        part = Demonstrations.from_arrow(pa.Table.from_batches([batch.slice(0, take)]))
        if out is None:  # shapes and dtypes from the first chunk, storage for all n rows
            out = {k: np.empty((n, *getattr(part, k).shape[1:]), dtype=getattr(part, k).dtype) for k in _FIELDS}
        for k in _FIELDS:
            out[k][read : read + take] = getattr(part, k)
        read += take
        if read >= n:
            break
    if out is None:
        raise ValueError(f"{path}: the demonstration file is empty")
    return Demonstrations(**out)


def iter_demo_batches(path: str | Path, batch_rows: int = 65536, columns: list[str] | None = None) -> Iterator[pa.RecordBatch]:
    """Stream a demonstration file in record batches (never the whole file at once); ``columns``: only those."""
    read_parquet_metadata(path)
    # pre_buffer (pyarrow's default) would hold the whole compressed file in memory while iterating.
    file = pq.ParquetFile(path, pre_buffer=False)
    yield from file.iter_batches(batch_size=batch_rows, columns=columns)


def read_parquet_metadata(path: str | Path) -> pq.FileMetaData:
    path = Path(path)
    if not path.exists():
        raise ResultsError(f"{path}: no such demonstration file")
    try:
        return pq.read_metadata(path)
    except (pa.ArrowInvalid, OSError) as exc:
        raise ResultsError(
            f"{path}: not a readable Parquet file ({str(exc).splitlines()[0]}); delete it and rerun"
        ) from None
