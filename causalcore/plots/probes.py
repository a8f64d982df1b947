"""What a representation holds, against the emulator's RAM: the probes' figure (``causalcore.representation.probes``).

A pure function of rows of the ``probes`` table; one bar (or line) per probed
representation, so that candidate representations compare side by side.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from causalcore.plots.figures import plt
from causalcore.representation.probes import ALL_LATENTS, PREV_ACTION


def _label(key: tuple) -> str:
    representation, resolution, setting, seed = key
    return f"{representation} {resolution} {setting} s{seed}"


def probe_figure(rows: pd.DataFrame, title: str = "") -> plt.Figure:
    """Left: held-out R² of each object coordinate from all latents. Right: each latent's accuracy on the
    previous action, best first, against chance (dashed), with the top-3 share in the legend."""
    if rows.empty:
        raise ValueError("no probe rows to draw")
    keys = ["representation", "resolution", "setting", "seed"]
    groups = list(rows.groupby(keys, sort=True))
    fig, (left, right) = plt.subplots(1, 2, figsize=(12, 3.8), gridspec_kw=dict(width_ratios=[3, 2]))
    coords = rows[rows.metric == "r2"]
    targets = list(dict.fromkeys(coords.target))
    width = 0.8 / max(1, len(groups))
    for i, (key, part) in enumerate(groups):
        colour = f"C{i}"
        r2 = part[part.metric == "r2"].set_index("target").r2.reindex(targets)
        left.bar(np.arange(len(targets)) + (i - (len(groups) - 1) / 2) * width, r2.fillna(0.0), width, color=colour, label=_label(key))
        action = part[(part.target == PREV_ACTION) & (part.latent != ALL_LATENTS)]
        if len(action):
            joint = part[(part.target == PREV_ACTION) & (part.latent == ALL_LATENTS)].iloc[0]
            ranked = np.sort(action.r2.to_numpy())[::-1]
            right.plot(np.arange(1, len(ranked) + 1), ranked, marker="o", ms=3, color=colour,
                       label=f"top-3 share {joint.top3_share:.2f}, all latents {joint.r2:.2f}")  # fmt: skip
            right.axhline(joint.chance, color=colour, linestyle="--", linewidth=1)
    left.axhline(0.0, color="k", linewidth=0.8)
    left.set_xticks(np.arange(len(targets)), targets, rotation=30, ha="right")
    left.set_ylim(min(-0.1, float(coords.r2.min()) - 0.05) if len(coords) and coords.r2.notna().any() else -0.1, 1.0)
    left.set_ylabel("held-out R² (ridge, all latents)")
    left.set_title(f"{title}: object coordinates from RAM" if title else "object coordinates from RAM")
    left.legend(loc="upper right", fontsize=7)
    right.set_xlabel("latent, by rank")
    right.set_ylabel("held-out accuracy, one latent")
    right.set_ylim(0, 1)
    right.set_title("previous action (dashed: chance)")
    if right.get_legend_handles_labels()[0]:
        right.legend(loc="upper right", fontsize=7)
    fig.tight_layout()
    return fig
