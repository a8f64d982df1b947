"""Tasks: the mutual-information diagnosis (thesis Table 4.1) from a demonstrations file."""

from __future__ import annotations

import pyarrow as pa
from prefect import task

from causalcore.data.demonstrations import load_demos
from causalcore.data.tables import write_rows
from causalcore.studies.mutual_information_table import (
    previous_action_rows,
    stored_action_pairs,
    table_4_1_rows,
)
from tasks.cache import CACHED

# Beside the schema: how the rows were estimated.
EXTRA_COLUMNS = {"demonstrator": pa.string(), "n_samples": pa.int64(), "k": pa.int64()}
# An Atari game's row also says what the previous action alone is worth (previous_action_information).
PREVIOUS_ACTION_COLUMNS = {name: pa.float64() for name in ("action_entropy", "repeat", "prev_accuracy", "prior_accuracy")}


@task(name="mutual-information", task_run_name="mutual-information-{env}-n{n_samples}-k{k}", **CACHED)
def mutual_information_task(env: str, demos_path: str, n_samples: int, k: int) -> list[dict]:
    """The ``mutual_information`` rows (bits) of the first ``n_samples`` demonstrations; cached."""
    return table_4_1_rows(load_demos(demos_path, max_rows=n_samples), env, k=k)


@task(name="previous-action-information", task_run_name="previous-action-information-{env}-n{n_samples}", **CACHED)
def previous_action_task(env: str, demos_path: str, n_samples: int, n_actions: int) -> list[dict]:
    """An Atari game's ``mutual_information`` row: the previous action's, read from the first ``n_samples``
    demonstrations without their frames; cached."""
    return previous_action_rows(env, *stored_action_pairs(demos_path, n_samples), n_actions)


@task(name="write-mutual-information", task_run_name="write-mutual-information-{env}")
def write_mutual_information(env: str, rows: list[dict], path: str) -> str:
    """Write the table atomically. Not cached, so the file always holds the latest run's rows."""
    extra = {**EXTRA_COLUMNS, **{name: t for name, t in PREVIOUS_ACTION_COLUMNS.items() if all(name in r for r in rows)}}
    return str(write_rows("mutual_information", rows, path, extra=extra))
