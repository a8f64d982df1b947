"""Each search's final answer, and the summary of the shared network's reward beside the refit's."""

import math

import numpy as np
import pandas as pd

from causalcore.studies.final_answers import final_answers, refit_summary


def _row(method, seed, n_episodes, n_queries, reward, graph, prior="uniform"):
    return dict(env="hopper", method=method, prior=prior, seed=seed, n_demos=100, n_episodes=n_episodes, n_queries=n_queries,
                reward=float(reward), graph=graph, graph_hamming=0)


def test_final_answers_and_the_summary_beside_the_shared_network():
    rows = pd.DataFrame([
        _row("policy-execution", 0, 0, 0, 10, "00"), _row("policy-execution", 0, 2, 0, 30, "10"),
        _row("policy-execution", 1, 0, 0, 12, "00"), _row("policy-execution", 1, 2, 0, 50, "11"),
        _row("expert-query", 0, 10, 20, 40, "10"), _row("expert-query", 0, 10, 5, 20, "11"),  # out of order: 20 queries is final
        _row("dagger", 0, 3, 900, 99, ""),  # a policy answer: nothing to refit
    ])
    answers = final_answers(rows).sort_values(["method", "seed"])
    assert answers[["method", "seed", "graph"]].values.tolist() == [
        ["expert-query", 0, "10"], ["policy-execution", 0, "10"], ["policy-execution", 1, "11"],
    ]
    refits = pd.DataFrame([dict(env="hopper", seed=s, n_demos=100, graph=g, graph_hamming=0, reward=r, train_loss=0.0)
                           for s, g, r in [(0, "10", 70.0), (1, "11", 90.0), (1, "00", -5.0)]])
    summary = refit_summary(rows, refits).set_index("method")
    pe = summary.loc["policy-execution"]
    assert pe.n_seeds == 2 and pe.reward_mean == 40.0 and pe.refit_mean == 80.0
    assert math.isclose(pe.refit_se, np.std([70, 90], ddof=1) / math.sqrt(2))
    assert summary.loc["expert-query", "reward_mean"] == 40.0 and summary.loc["expert-query", "refit_mean"] == 70.0
    # A final answer without its refit is missing, not zero.
    missing = refit_summary(rows, refits[refits.seed == 0]).set_index("method")
    assert np.isnan(missing.loc["policy-execution", "refit_mean"]) and missing.loc["expert-query", "refit_mean"] == 70.0
