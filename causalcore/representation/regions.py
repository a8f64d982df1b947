"""Pong's suspects as regions of its 32x32 max-pooled frames, for the graph-conditional CNN over regions
(``causalcore.imitation.region_cnn``): the score band and the patch the previous action is drawn on.

Both stay in place all game, so a fixed mask holds each whole; the field between the walls (ball and paddles)
is no region, always kept. The bounds are the object reader's (``causalcore.representation.objects``).

:class:`PongRegions` is the representation the intervention study runs over (``causalcore.representation.latents``
takes it in a VAE's place): it learns nothing and hands the policy the frames themselves, flattened, with ``groups``
saying which region (graph bit) each number is in. The policy over it is the region network.
"""

from __future__ import annotations

import numpy as np
import torch

from causalcore.envs.digits import patch_shape
from causalcore.imitation.region_cnn import region_groups
from causalcore.representation.objects import SCORE_COLUMNS, SCORE_ROWS, SIZE, PongReader

REGIONS_KIND = "pong-regions"
VIEW = (32, "max")  # the frames the regions are laid on: 84x84 max-pooled to 32x32, as the object reader's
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


class PongRegions(PongReader):
    """The regions as a representation: uint8 states [B, 2, 32, 32] (max-pooled, digit drawn or not) -> [B, 2048] values.

    ``encode`` returns (the pixels as floats in [0, 255], zeros) like the VAE's (mean, log-variance); ``groups``
    (``region_cnn.region_groups``) names each value's region, -1 outside both. It has no weights.
    """

    kind = REGIONS_KIND

    def __init__(self, n_actions: int):
        super().__init__()
        self.n_actions = n_actions
        self.regions = pong_regions(n_actions)  # [2, 32, 32]
        self.latent_dim = int(np.prod(self.state_shape))
        self.groups = region_groups(self.regions)
        self.objects = REGIONS

    @torch.no_grad()
    def encode(self, frames: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        if tuple(frames.shape[1:]) != self.state_shape:
            raise ValueError(f"Pong's regions lie on states {list(self.state_shape)}, got {list(frames.shape[1:])}")
        z = torch.as_tensor(frames).to(torch.float32).flatten(1)  # [B, 2048]
        return z, torch.zeros_like(z)

    def true_graph(self) -> np.ndarray:
        """The expert's graph over the regions: the score kept, the digit dropped."""
        return TRUE_GRAPH.copy()
