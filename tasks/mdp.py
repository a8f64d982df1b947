"""Tasks of the confusing-MDP study (thesis chapter 2): the exact grid, sampled trajectories, a summary.

``confusing_mdp/grid.parquet`` has one fixed path whatever the parameters, so
the grid's cache key also says whether that file still holds this grid: a run
with another flip probability overwrites it, and a later run with the first
parameters must then recompute rather than trust its cached path. The other
tasks' keys cover the source of ``causalcore.envs.confusing_mdp`` (TASK_SOURCE sees
only the task's own lines).
"""

from __future__ import annotations

import hashlib
import inspect
import uuid
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
from prefect import task
from prefect.cache_policies import CachePolicy

from causalcore.data.tables import write_parquet_atomic, write_rows
from causalcore.envs import confusing_mdp as core
from tasks.cache import CACHE_POLICY, CACHED, OutputsOnDisk

# Fig 2.5 data (not a results table of DESIGN.md, so not in causalcore.data.tables.SCHEMAS).
TRAJECTORY_SCHEMA = pa.schema(
    [("policy", pa.string()), ("t", pa.int64()), ("person", pa.bool_()), ("light", pa.bool_()), ("brake", pa.bool_())]
)
_PROBES = 16  # grid rows recomputed to check that the file on disk is this grid


@dataclass
class CoreSource(CachePolicy):
    """Key part: the source of ``causalcore.envs.confusing_mdp``."""

    def compute_key(self, task_ctx, inputs: dict[str, Any], flow_parameters: dict[str, Any], **kwargs: Any) -> str | None:
        return hashlib.sha256(inspect.getsource(core).encode()).hexdigest()


@dataclass
class GridOnDisk(CachePolicy):
    """Key part: "ok" while ``path`` is absent or holds this grid (its axes, and exact values at probe rows).

    Otherwise a fresh token, so that a stale file is never a cache hit (a fixed
    "stale" key would hit the second time the file goes stale).
    """

    def compute_key(self, task_ctx, inputs: dict[str, Any], flow_parameters: dict[str, Any], **kwargs: Any) -> str | None:
        return "ok" if grid_file_matches(**inputs) else f"stale-{uuid.uuid4().hex}"


def grid_file_matches(mdp: dict, resolution: int, half_range: float, path: str) -> bool:
    """True if ``path`` is absent or holds the grid these inputs produce (an unreadable file does not)."""
    path = Path(path)
    if not path.exists():
        return True
    try:
        table = pq.read_table(path).to_pydict()
        model = core.ConfusingMDP(**mdp)
        axis = np.linspace(-half_range, half_range, resolution)
        alpha, beta = (np.asarray(table[c], dtype=float) for c in ("alpha", "beta"))
        if len(alpha) != resolution**2 or not (
            np.array_equal(alpha, np.repeat(axis, resolution)) and np.array_equal(beta, np.tile(axis, resolution))
        ):
            return False
        rows = np.unique(np.linspace(0, len(alpha) - 1, _PROBES).astype(int))
        exact = core.evaluate(model, alpha[rows], beta[rows])
        return all(np.allclose(np.asarray(table[name])[rows], getattr(exact, name), rtol=1e-12, atol=1e-15) for name in core.Metrics._fields)
    except Exception:  # unreadable, foreign or truncated: recompute
        return False


GRID_CACHED = {**CACHED, "cache_policy": OutputsOnDisk(policy=CACHE_POLICY + GridOnDisk(), outputs=("path",))}
MDP_CACHED = {**CACHED, "cache_policy": CACHE_POLICY + CoreSource()}
TRAJECTORIES_CACHED = {**CACHED, "cache_policy": OutputsOnDisk(policy=MDP_CACHED["cache_policy"], outputs=("path",))}


def _mdp(mdp: dict) -> core.ConfusingMDP:
    return core.ConfusingMDP(**mdp)


@task(name="confusing-mdp-grid", task_run_name="mdp-grid-{resolution}x{resolution}-range{half_range}", **GRID_CACHED)
def confusing_mdp_grid(mdp: dict, resolution: int, half_range: float, path: str) -> str:
    """Every imitator of eq. 2.2 on the grid, solved exactly; writes the confusing_mdp table, returns its path."""
    columns = core.evaluate_grid(_mdp(mdp), resolution, half_range)
    rows = [dict(zip(columns, values, strict=True)) for values in zip(*(c.tolist() for c in columns.values()), strict=True)]
    return str(write_rows("confusing_mdp", rows, path))


@task(name="confusing-mdp-trajectories", task_run_name="mdp-trajectories-seed{seed}", **TRAJECTORIES_CACHED)
def confusing_mdp_trajectories(mdp: dict, imitator: tuple[float, float], steps: int, seed: int, path: str) -> str:
    """Fig 2.5 data: the expert and the imitator pi_{alpha,beta} under one sampled person path."""
    alpha, beta = imitator
    policies = {
        "expert: brake iff a person is present": core.expert_policy(),
        f"confused imitator (α, β) = ({alpha:g}, {beta:g})": core.imitator_policy(alpha, beta),
    }
    columns = core.sample_trajectories(_mdp(mdp), policies, steps, np.random.default_rng(seed))
    table = pa.Table.from_pydict({name: columns[name].tolist() for name in TRAJECTORY_SCHEMA.names}, schema=TRAJECTORY_SCHEMA)
    return str(write_parquet_atomic(table, path))


@task(name="confusing-mdp-summary", **MDP_CACHED)
def confusing_mdp_summary(mdp: dict) -> list[dict]:
    """The exact metrics of a few named policies (the expert, an expert-like and a confused imitator, constants)."""
    model = _mdp(mdp)
    return [
        {"imitator": name, **{k: float(v) for k, v in core.evaluate_policy(model, policy)._asdict().items()}}
        for name, policy in core.named_imitators().items()
    ]
