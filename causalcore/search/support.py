"""Which states does the imitator have data for? The demonstrations' support, for choosing expert queries.

Expert query scores each graph by its policy's loss on the expert's labels. That is a test of a
causal hypothesis only where the graph-conditional network knows what the graph's policy is: near
the demonstrations. Far from them every graph's action is the network's extrapolation, and the
graphs disagree most there (on Hopper the disagreement of a pi_mix state and its distance to the
demonstrations correlate at 0.76): the most disputed states are the least informative ones, and
the graph whose extrapolation stays closest to the mean action wins (bench/hopper_expert_query.py).

A state is within the support when its nearest demonstration, in units of the demonstrations'
standard deviation per variable, is at most ``radius`` away. Only the variables given are compared:
the study passes the original (causal) variables, so that a state whose previous action was
intervened on stays eligible; that is the state that tells the graphs apart.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.spatial import cKDTree


@dataclass(frozen=True)
class DemonstrationSupport:
    """The demonstration states [n, d] and the radius (standardized units) a state must lie within."""

    reference: np.ndarray
    radius: float
    _tree: cKDTree = field(init=False, repr=False, compare=False)
    _mean: np.ndarray = field(init=False, repr=False, compare=False)
    _std: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        ref = np.asarray(self.reference, dtype=np.float64)
        if ref.ndim != 2 or len(ref) == 0:
            raise ValueError(f"the support needs demonstration states of shape [n >= 1, d], got {ref.shape}")
        if not np.isfinite(ref).all():
            raise ValueError("the demonstration states must be finite")
        if not (self.radius > 0 and np.isfinite(self.radius)):
            raise ValueError(f"the support radius must be positive and finite, got {self.radius}")
        mean, std = ref.mean(axis=0), ref.std(axis=0)
        std = np.where(std > 1e-8, std, 1.0)  # a constant variable: raw units
        object.__setattr__(self, "reference", ref)
        object.__setattr__(self, "_mean", mean)
        object.__setattr__(self, "_std", std)
        object.__setattr__(self, "_tree", cKDTree((ref - mean) / std))

    def distance(self, states) -> np.ndarray:
        """Each state's standardized Euclidean distance to its nearest demonstration: [B, d] -> [B]."""
        x = np.asarray(states, dtype=np.float64)
        if x.ndim != 2 or x.shape[1] != self.reference.shape[1]:
            raise ValueError(f"expected states of shape [B, {self.reference.shape[1]}], got {x.shape}")
        if len(x) == 0:
            return np.zeros(0)
        dist, _ = self._tree.query((x - self._mean) / self._std, k=1)
        return dist

    def contains(self, states) -> np.ndarray:
        """Which states lie within ``radius`` of a demonstration: [B] bool."""
        return self.distance(states) <= self.radius
