"""What the VAE's latents encode (thesis section 4.4): reconstructions and latent traversals.

Pure functions of arrays (states, decodings, a traversal grid from
``causalcore.representation.vae``) and of the per-dimension table of
``causalcore.representation.latents.latent_action_information``; saved with
``causalcore.plots.figures.save_figure``. A state [2, 32, 32] is drawn as its two
frames side by side (previous | current), grey, black = 0.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from causalcore.plots.figures import plt


def _pair(state: np.ndarray) -> np.ndarray:
    """[2, 32, 32] (uint8 or [0, 1] floats) -> [32, 65] in [0, 1]: the two frames with a 1-pixel white gap."""
    s = np.asarray(state, dtype=np.float32)
    if s.max(initial=0.0) > 1.0:
        s = s / 255.0
    gap = np.ones((s.shape[1], 1), np.float32)
    return np.concatenate([s[0], gap, s[1]], axis=1)


def reconstruction_figure(originals: np.ndarray, decoded: np.ndarray, title: str = "") -> plt.Figure:
    """Originals (top row) over their decodings decode(encode(s)) (bottom row), one column per sample.

    originals: uint8 [k, 2, 32, 32] as the VAE saw them (digit drawn if confounded); decoded: [k, 2, 32, 32] in [0, 1].
    """
    originals, decoded = np.asarray(originals), np.asarray(decoded)
    if originals.shape != decoded.shape or originals.ndim != 4 or len(originals) == 0:
        raise ValueError(f"expected originals and decodings of one shape [k, 2, 32, 32], got {originals.shape} and {decoded.shape}")
    k = len(originals)
    fig, axes = plt.subplots(2, k, figsize=(1.6 * k, 2.0), squeeze=False)
    for j in range(k):
        for i, (row, label) in enumerate(((originals, "state"), (decoded, "decoded"))):
            ax = axes[i, j]
            ax.imshow(_pair(row[j]), cmap="gray", vmin=0, vmax=1, interpolation="nearest")
            ax.set_xticks([])
            ax.set_yticks([])
            if j == 0:
                ax.set_ylabel(label, fontsize=7)
    err = float(np.mean((originals.astype(np.float32) / 255.0 - decoded) ** 2))
    fig.suptitle(f"{title} reconstructions (previous | current frame), MSE {err:.4f}".strip(), fontsize=8)
    fig.tight_layout()
    return fig


def traversal_figure(
    grid: np.ndarray,
    offsets: np.ndarray,
    dims: list[int] | None = None,
    information: pd.DataFrame | None = None,
    title: str = "",
) -> plt.Figure:
    """One row per latent dimension: decodings as it moves from mu - span to mu + span (``vae.latent_traversal``).

    ``information`` (``latents.latent_action_information``) labels each row
    with I(Z_d; A_{t-1}) and marks the dimension that predicts the previous
    action best: the one that carries the digit, if any does.
    """
    grid = np.asarray(grid)
    if grid.ndim != 5 or grid.shape[1] != len(offsets):
        raise ValueError(f"expected a traversal grid [K, steps, 2, 32, 32] with one offset per step, got {grid.shape}, {len(offsets)} offsets")
    dims = list(range(len(grid))) if dims is None else list(dims)
    if len(dims) != len(grid):
        raise ValueError(f"got {len(dims)} dimension names for {len(grid)} rows")
    mi = best = None
    if information is not None:
        mi = information.set_index("dim").mi
        best = int(mi.idxmax())
    k, steps = grid.shape[:2]
    fig, axes = plt.subplots(k, steps, figsize=(1.3 * steps + 1.2, 0.7 * k + 0.6), squeeze=False)
    for r, d in enumerate(dims):
        for c in range(steps):
            ax = axes[r, c]
            ax.imshow(_pair(grid[r, c]), cmap="gray", vmin=0, vmax=1, interpolation="nearest")
            ax.set_xticks([])
            ax.set_yticks([])
            if r == 0:
                ax.set_title(f"{offsets[c]:+.1f}", fontsize=6)
        label = f"z{d}" if mi is None or d not in mi.index else f"z{d} I={mi[d]:.2f}"
        axes[r, 0].set_ylabel(label, fontsize=6, rotation=0, ha="right", va="center",
                              color="tab:red" if d == best else "black")
    note = "" if best is None else f"; red: most informative of the previous action (z{best})"
    fig.suptitle(f"{title} latent traversals: z_d = mu_d + offset{note}".strip(), fontsize=8)
    fig.tight_layout()
    return fig
