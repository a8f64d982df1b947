"""The stored confusing-MDP grid (Fig 2.6) in a few rows: named imitators at their nearest grid point, the extremes."""

from __future__ import annotations

import pandas as pd

from causalcore.envs.confusing_mdp import causally_confused

# Imitators sigmoid(alpha P + beta L) worth naming: one that watches the person, one that follows the light.
LANDMARKS = {"expert-like (10, 0)": (10.0, 0.0), "confused (-8, 10)": (-8.0, 10.0), "light follower (0, 10)": (0.0, 10.0)}
COLUMNS = ["imitator", "alpha", "beta", "demo_accuracy", "rollout_accuracy", "reward"]


def landmark_rows(grid: pd.DataFrame) -> pd.DataFrame:
    """Each landmark's nearest grid point, then the grid's worst and best reward per step (one row each)."""
    picks = {name: ((grid.alpha - a) ** 2 + (grid.beta - b) ** 2).idxmin() for name, (a, b) in LANDMARKS.items()}
    picks["worst reward on the grid"] = grid.reward.idxmin()
    picks["best reward on the grid"] = grid.reward.idxmax()
    rows = [{"imitator": name, **grid.loc[index, COLUMNS[1:]].to_dict()} for name, index in picks.items()]
    return pd.DataFrame(rows, columns=COLUMNS)


def confused_share(grid: pd.DataFrame) -> float:
    """The fraction of the grid's imitators that are causally confused (``causally_confused``)."""
    return float(causally_confused(grid.demo_accuracy, grid.rollout_accuracy).mean())
