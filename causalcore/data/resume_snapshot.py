"""A training run's resume point, small enough to commit: ``experts/ENV/resume.pt.xz``.

``checkpoints/`` (SB3 CheckpointCallback archives) is untracked, so a new
machine loses it. ``ccil expert snapshot`` writes the newest checkpoint's
policy weights, optimizer state and step count to one tracked file per
environment (replaced, never added to), and ``ccil expert train`` resumes from
whichever is newer: the local checkpoints or that snapshot.

The file is torch's format of plain tensors and numbers, xz-compressed, and is
read with ``torch.load(weights_only=True)``: unlike an SB3 archive (which holds
pickles) it can be loaded without a checksum, so it needs no manifest entry.
It holds what PPO and TRPO need to go on (they keep no replay buffer); DQN's
buffer and VecNormalize statistics are not in it, so those runs are refused.
"""

from __future__ import annotations

import io
import lzma
import re
from dataclasses import dataclass
from pathlib import Path

import torch

from causalcore.data.atomic import atomic_path

SNAPSHOT_FILE = "resume.pt.xz"
FORMAT = 1
SNAPSHOT_ALGOS = ("ppo", "trpo")


class SnapshotError(ValueError):
    """A snapshot is unreadable, or belongs to another environment or algorithm."""


@dataclass(frozen=True)
class Snapshot:
    env: str
    algo: str
    num_timesteps: int
    policy: dict  # the policy's state_dict
    optimizer: dict  # policy.optimizer's state_dict (Adam: step, exp_avg, exp_avg_sq per parameter)
    source: str = ""  # the checkpoint it was taken from


def checkpoints(checkpoint_dir: str | Path) -> list[tuple[int, Path]]:
    """(steps, path) of every ``ckpt_<N>_steps.zip``, newest first."""
    found = []
    for path in Path(checkpoint_dir).glob("ckpt_*_steps.zip"):
        match = re.fullmatch(r"ckpt_(\d+)_steps\.zip", path.name)
        if match:
            found.append((int(match.group(1)), path))
    return sorted(found, reverse=True)


def check_snapshot_algo(env: str, algo: str, normalized: bool) -> None:
    if algo not in SNAPSHOT_ALGOS:
        raise SnapshotError(f"{env}: snapshots hold policy and optimizer only, enough for {' and '.join(SNAPSHOT_ALGOS)}, not {algo} (its replay buffer)")
    if normalized:
        raise SnapshotError(f"{env}: snapshots do not hold the observation normalization (VecNormalize) this expert trains with")


def snapshot_of(model, env: str, algo: str, source: str = "") -> Snapshot:
    """The resume point of a live SB3 model."""
    return Snapshot(
        env=env,
        algo=algo,
        num_timesteps=int(model.num_timesteps),
        policy={k: v.detach().cpu().clone() for k, v in model.policy.state_dict().items()},
        optimizer=_to_cpu(model.policy.optimizer.state_dict()),
        source=source,
    )


def _to_cpu(value):
    if isinstance(value, torch.Tensor):
        return value.detach().cpu().clone()
    if isinstance(value, dict):
        return {k: _to_cpu(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return type(value)(_to_cpu(v) for v in value)
    return value


def write_snapshot(snapshot: Snapshot, path: str | Path) -> Path:
    """Write (or replace) ``path`` atomically: a temporary file in the same folder, then a rename."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    buffer = io.BytesIO()
    torch.save(
        {
            "format": FORMAT,
            "env": snapshot.env,
            "algo": snapshot.algo,
            "num_timesteps": snapshot.num_timesteps,
            "source": snapshot.source,
            "policy": snapshot.policy,
            "optimizer": snapshot.optimizer,
        },
        buffer,
    )
    with atomic_path(path) as tmp:
        tmp.write_bytes(lzma.compress(buffer.getvalue(), preset=9 | lzma.PRESET_EXTREME))
    return Path(path)


def read_snapshot(path: str | Path) -> Snapshot:
    """Read a snapshot (tensors and numbers only: ``weights_only=True`` loads no pickled code)."""
    path = Path(path)
    try:
        data = torch.load(io.BytesIO(lzma.decompress(path.read_bytes())), map_location="cpu", weights_only=True)
    except (lzma.LZMAError, EOFError, RuntimeError, OSError) as exc:
        raise SnapshotError(f"{path}: unreadable resume snapshot ({type(exc).__name__}); restore it from git or delete it") from None
    if not isinstance(data, dict) or data.get("format") != FORMAT:
        raise SnapshotError(f"{path}: not a resume snapshot of format {FORMAT}; delete it and write a new one with `ccil expert snapshot`")
    return Snapshot(
        env=data["env"], algo=data["algo"], num_timesteps=int(data["num_timesteps"]),
        policy=data["policy"], optimizer=data["optimizer"], source=data.get("source", ""),
    )


def apply_snapshot(model, snapshot: Snapshot, env: str, algo: str) -> None:
    """Put a snapshot's weights, optimizer state and step count into a freshly built model of the same run."""
    if (snapshot.env, snapshot.algo) != (env, algo):
        raise SnapshotError(
            f"the resume snapshot is of {snapshot.env} ({snapshot.algo}), not {env} ({algo}); delete it or train with --algo {snapshot.algo}"
        )
    model.policy.load_state_dict(snapshot.policy)
    model.policy.optimizer.load_state_dict(snapshot.optimizer)
    model.num_timesteps = snapshot.num_timesteps


def newest_readable_checkpoint(checkpoint_dir: str | Path, load) -> tuple[int, Path, object] | None:
    """(steps, path, load(path)) of the newest checkpoint that loads; one still being written is skipped."""
    for steps, path in checkpoints(checkpoint_dir):
        try:
            return steps, path, load(path)
        except Exception:  # noqa: BLE001 - a zip the trainer is still writing fails in several ways
            continue
    return None
