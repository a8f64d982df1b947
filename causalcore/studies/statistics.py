"""Summaries over seeds: mean and standard error per group."""

from __future__ import annotations

import numpy as np
import pandas as pd


def standard_error(values: pd.Series) -> float:
    n = len(values)
    return float(values.std(ddof=1) / np.sqrt(n)) if n > 1 else float("nan")


def summarize(df: pd.DataFrame, by: list[str], metrics: list[str]) -> pd.DataFrame:
    """Mean and standard error over seeds of each metric, per group."""
    grouped = df.groupby(by, sort=True)
    out = grouped.size().rename("n_seeds").to_frame()
    for metric in metrics:
        out[f"{metric}_mean"] = grouped[metric].mean()
        out[f"{metric}_se"] = grouped[metric].apply(standard_error)
    return out.reset_index()
