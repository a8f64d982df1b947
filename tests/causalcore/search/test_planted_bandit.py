"""Policy execution on the planted bandit with Hopper's measured returns (issue 16, item 2).

``causalcore.search.bandits.FallingBandit``: the mean return log-linear in the causes, the
previous-action bits halving it once the causes are in place (saturating at one), falls as the
noise. The search must drop all three nuisances and keep every cause that matters.
"""

from __future__ import annotations

import math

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


def test_sign_rule_bound_by_hand():
    # sd(log E) for E ~ Gamma(3, 1/3): trigamma(3) = pi^2/6 - 1 - 1/4; checked against 200,000 draws as well.
    b = FallingBandit()
    sd = math.sqrt(math.pi**2 / 6 - 1.25)
    assert abs(b.log_noise_sd - sd) < 1e-12
    draws = np.log(np.random.default_rng(0).gamma(3.0, 1 / 3.0, 200_000))
    assert abs(draws.std() - sd) < 0.005
    # 50 episodes: se = 2 sd / sqrt(50) = 0.1777; the causes that matter (effect >= 0.1) are all but variable 3.
    se = 2 * sd / math.sqrt(50)
    phi = [0.5 * (1 + math.erf(e / se / math.sqrt(2))) for e in HOPPER_LOG_EFFECTS if e >= 0.1]
    smallest, every = b.sign_rule_bound(50)
    assert abs(smallest - 0.5 * (1 + math.erf(0.15 / se / math.sqrt(2)))) < 1e-12 and abs(smallest - 0.8006) < 1e-4
    assert abs(every - math.prod(phi)) < 1e-12 and abs(every - 0.598) < 1e-3
    # The gamma likelihood's Fisher bound: se = 2 / sqrt(3 * 50).
    assert abs(b.sign_rule_bound(50, gamma_likelihood=True)[0] - 0.5 * (1 + math.erf(0.15 * math.sqrt(150) / 2 / math.sqrt(2)))) < 1e-12
    with pytest.raises(ValueError, match="n_episodes"):
        b.sign_rule_bound(0)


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


# Out of reach at 50 episodes for any search that keeps a bit by the sign of its estimate (bench/bench_planted_bound.py,
# the bandits module's docstring): the smallest cause that matters, 0.15 in log return, has a standard error of at least
# 0.178 there (0.163 with the gamma likelihood), so at most 60 (65) of 100 runs keep all ten causes that matter; an oracle
# that knows which bits are nuisances and the family of the mean answers acceptably in 43 (balanced random graphs) and 49
# (one nuisance in a quarter of the episodes) of 100. Measured searches, of 100 runs after 50, 100, 200, 300 episodes:
# Algorithm 3 12, 38, 67, 82; Thompson (Hopper's default) 19, 44, 78, 93; top-two Thompson on log returns 27, 49, 80, 90.
@pytest.mark.xfail(strict=True, reason="issue 16's target is out of reach at 50 episodes: a search keeping bits by the sign of their estimates "
                   "gets at most 60 of 100 (bound), an oracle knowing the nuisances 43-49, Thompson 19 (93 at 300 episodes)")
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


@pytest.mark.slow
def test_top_two_on_log_returns_beats_thompson_on_the_planted_bandit():
    # 100 seeded runs of 50 episodes: top-two Thompson sampling on log returns answers acceptably 27 times against
    # Thompson's 19 (400 runs: 113 against 79), at about the same share of the best graph's return (0.75 and 0.75).
    hits, share = acceptable_runs(PolicyExecutionConfig(sampler="top-two", log_return=True), 100, 50)
    thompson_hits, thompson_share = acceptable_runs(HOPPER, 100, 50)
    assert hits >= 25 > thompson_hits + 5, f"acceptable answers: {hits} against Thompson's {thompson_hits} of 100"
    assert share >= thompson_share - 0.02, f"share of the best return: {share:.2f} against Thompson's {thompson_share:.2f}"
