"""Pong's suspects as regions of its 32x32 max-pooled frames, for the graph-conditional CNN over regions
(``causalcore.imitation.region_cnn``): the score band and the patch the previous action is drawn on.

Both stay in place all game, so a fixed mask holds each whole; the field between the walls (ball and paddles)
is no region, always kept. The bounds are the object reader's (``causalcore.representation.objects``).
"""

from __future__ import annotations

import numpy as np

from causalcore.envs.digits import patch_shape
from causalcore.representation.objects import SCORE_COLUMNS, SCORE_ROWS, SIZE

REGIONS = ("score", "digit")  # the graph's bits, in this order; the true graph keeps the score and drops the digit
TRUE_GRAPH = np.array([1.0, 0.0], dtype=np.float32)


def pong_regions(n_actions: int = 6) -> np.ndarray:
    """bool [2, 32, 32]: the score band (both sides' scores, right of the digit's patch) and the digit's patch."""
    regions = np.zeros((len(REGIONS), SIZE, SIZE), dtype=bool)
    left, right = min(lo for lo, _ in SCORE_COLUMNS.values()), max(hi for _, hi in SCORE_COLUMNS.values())
    regions[0, SCORE_ROWS[0] : SCORE_ROWS[1], left:right] = True
    rows, cols = patch_shape(n_actions)
    regions[1, :rows, :cols] = True
    return regions


def region_graphs(n_vars: int = len(REGIONS)) -> np.ndarray:
    """Every graph over the regions, float [2^K, K], in the order of their bit strings read as numbers (all ones last)."""
    return np.array([[(g >> (n_vars - 1 - k)) & 1 for k in range(n_vars)] for g in range(2**n_vars)], dtype=np.float32)
