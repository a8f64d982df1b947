"""The Bayesian posterior of the linear graph model and the search levers built on it, checked by hand
or against an independent computation."""

from __future__ import annotations

import numpy as np
import pytest

from causalcore.search.graphs import to_bits
from causalcore.search.linear_model import (
    NOISE_RATE,
    NOISE_SHAPE,
    GaussianPrior,
    fit_linear,
    linear_graph_search,
    posterior,
    temperature_at,
    top_two_challenger,
)
from causalcore.search.policy_execution import (
    PolicyExecutionConfig,
    log_return_target,
    policy_execution_search,
)


def test_posterior_by_hand():
    # One variable, G = [0, 1], y = [0, 1], ridge 1, no standardization (as test_fit_linear_by_hand):
    # w = 1/3; residuals y - (G w + b) with b = 1/2 - 1/6 = 1/3: [-1/3, 1/3], RSS = 2/9;
    # rate = b0 + (RSS + 1 * (1/3)^2) / 2 = 1 + (2/9 + 1/9) / 2 = 7/6; shape = a0 + (2 - 1) / 2 = 5/2;
    # precision = Gc^T Gc + 1 = 1/2 + 1 = 3/2; E[s2] = (7/6) / (3/2) = 7/9; cov = E[s2] / (3/2) = 14/27.
    post = posterior([[0], [1]], [0.0, 1.0], GaussianPrior.ridge(1, 1.0), standardize=False)
    assert (NOISE_SHAPE, NOISE_RATE) == (2.0, 1.0)
    np.testing.assert_allclose(post.fit.w, [1 / 3])
    np.testing.assert_allclose(post.precision, [[1.5]])
    np.testing.assert_allclose([post.shape, post.rate], [2.5, 7 / 6])
    np.testing.assert_allclose(post.noise_variance, 7 / 9)
    np.testing.assert_allclose(post.covariance(), [[14 / 27]])


def test_posterior_against_the_closed_form_with_an_intercept_column():
    # Independent route: Bayesian linear regression on X = [1, G] with a (nearly) flat prior on the
    # intercept, solved by numpy on the raw design. Its w block is the centred posterior's.
    rng = np.random.default_rng(0)
    n, k = 40, 5
    g = rng.integers(0, 2, (n, k)).astype(np.int8)
    y = 3.0 + g @ np.array([1.0, -2.0, 0.5, 0.0, 0.3]) + 0.7 * rng.standard_normal(n)
    prior = GaussianPrior(rng.normal(size=k), rng.uniform(0.5, 2.0, k))
    post = posterior(g, y, prior, standardize=False)

    x = np.column_stack([np.ones(n), g])  # [n, 1 + k]
    lam0 = np.diag(np.r_[1e-10, prior.precision])  # flat intercept
    mu0 = np.r_[0.0, prior.mean]
    lam_n = x.T @ x + lam0
    mu_n = np.linalg.solve(lam_n, lam0 @ mu0 + x.T @ y)
    np.testing.assert_allclose(post.fit.w, mu_n[1:], rtol=1e-6)
    np.testing.assert_allclose(post.fit.b, mu_n[0], rtol=1e-6)
    np.testing.assert_allclose(np.linalg.inv(post.precision), np.linalg.inv(lam_n)[1:, 1:], rtol=1e-6)  # marginal of w
    # The conjugate update of the rate: b0 + (y^T y + mu0^T L0 mu0 - mu_n^T L_n mu_n) / 2.
    rate = NOISE_RATE + 0.5 * (y @ y + mu0 @ lam0 @ mu0 - mu_n @ lam_n @ mu_n)
    np.testing.assert_allclose(post.rate, rate, rtol=1e-6)
    assert post.shape == NOISE_SHAPE + (n - 1) / 2  # the intercept's flat prior takes one degree of freedom
    # Under a weak prior the noise estimate is near the planted variance 0.49 (40 points, 6 parameters).
    assert 0.3 < posterior(g, y, GaussianPrior.ridge(k, 1e-6), standardize=False).noise_variance < 0.8


def test_posterior_draws_match_its_mean_and_covariance():
    rng = np.random.default_rng(1)
    g = rng.integers(0, 2, (12, 3))
    y = g @ np.array([1.0, 0.0, -1.0]) + rng.standard_normal(12)
    post = posterior(g, y, GaussianPrior.ridge(3, 1.0))  # standardized, as the search fits it
    draws = post.sample(200_000, np.random.default_rng(2))  # [S, 3]
    np.testing.assert_allclose(draws.mean(axis=0), post.fit.w, atol=0.01)
    np.testing.assert_allclose(np.cov(draws.T), post.covariance(), rtol=0.03, atol=1e-3)
    # Without data: the prior, with the noise prior's E[s2] = 1 scaling it.
    empty = posterior(np.zeros((0, 3)), [], GaussianPrior.ridge(3, 2.0))
    np.testing.assert_allclose(empty.covariance(), np.eye(3) / 2.0)


def test_temperature_schedule_by_hand():
    assert temperature_at(0, 5, 2.0, 0.5) == 2.0
    np.testing.assert_allclose(temperature_at(4, 5, 2.0, 0.5), 0.5)
    np.testing.assert_allclose(temperature_at(2, 5, 2.0, 0.5), 1.0)  # geometric: sqrt(2 * 0.5)
    assert temperature_at(3, 5, 2.0, None) == 2.0


def test_thompson_search_is_seeded_and_repeats_graphs():
    def bandit(seed):
        rng = np.random.default_rng(seed)
        return lambda g: float(g[0] - g[2] + 0.5 * rng.standard_normal())

    config = PolicyExecutionConfig(sampler="thompson", episodes_per_graph=3)
    h1 = policy_execution_search(bandit(7), 3, 10, np.random.default_rng(0), config=config)
    h2 = policy_execution_search(bandit(7), 3, 10, np.random.default_rng(0), config=config)
    np.testing.assert_array_equal(h1.graphs, h2.graphs)
    np.testing.assert_array_equal(h1.values, h2.values)
    assert h1.best_graphs == h2.best_graphs
    assert len(h1.steps) == 10  # the last graph gets the one episode left
    for start in (0, 3, 6):
        assert len({to_bits(g) for g in h1.graphs[start : start + 3]}) == 1
    h3 = policy_execution_search(bandit(7), 3, 10, np.random.default_rng(1), config=config)
    assert not np.array_equal(h1.graphs, h3.graphs)


def test_thompson_draws_follow_the_posterior():
    # Before any data the posterior is the prior: s2 ~ InvGamma(2, 1) and w | s2 ~ N(mu, s2 / lambda), so
    # w_i is Student t with 4 degrees of freedom, scale sqrt((1/2) / lambda_i). A round of Thompson draws
    # keeps variable i with P(w_i > 0) = F_4(mu_i / scale_i), the t_4 CDF in closed form:
    # F_4(t) = 1/2 + (3/8) u (1 - t^2 / (12 (1 + t^2 / 4))), u = t / sqrt(1 + t^2 / 4).
    mu, lam = np.array([1.0, -0.5, 0.0]), np.array([1.0, 4.0, 2.0])
    t = mu / np.sqrt(0.5 / lam)
    u = t / np.sqrt(1 + t**2 / 4)
    expected = 0.5 + (3 / 8) * u * (1 - t**2 / (12 * (1 + t**2 / 4)))
    drawn: list[np.ndarray] = []

    def evaluate(graphs):
        drawn.append(graphs)
        return np.zeros(len(graphs))

    n = 5000  # one round of n draws (the search refits after each of them: keep n small)
    linear_graph_search(evaluate, 3, n, np.random.default_rng(0), sampler="thompson", prior=GaussianPrior(mu, lam), samples_per_fit=n)
    assert len(drawn) == 1 and drawn[0].shape == (n, 3)
    np.testing.assert_allclose(drawn[0].mean(axis=0), expected, atol=0.025)  # 3.5 standard errors
    assert fit_linear(np.zeros((0, 3)), [], GaussianPrior(mu, lam)).w.tolist() == mu.tolist()


def test_top_two_plays_the_runner_up_half_the_time():
    # One variable, before any data: Thompson's draw (the leader) keeps it with q = P(w > 0) = F_4(mu / scale)
    # (as above: mu = 1, lambda = 1, t = sqrt(2), q = 0.8875); top-two plays the leader with probability 1/2
    # and otherwise the other graph, so it keeps the variable with q / 2 + (1 - q) / 2 = 1/2 whatever q is.
    t = 1.0 / np.sqrt(0.5)
    u = t / np.sqrt(1 + t**2 / 4)
    q = 0.5 + (3 / 8) * u * (1 - t**2 / (12 * (1 + t**2 / 4)))
    kept = {}
    for sampler in ("thompson", "top-two"):
        drawn: list[np.ndarray] = []

        def evaluate(graphs, drawn=drawn):
            drawn.append(graphs)
            return np.zeros(len(graphs))

        linear_graph_search(evaluate, 1, 1500, np.random.default_rng(0), sampler=sampler, prior=GaussianPrior([1.0], [1.0]), samples_per_fit=1500)
        kept[sampler] = float(drawn[0].mean())
    assert abs(kept["thompson"] - q) < 0.03 and abs(kept["top-two"] - 0.5) < 0.05  # 3.7 and 3.9 standard errors
    # A posterior every draw of which ranks the leader best (w ~ 100 +- 0.001) has no challenger: the leader.
    sure = posterior(np.zeros((0, 2)), [], GaussianPrior([100.0, -100.0], [1e6, 1e6]))
    leader = np.array([1, 0], dtype=np.int8)
    np.testing.assert_array_equal(top_two_challenger(sure, leader, np.random.default_rng(0)), leader)
    loose = posterior(np.zeros((0, 2)), [], GaussianPrior.ridge(2))
    assert (top_two_challenger(loose, leader, np.random.default_rng(0)) != leader).any()


def test_log_return_regresses_the_log_of_the_returns():
    np.testing.assert_allclose(log_return_target(np.array([-5.0, 0.5, np.e, 100.0])), [0.0, 0.0, 1.0, np.log(100.0)])

    def bandit(seed):
        rng = np.random.default_rng(seed)
        return lambda g: float(30.0 * np.exp(0.9 * g[0] - 0.4 * g[1]) * rng.gamma(3.0, 1 / 3.0))

    config = PolicyExecutionConfig(sampler="thompson", log_return=True)
    h = policy_execution_search(bandit(3), 2, 12, np.random.default_rng(0), config=config)
    # The refit after the last episode is fit_linear on log R (standardized, ridge 1), computed here independently.
    expected = fit_linear(h.graphs, np.log(h.values), GaussianPrior.ridge(2, config.ridge))
    np.testing.assert_allclose(h.w, expected.w)
    raw = policy_execution_search(bandit(3), 2, 12, np.random.default_rng(0), config=PolicyExecutionConfig(sampler="thompson"))
    np.testing.assert_allclose(raw.w, fit_linear(raw.graphs, raw.values, GaussianPrior.ridge(2)).w)
    assert not np.allclose(h.w, fit_linear(h.graphs, h.values, GaussianPrior.ridge(2)).w)


def test_new_levers_key_the_config_only_when_set():
    # The result files are named by a hash of to_dict (causalcore.studies.defaults.StudyBudget): a config
    # without the new levers must give the dict it gave before they existed, so that its cached rows stay.
    before = dict(sampler="thompson", temperature=0.5, temperature_end=None, episodes_per_graph=1, answer="mean", ridge=1.0)
    assert PolicyExecutionConfig(sampler="thompson").to_dict() == before
    assert PolicyExecutionConfig(sampler="top-two", log_return=True).to_dict() == {**before, "sampler": "top-two", "log_return": True}
    with pytest.raises(ValueError, match="log_return"):
        PolicyExecutionConfig(log_return=1)


def test_answer_from_the_mean_or_the_last_draw():
    bandit = lambda g: float(g[0])  # noqa: E731
    mean = policy_execution_search(bandit, 2, 6, np.random.default_rng(0), config=PolicyExecutionConfig(sampler="thompson"))
    draw = policy_execution_search(bandit, 2, 6, np.random.default_rng(0), config=PolicyExecutionConfig(sampler="thompson", answer="draw"))
    np.testing.assert_array_equal(mean.graphs, draw.graphs)  # the answer does not change what is played
    assert [to_bits(s.graph) for s in draw.steps] == draw.best_graphs
    assert mean.best_graphs == ["".join("1" if x > 0 else "0" for x in s.w) for s in mean.steps]


def test_config_rejects_bad_values():
    for bad, match in [
        (dict(sampler="greedy"), "sampler"),
        (dict(answer="best"), "answer"),
        (dict(temperature=0.0), "temperature"),
        (dict(temperature_end=-1.0), "temperature_end"),
        (dict(episodes_per_graph=0), "episodes_per_graph"),
        (dict(ridge=0.0), "ridge"),
    ]:
        with pytest.raises(ValueError, match=match):
            PolicyExecutionConfig(**bad)
    with pytest.raises(ValueError, match="proper prior"):
        linear_graph_search(lambda g: np.zeros(len(g)), 2, 3, np.random.default_rng(0), sampler="thompson", ridge=0.0)
    with pytest.raises(ValueError, match="repeats"):
        linear_graph_search(lambda g: np.zeros(len(g)), 2, 3, np.random.default_rng(0), repeats=0)
