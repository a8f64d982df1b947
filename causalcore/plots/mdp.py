"""Figures of the confusing MDP (thesis Fig 2.5 and 2.6), pure functions of DataFrames read from Parquet."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")  # files only; no display on a server or in CI
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402
from matplotlib.patches import Patch  # noqa: E402

from causalcore.envs.confusing_mdp import CONFUSED_DEMO_MIN, CONFUSED_ROLLOUT_MAX, causally_confused  # noqa: E402

# Contour levels: the thesis's (90, 99, 99.9 % and -50 ... 0 per step) plus a few for the low end.
ACCURACY_LEVELS = (1.0, 10.0, 50.0, 90.0, 99.0, 99.9)
REWARD_LEVELS = (-55.0, -50.0, -40.0, -30.0, -20.0, -10.0, -1.0)
CONFUSED_EXAMPLE = (-8.0, 10.0)  # the imitator section 2.3 discusses, marked with a star
GRID_COLUMNS = ("alpha", "beta", "demo_accuracy", "rollout_accuracy", "reward")


def grid_arrays(grid: pd.DataFrame) -> tuple[np.ndarray, np.ndarray, dict[str, np.ndarray]]:
    """The long table as 2-d arrays: alpha axis, beta axis, and each metric indexed [beta, alpha]."""
    missing = [c for c in GRID_COLUMNS if c not in grid.columns]
    if missing:
        raise ValueError(f"the confusing_mdp grid lacks the columns {missing}")
    if grid.duplicated(["alpha", "beta"]).any():
        raise ValueError("the confusing_mdp grid holds an (alpha, beta) imitator twice")
    alphas = np.sort(grid.alpha.unique())
    betas = np.sort(grid.beta.unique())
    if len(alphas) < 2 or len(betas) < 2 or len(grid) != len(alphas) * len(betas):
        raise ValueError(
            f"the confusing_mdp grid is not a full grid of at least 2 x 2 imitators "
            f"({len(grid)} rows, {len(alphas)} alphas, {len(betas)} betas)"
        )
    wide = grid.set_index(["beta", "alpha"]).sort_index()
    maps = {m: wide[m].to_numpy().reshape(len(betas), len(alphas)) for m in GRID_COLUMNS[2:]}
    return alphas, betas, maps


def fig_2_6(grid: pd.DataFrame, demo_min: float = CONFUSED_DEMO_MIN, rollout_max: float = CONFUSED_ROLLOUT_MAX) -> plt.Figure:
    """Fig 2.6: accuracy on demonstrations, accuracy on roll-outs and reward over (alpha, beta).

    The expert pi_{inf,0} lies off the map to the right: an arrow along beta = 0
    points at it. The causally confused imitators (demo accuracy >= ``demo_min``,
    roll-out accuracy <= ``rollout_max``) are hatched and outlined in every panel.
    """
    alphas, betas, maps = grid_arrays(grid)
    confused = causally_confused(maps["demo_accuracy"], maps["rollout_accuracy"], demo_min, rollout_max)
    fig, axes = plt.subplots(1, 3, figsize=(15, 4.6), sharey=True)
    panels = [
        ("demo_accuracy", "Accuracy on demonstrations (%)", 100.0, ACCURACY_LEVELS, "viridis", (0.0, 100.0)),
        ("rollout_accuracy", "Accuracy on roll-outs (%)", 100.0, ACCURACY_LEVELS, "viridis", (0.0, 100.0)),
        ("reward", "Reward per step", 1.0, REWARD_LEVELS, "magma", None),
    ]
    span_a = alphas[-1] - alphas[0]
    for ax, (metric, title, scale, levels, cmap, limits) in zip(axes, panels, strict=True):
        values = scale * maps[metric]
        vmin, vmax = limits or (float(values.min()), float(values.max()))
        mesh = ax.pcolormesh(alphas, betas, values, cmap=cmap, vmin=vmin, vmax=vmax, shading="auto")
        fig.colorbar(mesh, ax=ax, fraction=0.046, pad=0.03)
        inside = [lv for lv in levels if values.min() < lv < values.max()]
        if inside:
            lines = ax.contour(alphas, betas, values, levels=inside, colors="white", linewidths=0.9)
            ax.clabel(lines, fmt=lambda v: f"{v:g}", fontsize=8)
        if confused.any():
            ax.contourf(alphas, betas, confused.astype(float), levels=[0.5, 1.5], colors="none", hatches=["///"])
            ax.contour(alphas, betas, confused.astype(float), levels=[0.5], colors="tab:red", linewidths=1.8)
        # The expert, pi_{inf,0}: towards alpha -> +inf along beta = 0.
        ax.annotate(
            "", xy=(alphas[-1], 0.0), xytext=(alphas[-1] - 0.35 * span_a, 0.0),
            arrowprops=dict(arrowstyle="-|>", color="tab:cyan", lw=2.2, mutation_scale=18),
        )
        ax.text(alphas[-1] - 0.02 * span_a, 0.03 * (betas[-1] - betas[0]), "expert (∞, 0)",
                color="tab:cyan", ha="right", va="bottom", fontsize=9, fontweight="bold")
        a, b = CONFUSED_EXAMPLE
        if alphas[0] <= a <= alphas[-1] and betas[0] <= b <= betas[-1]:
            ax.plot([a], [b], marker="*", color="white", markeredgecolor="black", markersize=13, clip_on=False, zorder=5)
            ax.annotate(f"({a:g}, {b:g})", (a, b), xytext=(8, -16), textcoords="offset points", fontsize=8,
                        bbox=dict(boxstyle="round,pad=0.2", facecolor="white", alpha=0.85, edgecolor="none"))
        ax.set_title(title)
        ax.set_xlabel("α (P param)")
        ax.set_aspect("equal")
    axes[0].set_ylabel("β (L param)")
    share = 100.0 * confused.mean()
    handles = [
        Patch(facecolor="none", edgecolor="tab:red", hatch="///",
              label=f"causally confused: demo acc. ≥ {100 * demo_min:g}%, roll-out acc. ≤ {100 * rollout_max:g}% "
              f"({share:.1f}% of the grid)"),
        Patch(color="tab:cyan", label="direction of the expert π(∞, 0)"),
    ]
    fig.legend(handles=handles, loc="lower center", ncol=2, fontsize=9, frameon=False, bbox_to_anchor=(0.5, -0.04))
    fig.suptitle("Imitators π(B | P, L) = σ(αP + βL) of the confusing MDP (eq. 2.2), exact stationary values", fontsize=11)
    fig.tight_layout(rect=(0, 0.04, 1, 1))
    return fig


def fig_2_5(trajectories: pd.DataFrame) -> plt.Figure:
    """Fig 2.5: sampled trajectories, rows P, L, B over time, black = True; one panel per policy."""
    missing = [c for c in ("policy", "t", "person", "light", "brake") if c not in trajectories.columns]
    if missing:
        raise ValueError(f"the trajectory table lacks the columns {missing}")
    names = list(dict.fromkeys(trajectories.policy))
    if not names:
        raise ValueError("the trajectory table is empty")
    fig, axes = plt.subplots(len(names), 1, figsize=(12, 1.35 * len(names) + 0.6), squeeze=False)
    for ax, name in zip(axes[:, 0], names, strict=True):
        part = trajectories[trajectories.policy == name].sort_values("t")
        image = np.stack([part[c].to_numpy(dtype=float) for c in ("person", "light", "brake")])  # (3, T)
        ax.imshow(image, cmap="Greys", vmin=0.0, vmax=1.0, aspect="auto", interpolation="nearest",
                  extent=(part.t.min() - 0.5, part.t.max() + 0.5, 2.5, -0.5))
        ax.set_yticks([0, 1, 2], ["P", "L", "B"])
        for y in (0.5, 1.5):
            ax.axhline(y, color="0.6", lw=0.5)
        ax.set_title(name, fontsize=10, loc="left")
    axes[-1, 0].set_xlabel("time step")
    fig.suptitle("Sampled trajectories of the confusing MDP (black = True): person, brake light, brake", fontsize=11)
    fig.tight_layout()
    return fig
