"""The intervention figure: searches as curves over the budget, the methods the caller names flat as horizontal lines."""

import pandas as pd

from causalcore.plots.figures import intervention_figure, plt


def _curve(method, budgets, rewards):
    return [dict(env="toy", method=method, prior="uniform", budget=b, n_seeds=3, reward_mean=r, reward_se=0.5) for b, r in zip(budgets, rewards, strict=True)]


def test_flat_methods_are_level_lines_and_searches_curves():
    curve = pd.DataFrame(_curve("policy-execution", [0, 2, 4], [1.0, 3.0, 5.0]) + _curve("dropout", [0], [2.5]))
    fig = intervention_figure(curve, {"expert": 9.0}, "n_episodes", title="toy", flat={"dropout"})
    lines = {line.get_label(): line for line in fig.axes[0].get_lines()}
    assert list(lines["policy execution"].get_xdata()) == [0, 2, 4] and list(lines["policy execution"].get_ydata()) == [1.0, 3.0, 5.0]
    # axhline: y constant at the method's value, x spanning the axes (0 to 1 in axes coordinates).
    assert list(lines["dropout (all-ones graph)"].get_ydata()) == [2.5, 2.5] and list(lines["dropout (all-ones graph)"].get_xdata()) == [0, 1]
    assert list(lines["expert"].get_ydata()) == [9.0, 9.0]
    # Not named flat, the same method is a one-point curve at its budget.
    fig2 = intervention_figure(curve, {}, "n_episodes", title="toy", flat=())
    assert list({line.get_label(): line for line in fig2.axes[0].get_lines()}["dropout (all-ones graph)"].get_xdata()) == [0]
    plt.close(fig)
    plt.close(fig2)
