"""Figures as pure functions of DataFrames read from Parquet (never from live state)."""

from __future__ import annotations

from collections.abc import Collection
from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # files only; no display on a server or in CI
import matplotlib.pyplot as plt  # noqa: E402
import pandas as pd  # noqa: E402

from causalcore.data.atomic import atomic_path  # noqa: E402
from causalcore.studies.diagnosis import diagnosis_summary  # noqa: E402

SETTING_STYLE = {
    "original": dict(color="tab:blue", label="original", marker="o"),
    "confounded": dict(color="tab:red", label="confounded", marker="s"),
}


def save_figure(fig: plt.Figure, path: str | Path) -> Path:
    """Save atomically (temporary file, then rename) and close the figure."""
    path = Path(path)
    try:
        with atomic_path(path, suffix=path.suffix) as tmp:
            fig.savefig(tmp, dpi=120, bbox_inches="tight")
    finally:
        plt.close(fig)
    return path


def diagnosis_figure(rows: pd.DataFrame, title: str) -> plt.Figure:
    """Fig 3.3: train loss, held-out loss and reward vs dataset size, with standard-error bars."""
    summary = diagnosis_summary(rows)
    fig, axes = plt.subplots(1, 3, figsize=(13, 3.6))
    panels = [("train_loss", "train loss"), ("test_loss", "held-out loss"), ("reward", "reward")]
    for ax, (metric, label) in zip(axes, panels, strict=True):
        for setting, style in SETTING_STYLE.items():
            part = summary[summary.setting == setting]
            if part.empty:
                continue
            ax.errorbar(
                part.n_demos,
                part[f"{metric}_mean"],
                yerr=part[f"{metric}_se"].fillna(0.0),
                capsize=3,
                **style,
            )
        if metric == "reward" and "expert_reward" in rows:
            ax.axhline(rows.expert_reward.mean(), color="k", linestyle="--", label="expert")
        ax.set_xscale("log")
        sizes = sorted(summary.n_demos.unique())
        ax.set_xticks(sizes, [f"{n:,}" for n in sizes])
        ax.minorticks_off()
        ax.set_xlabel("demonstration samples")
        ax.set_title(f"{title}: {label}")
    axes[-1].legend(loc="best", fontsize=8)
    n_seeds = int(summary.n_seeds.max()) if len(summary) else 0
    fig.suptitle(f"mean ± standard error over {n_seeds} seeds", fontsize=9, y=1.02)
    fig.tight_layout()
    return fig


METHOD_STYLE = {
    "policy-execution": dict(color="tab:green", label="policy execution"),
    "policy-execution-refits": dict(color="tab:olive", label="policy execution, refits"),
    "expert-query": dict(color="tab:purple", label="expert query"),
    "dagger": dict(color="tab:orange", label="DAgger"),
    "dropout": dict(color="tab:gray", label="dropout (all-ones graph)", linestyle=":"),
    "true-graph": dict(color="tab:green", label="true graph (the searches' target)", linestyle=":"),
}
LEVEL_STYLE = {
    "expert": dict(color="k", linestyle="--"),
    "BC original": dict(color="tab:blue", linestyle="--"),
    "BC confounded": dict(color="tab:red", linestyle="--"),
}


def _reward_line(ax, part: pd.DataFrame, style: dict) -> None:
    """One curve: mean reward against budget with its standard-error band."""
    part = part.sort_values("budget")
    ax.plot(part.budget, part.reward_mean, marker="o", markersize=3, **style)
    se = part.reward_se.fillna(0.0)
    ax.fill_between(part.budget, part.reward_mean - se, part.reward_mean + se, color=style.get("color"), alpha=0.2)


def _budget_axes(ax, levels: dict[str, float], by_queries: bool) -> None:
    """The reference levels as horizontal lines, and the budget axis (expert queries on a symlog scale)."""
    for name, value in levels.items():
        if name in LEVEL_STYLE:
            ax.axhline(value, label=name, **LEVEL_STYLE[name])
    if by_queries:
        ax.set_xscale("symlog", linthresh=10)
        ax.set_xlim(left=0)  # no negative queries on the symlog axis
        ax.set_xlabel("expert queries")
    else:
        ax.set_xlabel("episodes of policy execution (interventions)")


def intervention_figure(curve: pd.DataFrame, levels: dict[str, float], axis: str, title: str, *, flat: Collection[str]) -> plt.Figure:
    """Reward vs interventions (episodes or expert queries), standard-error bands over seeds.

    ``curve`` holds ``causalcore.studies.curves.curves`` rows; the methods ``flat`` (those without a budget,
    the registry's ``NO_BUDGET``: the dropout baseline, the true graph's policy) and the reference levels are
    horizontal lines. The caller names them: the figures read no method registry, so that the tasks that save
    figures are not keyed by it (``tasks.cache``).
    """
    fig, ax = plt.subplots(figsize=(6.5, 4))
    for method, part in curve.groupby("method"):
        style = METHOD_STYLE.get(method, dict(label=method))
        if method in flat:  # one value each
            ax.axhline(part.reward_mean.mean(), **style)
        else:
            _reward_line(ax, part, style)
    _budget_axes(ax, levels, by_queries=axis == "n_queries")
    ax.set_ylabel("reward of the chosen policy")
    n_seeds = int(curve.n_seeds.max()) if len(curve) else 0
    ax.set_title(f"{title}, confounded: mean ± s.e. over {n_seeds} seeds", fontsize=10)
    ax.legend(fontsize=7, loc="best")
    fig.tight_layout()
    return fig


PRIOR_STYLE = {
    "uniform": dict(color="tab:blue", label="unif-intervention"),
    "disc": dict(color="tab:red", label="disc-intervention"),
}


def prior_figure(curve: pd.DataFrame, levels: dict[str, float], title: str) -> plt.Figure:
    """Uniform vs learned prior: policy execution's reward against episodes, expert query's against queries.

    ``curve``: ``curves`` of ``paired_by_prior`` rows (the same seeds under both priors).
    """
    searches = [m for m in ("policy-execution", "expert-query") if (curve.method == m).any()]
    fig, axes = plt.subplots(1, len(searches), figsize=(5.5 * len(searches), 4), squeeze=False)
    for ax, method in zip(axes[0], searches, strict=True):
        part = curve[curve.method == method]
        for prior, line in part.groupby("prior"):
            _reward_line(ax, line, PRIOR_STYLE.get(prior.partition(":")[0], dict(label=prior)))  # "disc:latent-w20-l0.5" is disc
        _budget_axes(ax, levels, by_queries=method == "expert-query")
        ax.set_ylabel("reward of the chosen graph")
        ax.set_title(f"{title}: {METHOD_STYLE[method]['label']}, {int(part.n_seeds.max())} seeds", fontsize=10)
        ax.legend(fontsize=7, loc="best")
    fig.tight_layout()
    return fig


def discovery_figure(rows: pd.DataFrame, truth: str, sparsity: float, title: str) -> plt.Figure:
    """q(G) of every graph (``discovery`` rows' ``graph_probs``, all_graphs order), mean ± s.e. over seeds.

    Beside it the uniform prior (a line) and the sparsity prior alone, p(G) ∝ exp(-lambda |G|)
    (dots); the true graph's bar is drawn in its own colour.
    """
    import numpy as np

    from causalcore.search.graph_mass import sparsity_prior
    from causalcore.search.graphs import all_graphs, to_bits

    probs = np.array(rows.graph_probs.tolist(), dtype=float)  # [seeds, K]
    graphs = all_graphs(int(round(np.log2(probs.shape[1]))))  # [K, N]
    labels = [to_bits(g) for g in graphs]
    mean = probs.mean(axis=0)
    se = probs.std(axis=0, ddof=1) / np.sqrt(len(probs)) if len(probs) > 1 else np.zeros_like(mean)
    prior = sparsity_prior(graphs, sparsity)
    fig, ax = plt.subplots(figsize=(max(5.0, 0.45 * len(labels) + 2), 3.6))
    colors = ["tab:green" if b == truth else "tab:gray" for b in labels]
    ax.bar(labels, mean, yerr=se, color=colors, capsize=3, label="learned q(G)")
    ax.axhline(1.0 / len(labels), color="k", linestyle="--", linewidth=1, label="uniform prior")
    ax.plot(labels, prior, "o", color="tab:orange", markersize=4, label=f"sparsity prior alone (lambda {sparsity:g})")
    ax.set_xlabel("graph (1 = cause; true graph in green)")
    ax.set_ylabel("probability")
    ax.tick_params(axis="x", rotation=90 if len(labels) > 16 else 0, labelsize=7 if len(labels) > 16 else 9)
    ax.set_title(f"{title}: q(G) over {len(probs)} seeds (mean ± s.e.)", fontsize=10)
    ax.legend(fontsize=7, loc="best")
    fig.tight_layout()
    return fig


def mutual_information_figure(rows: pd.DataFrame, title: str) -> plt.Figure:
    """Table 4.1 as bars: I(X;A) and I(X;A | S_t-1, A_t-1) in bits per state variable (``mutual_information`` rows).

    Causes in blue, nuisances (the previous action) in red; the conditional bars hatched.
    """
    import numpy as np

    x = np.arange(len(rows))
    colors = ["tab:blue" if cause else "tab:red" for cause in rows.is_cause]
    fig, ax = plt.subplots(figsize=(max(4.5, 0.5 * len(rows) + 2), 3.4))
    ax.bar(x - 0.2, rows.mi, width=0.4, color=colors, label="I(X;A)")
    ax.bar(x + 0.2, rows.conditional_mi, width=0.4, color=colors, hatch="//", alpha=0.5, label="I(X;A | S_t-1, A_t-1)")
    ax.set_xticks(x, rows.variable, rotation=45 if len(rows) > 6 else 0, ha="right" if len(rows) > 6 else "center", fontsize=8)
    ax.set_ylabel("bits")
    ax.set_title(f"{title}: what each variable tells about the action (blue: cause, red: nuisance)", fontsize=9)
    ax.legend(fontsize=7, loc="best")
    fig.tight_layout()
    return fig
