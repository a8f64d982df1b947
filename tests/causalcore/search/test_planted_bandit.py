"""Policy execution on the planted bandit with Hopper's measured returns (issue 16, item 2).

``causalcore.search.bandits.FallingBandit``: the mean return log-linear in the causes, the
previous-action bits halving it once the causes are in place (saturating at one), falls as the
noise. The search must drop all three nuisances and keep every cause that matters.
"""

from __future__ import annotations

import numpy as np
import pytest

from causalcore.search.bandits import HOPPER_LOG_EFFECTS, FallingBandit
from causalcore.search.graphs import to_bits
from causalcore.search.policy_execution import PolicyExecutionConfig, policy_execution_search
from causalcore.studies.defaults import env_defaults

TRUTH = np.array([1] * 11 + [0] * 3, dtype=np.int8)


def test_falling_bandit_by_hand():
    b = FallingBandit()
    assert b.n_vars == 14
    total = sum(HOPPER_LOG_EFFECTS)
    empty, truth, ones = np.zeros(14), TRUTH, np.ones(14)
    one_nuisance = TRUTH.copy()
    one_nuisance[12] = 1
    np.testing.assert_allclose(b.mean_before_cap(empty), [np.exp(3.4)])
    np.testing.assert_allclose(b.mean_before_cap(truth), [np.exp(3.4 + total)])
    # A nuisance with every cause present: x e^-0.6; with half the causes' log effect: x e^-0.3; three = one.
    np.testing.assert_allclose(b.mean_before_cap(one_nuisance) / b.mean_before_cap(truth), [np.exp(-0.6)])
    np.testing.assert_allclose(b.mean_before_cap(ones), b.mean_before_cap(one_nuisance))
    half = np.r_[[1, 1, 1, 0, 0, 0, 0, 0, 0, 0, 0], [0, 0, 1]]
    share = sum(HOPPER_LOG_EFFECTS[:3]) / total
    np.testing.assert_allclose(b.mean_before_cap(half), [np.exp(3.4 + sum(HOPPER_LOG_EFFECTS[:3]) - 0.6 * share)])
    assert to_bits(b.best_graph()) == to_bits(TRUTH)
    # Variable 3 (effect 0.02 < 0.1) may go; the others, and no nuisance, must not.
    assert b.acceptable(TRUTH) and b.acceptable(np.r_[[1, 1, 1, 0] + [1] * 7, [0, 0, 0]])
    assert not b.acceptable(one_nuisance) and not b.acceptable(np.r_[[1] * 10 + [0], [0, 0, 0]])
    # Episodes: capped at the horizon's return, spread like falls (std about 0.6 of the mean below the cap).
    episode = b.episode_return(0)
    r = np.array([episode(TRUTH) for _ in range(4000)])
    assert r.max() == b.cap and 0.2 < (r == b.cap).mean() < 0.4
    low = np.array([episode(half) for _ in range(4000)])
    assert abs(low.std() / low.mean() - 1 / np.sqrt(3)) < 0.05
    with pytest.raises(ValueError, match="non-negative"):
        FallingBandit(effects=(0.5, -0.1))


def acceptable_runs(config: PolicyExecutionConfig | None, runs: int, budget: int) -> tuple[int, float]:
    """(acceptable answers, mean expected return of the answers as a share of the best graph's) over ``runs`` seeds."""
    b = FallingBandit()
    best = float(b.expected_return(b.best_graph()[None])[0])
    hits, share = 0, []
    for s in range(runs):
        graph = policy_execution_search(b.episode_return(1000 + s), 14, budget, np.random.default_rng(s), config=config).best_graph
        hits += b.acceptable(graph)
        share.append(float(b.expected_return(graph[None])[0]) / best)
    return hits, float(np.mean(share))


HOPPER = env_defaults("hopper-fs4").budget.policy_execution


@pytest.mark.xfail(strict=True, reason="issue 16's target, not met: 19 of 100 runs at 50 episodes (Algorithm 3: 12); 18 of 20 needs about 300")
def test_hopper_search_finds_the_answer_in_18_of_20_runs_within_50_episodes():
    hits, _ = acceptable_runs(HOPPER, 20, 50)
    assert hits >= 18, f"acceptable in {hits} of 20 runs"


@pytest.mark.slow
def test_hopper_search_beats_algorithm_3_on_the_planted_bandit():
    # 100 seeded runs of 50 episodes each: Algorithm 3 (the thesis) answers with 0.64 of the best graph's
    # expected return and an acceptable graph 12 times, Hopper's default (Thompson sampling) 0.75 and 19.
    assert HOPPER is not None and HOPPER.sampler == "thompson"
    hits, share = acceptable_runs(HOPPER, 100, 50)
    thesis_hits, thesis_share = acceptable_runs(None, 100, 50)
    assert share >= 0.70 > thesis_share, f"share of the best return: {share:.2f} against Algorithm 3's {thesis_share:.2f}"
    assert hits >= 16 > thesis_hits, f"acceptable answers: {hits} against Algorithm 3's {thesis_hits} of 100"
