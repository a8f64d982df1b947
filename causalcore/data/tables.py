"""Result tables: their Arrow schemas (declared here, once) and atomic Parquet IO.

Every task writes its own file, atomically: a temporary file in the same
folder, then ``os.replace``. A reader therefore sees a whole file or none, and
two sweeps writing into one results root cannot corrupt each other.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq

from causalcore.data.atomic import atomic_path

SCHEMAS: dict[str, pa.Schema] = {
    "confusing_mdp": pa.schema(
        [
            ("alpha", pa.float64()),
            ("beta", pa.float64()),
            ("demo_accuracy", pa.float64()),
            ("rollout_accuracy", pa.float64()),
            ("reward", pa.float64()),
        ]
    ),
    "diagnosis": pa.schema(
        [
            ("env", pa.string()),
            ("setting", pa.string()),
            ("n_demos", pa.int64()),
            ("seed", pa.int64()),
            ("train_loss", pa.float64()),
            ("test_loss", pa.float64()),
            ("reward", pa.float64()),
            ("reward_std", pa.float64()),
            ("expert_reward", pa.float64()),
            ("n_eval_episodes", pa.int64()),
            ("start", pa.string()),
        ]
    ),
    "interventions": pa.schema(
        [
            ("env", pa.string()),
            ("method", pa.string()),
            ("prior", pa.string()),
            ("seed", pa.int64()),
            ("n_demos", pa.int64()),
            ("n_episodes", pa.int64()),
            ("n_queries", pa.int64()),
            ("reward", pa.float64()),
            ("graph", pa.string()),
            ("graph_hamming", pa.int64()),
        ]
    ),
    # A fresh BC fitted on one seed's chosen graph after a search (causalcore.studies.refit): reward
    # of the refit, evaluated on the same episodes as the shared network's answer; keyed by the graph.
    "refits": pa.schema(
        [
            ("env", pa.string()),
            ("seed", pa.int64()),
            ("n_demos", pa.int64()),
            ("graph", pa.string()),
            ("graph_hamming", pa.int64()),
            ("reward", pa.float64()),
            ("train_loss", pa.float64()),
        ]
    ),
    # One row per method of chapter 5 on one environment (causalcore.studies.comparison); nulls are missing runs.
    "comparison": pa.schema(
        [
            ("env", pa.string()),
            ("method", pa.string()),
            ("status", pa.string()),
            ("source", pa.string()),
            ("n_demos", pa.int64()),
            ("n_seeds", pa.int64()),
            ("budget", pa.float64()),
            ("budget_unit", pa.string()),
            ("reward_mean", pa.float64()),
            ("reward_se", pa.float64()),
            ("n_episodes", pa.float64()),
            ("n_steps", pa.float64()),
            ("n_queries", pa.float64()),
            ("graph", pa.string()),
            ("graph_hamming", pa.int64()),
            ("true_graph", pa.float64()),
            ("refit_reward_mean", pa.float64()),  # graph answers: a fresh BC on each seed's final graph
            ("refit_reward_se", pa.float64()),
            ("bc_original_paired", pa.float64()),  # the BC references over the line's own final seeds
            ("bc_confounded_paired", pa.float64()),
        ]
    ),
    # One row per fit of variational causal discovery (causalcore.search.graph_mass.graph_mass): how q(G)
    # weighs the true graph and the nuisance-free graphs, against the uniform and the sparsity prior.
    "discovery": pa.schema(
        [
            ("env", pa.string()),
            ("seed", pa.int64()),
            ("n_demos", pa.int64()),
            ("variant", pa.string()),
            ("likelihood_weight", pa.float64()),
            ("sparsity", pa.float64()),
            ("p_true_graph", pa.float64()),
            ("p_nuisance_free", pa.float64()),
            ("uniform_true_graph", pa.float64()),
            ("uniform_nuisance_free", pa.float64()),
            ("prior_true_graph", pa.float64()),
            ("prior_nuisance_free", pa.float64()),
            ("mode", pa.string()),
            ("mode_is_true", pa.bool_()),
            ("demonstrator", pa.string()),
        ]
    ),
    "mutual_information": pa.schema(
        [
            ("env", pa.string()),
            ("variable", pa.string()),
            ("is_cause", pa.bool_()),
            ("mi", pa.float64()),
            ("conditional_mi", pa.float64()),
        ]
    ),
    # Does a confounded Atari imitator act on the drawn previous action (causalcore.studies.reliance): one row
    # per stored confounded imitator of a diagnosis, with the held-out accuracy of the original one beside it.
    "reliance": pa.schema(
        [
            ("env", pa.string()),
            ("n_demos", pa.int64()),
            ("seed", pa.int64()),
            ("accuracy", pa.float64()),
            ("accuracy_swapped", pa.float64()),
            ("follows_swapped", pa.float64()),
            ("expert_follows_swapped", pa.float64()),
            ("flips", pa.float64()),
            ("original_accuracy", pa.float64()),
            ("n_states", pa.int64()),
        ]
    ),
    # What a representation's latents hold (causalcore.representation.probes): one row per object coordinate
    # (r2: held-out R²) and per previous-action probe (r2: held-out accuracy; latent -1 = all latents).
    "probes": pa.schema(
        [
            ("env", pa.string()),
            ("representation", pa.string()),
            ("target", pa.string()),
            ("r2", pa.float64()),
            ("seed", pa.int64()),
            ("resolution", pa.string()),
            ("setting", pa.string()),
            ("metric", pa.string()),
            ("latent", pa.int64()),
            ("chance", pa.float64()),
            ("top3_share", pa.float64()),
            ("n_train", pa.int64()),
            ("n_test", pa.int64()),
        ]
    ),
}


class ResultsError(ValueError):
    """A results file is missing, truncated or not what its table expects."""


def write_parquet_atomic(table: pa.Table, path: str | Path) -> Path:
    """Write ``table`` to ``path`` via a temporary file and a rename."""
    with atomic_path(path) as tmp:
        pq.write_table(table, tmp)
    return Path(path)


def write_rows(kind: str, rows: list[dict], path: str | Path, extra: dict[str, pa.DataType] | None = None) -> Path:
    """Write result rows of a known table ``kind``, checked against its schema.

    ``extra`` names additional columns (and their types) to keep after the
    schema's own; any other key of a row is dropped.
    """
    schema = SCHEMAS[kind]
    for name, type_ in (extra or {}).items():
        schema = schema.append(pa.field(name, type_))
    missing = [name for name in schema.names if any(name not in row for row in rows)]
    if missing:
        raise ValueError(f"{kind} rows lack columns {missing}")
    table = pa.Table.from_pylist([{k: row[k] for k in schema.names} for row in rows], schema=schema)
    return write_parquet_atomic(table, path)


def read_parquet(path: str | Path) -> pa.Table:
    """Read one Parquet file, turning a truncated or foreign file into a one-line error."""
    path = Path(path)
    if not path.exists():
        raise ResultsError(f"{path}: no such results file")
    try:
        return pq.read_table(path)
    except (pa.ArrowInvalid, OSError) as exc:
        first = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise ResultsError(
            f"{path}: not a readable Parquet file ({first}); delete it and rerun to recompute"
        ) from None


def read_table(
    kind: str,
    folder: str | Path,
    *,
    extra: tuple[str, ...] | dict[str, object] = (),
    latest: tuple[str, ...] = (),
    **filters: str,
) -> pd.DataFrame:
    """All rows of table ``kind`` stored under ``folder`` (one file per task run).

    ``extra`` names additional columns to read where a file has them; the rows of
    other files get NaN, or the value ``extra`` maps the name to (a dict: the value
    such rows had before the column existed). The schema's own columns come first.
    ``latest`` (column names): where files hold rows of the same key (e.g. one seed
    of one study, rerun with another expert or config, whose files keep their own
    names), keep only the rows of the most recently written file, so that stale
    runs do not pool with new ones; ``df.attrs["stale_files"]`` counts the others.
    """
    defaults = extra if isinstance(extra, dict) else dict.fromkeys(extra, np.nan)
    extra = tuple(defaults)
    folder = Path(folder)
    schema = SCHEMAS[kind]
    files = sorted(folder.rglob("*.parquet")) if folder.is_dir() else []
    frames = []
    for file in files:
        table = read_parquet(file)
        absent = [n for n in schema.names if n not in table.column_names]
        if absent:
            raise ResultsError(f"{file}: lacks the {kind} columns {absent}")
        frame = table.select(schema.names + [n for n in extra if n in table.column_names]).to_pandas()
        frames.append(frame.assign(_written=file.stat().st_mtime, _file=str(file)))
    df = pd.concat(frames, ignore_index=True) if frames else schema.empty_table().to_pandas().assign(_written=0.0, _file="")
    for name, default in defaults.items():
        df[name] = df[name].fillna(default) if name in df.columns else default
    for column, value in filters.items():
        if value is not None:
            df = df[df[column] == value]
    stale = 0
    if latest and len(df):
        newest = df.groupby(list(latest), dropna=False)["_written"].transform("max")
        stale = df.loc[df._written < newest, "_file"].nunique()
        df = df[df._written == newest]
    df = df.drop(columns=["_written", "_file"]).reset_index(drop=True)
    df.attrs["stale_files"] = int(stale)
    return df
