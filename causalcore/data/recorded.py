"""A user's recorded demonstrations: the Parquet layout, read and checked in one place.

One row per step, in time order:

| column | type | meaning |
| --- | --- | --- |
| ``episode`` | integer | the episode; rows of one episode together, episodes in increasing order |
| ``step`` | integer | 0, 1, 2, ... within its episode |
| ``obs`` | fixed-size list of floats | the observation the expert acted on (the environment's, all of it) |
| ``action`` | integer (Discrete) or fixed-size list of floats (Box) | the expert's action |
| ``held_out`` | boolean, optional | rows kept out of training, for the held-out loss |

Without ``held_out``, the last fifth of the episodes (at least one) is held out.
Training sets of ``n`` samples are the first ``n`` training rows, so sizes are
nested. :func:`read_recorded` checks the file against the environment it is
to be replayed in (observation size, action space) and refuses anything else
in one line (:class:`RecordedError`).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import gymnasium as gym
import numpy as np
import pyarrow as pa
import pyarrow.compute as pc
import pyarrow.parquet as pq

from causalcore.data.demonstrations import Demonstrations
from causalcore.data.paths import file_sha256
from causalcore.data.tables import ResultsError
from causalcore.envs.environments import make_env

REQUIRED = ("episode", "step", "obs", "action")
HELD_OUT_SHARE = 0.2  # of the episodes, when the file has no held_out column
LAYOUT = "episode (int), step (int), obs (fixed-size list of floats), action (int or fixed-size list of floats)"


class RecordedError(ResultsError):
    """A recorded-demonstrations file that does not follow the layout: one line, exit 2."""


@dataclass(frozen=True)
class RecordedDemos:
    """The checked file: observations [n, D] float32, actions [n] int64 or [n, k] float32, the held-out mask."""

    episode: np.ndarray
    step: np.ndarray
    obs: np.ndarray
    action: np.ndarray
    held_out: np.ndarray
    sha256: str

    @property
    def discrete(self) -> bool:
        return self.action.ndim == 1

    @property
    def n_train(self) -> int:
        return int((~self.held_out).sum())

    def part(self, held_out: bool, n: int | None = None) -> Demonstrations:
        """The training rows (their first ``n``) or the held-out rows, as demonstrations whose state is the observation."""
        rows = np.flatnonzero(self.held_out == held_out)
        if n is not None:
            if n > len(rows):
                raise RecordedError(f"asked for {n} training samples, the file has {len(rows)} (outside held_out)")
            rows = rows[:n]
        m = len(rows)
        return Demonstrations(
            episode=self.episode[rows], step=self.step[rows], obs=self.obs[rows],
            prev_action=np.zeros((m, 0), dtype=np.float32),  # the observation already holds whatever the user suspects
            action=self.action[rows], reward=np.zeros(m, dtype=np.float32),
        )


def env_shapes(env: str) -> tuple[int, gym.Space]:
    """(observation size, action space) of the environment the demonstrations are replayed in."""
    probe = make_env(env, "original")
    try:
        return int(np.prod(probe.observation_space.shape)), probe.action_space
    finally:
        probe.close()


def read_recorded(path: str | Path, env: str) -> RecordedDemos:
    """Read a recorded-demonstrations file and check it against ``env``; :class:`RecordedError` otherwise."""
    path = Path(path)
    if not path.is_file():
        raise RecordedError(f"{path}: no such demonstrations file")
    try:
        table = pq.read_table(path)
    except (pa.ArrowException, OSError) as exc:
        raise RecordedError(f"{path}: not a readable Parquet file ({str(exc).splitlines()[0]})") from None
    missing = [c for c in REQUIRED if c not in table.column_names]
    if missing:
        raise RecordedError(f"{path}: missing column{'s' if len(missing) > 1 else ''} {', '.join(missing)}; the layout is {LAYOUT}")
    if table.num_rows == 0:
        raise RecordedError(f"{path}: no rows")
    for name in table.column_names:
        if name in (*REQUIRED, "held_out") and table.column(name).null_count:
            raise RecordedError(f"{path}: column {name} has missing values")
    n_obs, space = env_shapes(env)
    episode, step = _integers(table, "episode", path), _integers(table, "step", path)
    _check_order(episode, step, path)
    obs = _vectors(table.column("obs"), "obs", path)
    if obs.shape[1] != n_obs:
        raise RecordedError(f"{path}: obs has {obs.shape[1]} numbers a step, the {env} observation has {n_obs}")
    action = _actions(table.column("action"), space, path, env)
    held_out = _held_out(table, episode, path)
    return RecordedDemos(episode, step, obs, action, held_out, file_sha256(path))


def _integers(table: pa.Table, name: str, path: Path) -> np.ndarray:
    column = table.column(name)
    if not pa.types.is_integer(column.type):
        raise RecordedError(f"{path}: column {name} must be integers, got {column.type}")
    return column.to_numpy().astype(np.int64)


def _check_order(episode: np.ndarray, step: np.ndarray, path: Path) -> None:
    """Episodes contiguous and increasing; steps 0, 1, 2, ... within each."""
    back = np.flatnonzero(np.diff(episode) < 0)
    if len(back):
        r = int(back[0]) + 1
        raise RecordedError(f"{path}: episodes out of order at row {r} (episode {episode[r]} after {episode[r - 1]}); sort by episode, step")
    starts = np.r_[True, np.diff(episode) != 0]
    expected = np.arange(len(step)) - np.maximum.accumulate(np.where(starts, np.arange(len(step)), 0))
    wrong = np.flatnonzero(step != expected)
    if len(wrong):
        r = int(wrong[0])
        raise RecordedError(f"{path}: steps out of order at row {r} (episode {episode[r]}: step {step[r]} where {expected[r]} was due); "
                            "steps count 0, 1, 2, ... within each episode")


def _vectors(column: pa.ChunkedArray, name: str, path: Path) -> np.ndarray:
    """A list column of numbers as [n, k] float32; ragged rows (lists of differing lengths) refused."""
    type_ = column.type
    if not (pa.types.is_list(type_) or pa.types.is_large_list(type_) or pa.types.is_fixed_size_list(type_)):
        raise RecordedError(f"{path}: column {name} must be a list of floats a row, got {type_}")
    if not (pa.types.is_floating(type_.value_type) or pa.types.is_integer(type_.value_type)):
        raise RecordedError(f"{path}: column {name} must hold numbers, got lists of {type_.value_type}")
    lengths = pc.list_value_length(column).to_numpy(zero_copy_only=False)
    if len(np.unique(lengths)) > 1:
        r = int(np.flatnonzero(lengths != lengths[0])[0])
        raise RecordedError(f"{path}: ragged {name}: row 0 has {lengths[0]} numbers, row {r} has {lengths[r]}; every row needs the same size")
    if lengths[0] == 0:
        raise RecordedError(f"{path}: column {name} holds empty lists")
    flat = pc.list_flatten(column).to_numpy(zero_copy_only=False)
    values = np.asarray(flat, dtype=np.float32).reshape(len(lengths), int(lengths[0]))
    if not np.isfinite(values).all():
        raise RecordedError(f"{path}: column {name} holds NaN or infinite values (row {int(np.flatnonzero(~np.isfinite(values).all(1))[0])})")
    return values


def _actions(column: pa.ChunkedArray, space: gym.Space, path: Path, env: str) -> np.ndarray:
    if isinstance(space, gym.spaces.Discrete):
        if not pa.types.is_integer(column.type):
            raise RecordedError(f"{path}: the {env} actions are discrete ({space}): column action must be integers, got {column.type}")
        action = column.to_numpy().astype(np.int64)
        bad = np.flatnonzero((action < space.start) | (action >= space.start + space.n))
        if len(bad):
            raise RecordedError(f"{path}: action {action[bad[0]]} at row {int(bad[0])} is outside the {env} action space {space}")
        return action
    if pa.types.is_integer(column.type) or pa.types.is_floating(column.type):
        raise RecordedError(f"{path}: the {env} actions are vectors ({space}): column action must be a fixed-size list of {space.shape[0]} floats")
    action = _vectors(column, "action", path)
    if action.shape[1] != space.shape[0]:
        raise RecordedError(f"{path}: action has {action.shape[1]} numbers a step, the {env} action space {space} has {space.shape[0]}")
    outside = np.flatnonzero(((action < space.low - 1e-6) | (action > space.high + 1e-6)).any(axis=1))
    if len(outside):
        raise RecordedError(f"{path}: the action at row {int(outside[0])} is outside the {env} action space bounds {space}")
    return action


def _held_out(table: pa.Table, episode: np.ndarray, path: Path) -> np.ndarray:
    if "held_out" in table.column_names:
        column = table.column("held_out")
        if not pa.types.is_boolean(column.type):
            raise RecordedError(f"{path}: column held_out must be booleans, got {column.type}")
        held = column.to_numpy(zero_copy_only=False).astype(bool)
    else:
        ids = np.unique(episode)
        if len(ids) < 2:
            raise RecordedError(f"{path}: one episode only; the held-out loss needs at least two (or a held_out column)")
        held = np.isin(episode, ids[len(ids) - max(1, int(round(HELD_OUT_SHARE * len(ids)))):])
    if held.all() or not held.any():
        raise RecordedError(f"{path}: held_out marks {'every' if held.all() else 'no'} row; both training and held-out rows are needed")
    return held
