"""Tasks: does each stored confounded Atari imitator act on the drawn previous action (causalcore.studies.reliance)."""

from __future__ import annotations

import numpy as np
import pyarrow as pa
from prefect import task

from causalcore.data.atari_demos import in_view
from causalcore.data.demonstrations import load_demos
from causalcore.data.tables import write_rows
from causalcore.envs.frame_views import named_view
from causalcore.imitation.serialize import load_policy
from causalcore.studies.reliance import digit_reliance, original_accuracy
from tasks.cache import CACHED

RELIANCE_EXTRA = {"imitator_view": pa.string()}  # the imitators' frames ("" their own; rows from before it: their own)


@task(name="digit-reliance", task_run_name="digit-reliance-{env}-n{n_demos}-seed{seed}", **CACHED)
def reliance_task(
    env: str, n_demos: int, seed: int, confounded_model: str, original_model: str, test_path: str, n_states: int,
    model_digests: tuple[str, str],
    imitator_view: str = "",
) -> dict:
    """One ``reliance`` row: the confounded imitator at ``confounded_model`` on the first ``n_states`` held-out
    states, the original one's accuracy beside it; cached. ``model_digests`` (the two files' SHA-256) key the
    cache: a diagnosis rerun under other code rewrites its models under the same names. ``imitator_view``: the
    frames the imitators read (a ``view_name``, stored in ``test_path`` beside their own; "" their own), in the row."""
    demos = load_demos(test_path, max_rows=n_states)
    frames = in_view(demos, test_path, named_view(imitator_view)).obs
    prev, action = demos.prev_action[:, 0].astype(np.int64), demos.action.astype(np.int64)
    model = load_policy(confounded_model)
    row = digit_reliance(model, frames, prev, action, model.n_actions)
    return dict(env=env, n_demos=n_demos, seed=seed, original_accuracy=original_accuracy(load_policy(original_model), frames, action),
                imitator_view=imitator_view, **row)  # fmt: skip


@task(name="write-reliance", task_run_name="write-reliance-{env}")
def write_reliance(env: str, rows: list[dict], path: str) -> str:
    """Write the table atomically. Not cached, so the file always holds the latest run's rows."""
    return str(write_rows("reliance", rows, path, extra=RELIANCE_EXTRA))
