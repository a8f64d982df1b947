"""Task: read every table of one environment and write the comparison of all methods."""

from __future__ import annotations

from pathlib import Path

import pandas as pd
from prefect import task
from prefect.cache_policies import NO_CACHE

from causalcore.data.atomic import write_text_atomic
from causalcore.data.tables import write_rows
from causalcore.studies.comparison import comparison_rows, markdown_table, stored_comparison


@task(name="compare", task_run_name="compare-{env}", cache_policy=NO_CACHE)
def build_comparison(env: str, root: str, n_demos: int | None = None, suspects: str | None = None, representation: str = "vae",
                     name: str | None = None, pool_size: int = 0) -> dict:
    """Never cached: the tables it reads grow between runs. Returns the paths and the markdown.

    ``suspects``, ``representation``, ``pool_size``: which study (``stored_comparison``); ``name``: its files' (default ``env``)."""
    root = Path(root)
    table = stored_comparison(env, root, n_demos, suspects, representation, pool_size)
    name = name or env
    parquet = write_rows("comparison", comparison_rows(table), root / "comparison" / f"{name}.parquet")
    markdown = markdown_table(table)
    md_path = root / "comparison" / f"{name}.md"
    write_text_atomic(markdown + "\n", md_path)
    n_found = int((table.status != "missing").sum())
    return {"parquet": str(parquet), "markdown_path": str(md_path), "markdown": markdown, "n_demos": None if pd.isna(table.n_demos.iloc[0]) else int(table.n_demos.iloc[0]), "found": n_found, "methods": len(table)}
