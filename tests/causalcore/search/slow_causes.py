"""The planted problems' causes: slow AR(1) processes, so the expert's action changes little from step to step
and a lagged copy of it predicts it nearly perfectly in the demonstrations."""

from __future__ import annotations

import numpy as np


def slow_causes(n: int, rng: np.random.Generator, n_causes: int, rho: float = 0.95) -> np.ndarray:
    """[n, n_causes]: each column an AR(1) process with coefficient ``rho`` and unit stationary variance."""
    causes = np.zeros((n, n_causes))
    causes[0] = rng.standard_normal(n_causes)
    eps = rng.standard_normal((n, n_causes)) * np.sqrt(1 - rho**2)
    for t in range(1, n):
        causes[t] = rho * causes[t - 1] + eps[t]
    return causes
