"""Algorithms 1-3 on planted problems whose answer is known.

- a bandit whose return is a known linear function of G plus noise (Algorithm 3),
  at MountainCar's and at Hopper's return scale with the same defaults;
- a synthetic imitation problem in which one input is a copy of the label's
  lag (a planted nuisance): the expert-query search must reject it
  (Algorithm 1 exact, Algorithm 2 with the linear model).
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
import torch

from causalcore.envs.environments import PreviousActionWrapper
from causalcore.imitation.bc import BCConfig, train_bc
from causalcore.imitation.losses import action_loss
from causalcore.search.disagreement import collect_pi_mix_states, most_disputed
from causalcore.search.expert_query import (
    expert_on_original_states,
    expert_query_exact,
    expert_query_exact_incremental,
    expert_query_linear,
)
from causalcore.search.graph_losses import graph_losses, per_sample_graph_losses
from causalcore.search.graphs import (
    AllOnes,
    NaiveBayes,
    PointMass,
    Uniform,
    all_graphs,
    from_bits,
    to_bits,
)
from causalcore.search.linear_model import GaussianPrior, fit_linear
from causalcore.search.policy_execution import (
    evaluate_graphs,
    make_episode_return,
    policy_execution_search,
)
from tests.causalcore.search.slow_causes import slow_causes

# A small, quick graph-conditional net: the planted problems are easy.
TEST_BC = BCConfig(graphs="uniform", steps=1500, batch_size=64, hidden=32, n_layers=3, learning_rate=3e-3)


pytestmark = pytest.mark.usefixtures("one_torch_thread")


# --- the regression ---------------------------------------------------------------


def test_fit_linear_by_hand():
    # One variable, G = [0, 1], y = [0, 1], ridge 1, no standardization:
    # centred Gc = [-1/2, 1/2], yc = [-1/2, 1/2]; w = (Gc.yc) / (Gc.Gc + 1) = 0.5 / 1.5 = 1/3.
    fit = fit_linear([[0], [1]], [0.0, 1.0], GaussianPrior.ridge(1, 1.0), standardize=False)
    np.testing.assert_allclose(fit.w, [1 / 3])
    np.testing.assert_allclose(fit.b, 0.5 - 0.5 / 3)  # b = mean(y) - mean(G) w
    # The same with prior mean 2: w = (0.5 + 1 * 2) / 1.5 = 5/3.
    fit = fit_linear([[0], [1]], [0.0, 1.0], GaussianPrior(np.array([2.0]), np.array([1.0])), standardize=False)
    np.testing.assert_allclose(fit.w, [5 / 3])


def test_fit_linear_recovers_noiseless_weights_and_scale():
    g = all_graphs(4)
    w_true = np.array([3.0, -2.0, 0.5, 0.0])
    y = 1000 + 100 * (g @ w_true)  # Hopper-like scale
    flat = GaussianPrior.ridge(4, 0.0)
    raw = fit_linear(g, y, flat, standardize=False)
    np.testing.assert_allclose(raw.w, 100 * w_true, atol=1e-8)
    np.testing.assert_allclose(raw.b, 1000, atol=1e-8)
    std = fit_linear(g, y, flat)  # standardized: w in units of std(y), same predictions
    np.testing.assert_allclose(std.w * std.scale, 100 * w_true, atol=1e-8)
    np.testing.assert_allclose(std.predict(g), y, atol=1e-8)


def test_fit_linear_without_data_or_variation_is_the_prior_mean():
    prior = GaussianPrior(np.array([0.7, -0.2]), np.array([1.0, 1.0]))
    np.testing.assert_allclose(fit_linear(np.zeros((0, 2)), [], prior).w, prior.mean)
    np.testing.assert_allclose(fit_linear([[1, 0]], [5.0], prior).w, prior.mean)  # one pair: no contrast
    # Equal returns of "10" and "01" are evidence that w_0 = w_1: the MAP moves to
    # (Gc^T Gc + I)^-1 (0 + mu) with Gc^T Gc = [[.5, -.5], [-.5, .5]] -> w = [0.475, 0.025].
    np.testing.assert_allclose(fit_linear([[1, 0], [0, 1]], [5.0, 5.0], prior).w, [0.475, 0.025])
    np.testing.assert_allclose(fit_linear([[1, 0], [0, 1]], [5.0, 5.0], GaussianPrior.ridge(2)).w, [0.0, 0.0])
    with pytest.raises(ValueError, match="semi-definite"):
        GaussianPrior(np.zeros(2), -np.eye(2))
    with pytest.raises(ValueError, match="diagonal"):
        GaussianPrior(np.zeros(2), np.ones(3))


# --- Algorithm 3 on planted bandits --------------------------------------------------


def linear_bandit(weights, base: float, noise: float, seed: int):
    """R(G) = base + <weights, G> + N(0, noise^2): the best graph is weights > 0."""
    rng = np.random.default_rng(seed)
    weights = np.asarray(weights, dtype=np.float64)

    def episode_return(graph: np.ndarray) -> float:
        return float(base + weights @ graph.astype(np.float64) + noise * rng.standard_normal())

    return episode_return


MOUNTAINCAR_W = [50.0, 40.0, -30.0]  # returns in about -200..-110; the nuisance (prev. action) hurts
HOPPER_W = [200.0] * 11 + [-300.0] * 3  # returns in about 0..2700


@pytest.mark.parametrize(
    "weights, base, noise, budget",
    [(MOUNTAINCAR_W, -200.0, 10.0, 10), (HOPPER_W, 500.0, 200.0, 50)],
    ids=["mountaincar-scale", "hopper-scale"],
)
def test_policy_execution_finds_the_best_graph_of_a_linear_bandit(weights, base, noise, budget):
    best = (np.asarray(weights) > 0).astype(np.int8)
    hits = 0
    for seed in range(20):
        history = policy_execution_search(linear_bandit(weights, base, noise, 1000 + seed), len(weights), budget, np.random.default_rng(seed))
        assert len(history.steps) == budget
        hits += bool((history.best_graph == best).all())
    assert hits >= 18, f"found the best graph in {hits} of 20 runs"


def test_policy_execution_on_a_nonlinear_hopper_like_bandit():
    # Reward collapses unless every cause is used, and halves per nuisance used: not linear in G.
    rng = np.random.default_rng(5)

    def episode_return(graph: np.ndarray) -> float:
        g = graph.astype(np.float64)
        return float(3000 * g[:11].mean() ** 4 * 0.5 ** g[11:].sum() + 100 * rng.standard_normal())

    hits = sum(
        to_bits(policy_execution_search(episode_return, 14, 50, np.random.default_rng(s)).best_graph) == "1" * 11 + "000"
        for s in range(20)
    )
    assert hits >= 14, f"found the true graph in {hits} of 20 runs"


def test_policy_execution_history_and_determinism():
    returns: list[float] = []

    def episode_return(graph):
        returns.append(float(graph.sum()))
        return returns[-1]

    h1 = policy_execution_search(episode_return, 3, 8, np.random.default_rng(0))
    h2 = policy_execution_search(lambda g: float(g.sum()), 3, 8, np.random.default_rng(0))
    assert [s.iteration for s in h1.steps] == list(range(1, 9))
    np.testing.assert_array_equal(h1.values, returns)  # one call per episode, recorded in order
    np.testing.assert_array_equal(h1.graphs, h2.graphs)
    assert h1.best_graphs == h2.best_graphs and len(h1.best_graphs) == 8
    assert to_bits(h1.initial_graph) == "000"  # w = 0 before any episode; ties go to 0
    assert to_bits(h1.best_graph) == "111"  # return = number of variables used
    assert all(set(r) == {"iteration", "graph", "value", "best_graph", "w"} for r in h1.to_records())
    np.testing.assert_allclose(h1.distribution().w, h1.w)
    with pytest.raises(ValueError, match="budget"):
        policy_execution_search(episode_return, 3, 0, np.random.default_rng(0))


def test_policy_execution_prior_from_a_learned_distribution():
    q = NaiveBayes.from_marginals([0.9, 0.9, 0.1])  # a learned q(G) that believes "110"
    prior = GaussianPrior.from_distribution(q, temperature=0.5, strength=1.0)
    np.testing.assert_allclose(NaiveBayes(prior.mean, 0.5).marginals(), [0.9, 0.9, 0.1])  # w starts at q
    history = policy_execution_search(lambda g: 0.0, 3, 5, np.random.default_rng(0), prior=prior)
    assert to_bits(history.initial_graph) == "110"
    assert to_bits(history.best_graph) == "110"  # uninformative returns: the MAP is the prior mean
    # A strong prior against the truth overrides a few noisy episodes; a weak one does not.
    wrong = GaussianPrior(np.array([-1.0, -1.0, 1.0]), np.full(3, 1e6))
    bandit = linear_bandit(MOUNTAINCAR_W, -200.0, 10.0, 1)
    assert to_bits(policy_execution_search(bandit, 3, 10, np.random.default_rng(0), prior=wrong).best_graph) == "001"
    with pytest.raises(ValueError, match="prior is over 2 variables"):
        policy_execution_search(bandit, 3, 10, np.random.default_rng(0), prior=GaussianPrior.ridge(2))


# --- a planted nuisance: the lagged label --------------------------------------------


def planted_problem(n: int, rng: np.random.Generator, *, n_causes: int, lags: tuple[int, ...], intervene: bool):
    """States [causes..., nuisances...] and expert actions, with the nuisance a lagged copy of the label.

    Causes follow slow AR(1) processes (coefficient 0.95); the expert acts
    a_t = 1[sum of causes > 0], so a_t rarely changes and the nuisance
    a_{t-lag} agrees with it ~90% of the time in the demonstrations. In
    "intervened" states (``intervene``) the nuisances are random bits,
    decorrelated from the label, as when an imitator picked A_{t-1}.
    """
    causes = slow_causes(n, rng, n_causes)
    actions = (causes.sum(axis=1) > 0).astype(np.int64)  # [n]
    if intervene:
        nuisances = rng.integers(0, 2, size=(n, len(lags))).astype(np.float64)
    else:
        nuisances = np.stack([np.concatenate([np.zeros(k), actions[:-k]]) for k in lags], axis=1)  # [n, n_lags]
    return np.concatenate([causes, nuisances], axis=1).astype(np.float32), actions


@pytest.fixture(scope="module")
def planted_3():
    """MountainCar-like: two causes and the previous action (true graph "110")."""
    demo_x, demo_a = planted_problem(3000, np.random.default_rng(0), n_causes=2, lags=(1,), intervene=False)
    model = train_bc(demo_x, demo_a, discrete=True, n_actions=2, config=TEST_BC, seed=0).model
    x, a = planted_problem(3000, np.random.default_rng(1), n_causes=2, lags=(1,), intervene=True)
    return model, demo_x, demo_a, x, a


def test_planted_nuisance_confuses_behavioural_cloning(planted_3):
    model, demo_x, demo_a, x, a = planted_3
    assert (demo_x[:, 2] == demo_a).mean() > 0.85  # the nuisance nearly equals the label in the demos
    demo = dict(zip(["000", "001", "110"], graph_losses(model, demo_x, demo_a, [from_bits(b) for b in ("000", "001", "110")]), strict=True))
    assert demo["001"] < 0.6 * demo["000"]  # the nuisance alone looks predictive on demonstrations ...
    inter = dict(zip(["000", "001"], graph_losses(model, x, a, [from_bits("000"), from_bits("001")]), strict=True))
    assert inter["001"] > inter["000"]  # ... and is worse than nothing once decorrelated


def test_expert_query_exact_rejects_the_planted_nuisance(planted_3):
    model, _, _, x, a = planted_3
    queries = most_disputed(model, x, 100, Uniform(3), np.random.default_rng(2))  # Algorithm 1's selection
    assert len(queries) == 100
    scores = expert_query_exact(model, x[queries], a[queries])  # the expert labels a[queries]: 100 queries
    assert scores.n_queries == 100
    assert scores.best_bits == "110", dict(zip(map(to_bits, scores.graphs), np.round(scores.losses, 3), strict=True))
    assert scores.loss_of("110") < scores.loss_of("111")
    # chunked over graphs, the same losses
    np.testing.assert_allclose(expert_query_exact(model, x[queries], a[queries], max_rows=150).losses, scores.losses, rtol=1e-6)


def test_expert_query_exact_incremental(planted_3):
    model, _, _, x, a = planted_3
    queries = most_disputed(model, x, 100, Uniform(3), np.random.default_rng(2))
    steps = expert_query_exact_incremental(model, x[queries], a[queries], batch_size=30)
    assert [s.n_queries for s in steps] == [30, 60, 90, 100]
    full = expert_query_exact(model, x[queries], a[queries])
    np.testing.assert_allclose(steps[-1].losses, full.losses, rtol=1e-5)
    for s in steps:  # after n labels: Algorithm 1 on the n most disputed states
        np.testing.assert_allclose(s.losses, graph_losses(model, x[queries[: s.n_queries]], a[queries[: s.n_queries]], all_graphs(3)), rtol=1e-5)
    assert steps[-1].best_bits == "110"
    custom = expert_query_exact_incremental(model, x[queries], a[queries], [10, 100])
    assert [s.n_queries for s in custom] == [10, 100]
    per_sample = per_sample_graph_losses(model, x[queries], a[queries], all_graphs(3), max_rows=64)
    assert per_sample.shape == (8, 100)
    with pytest.raises(ValueError, match="increasing"):
        expert_query_exact_incremental(model, x[queries], a[queries], [50, 10])


def test_expert_query_map_under_a_graph_prior(planted_3):
    model, _, _, x, a = planted_3
    queries = most_disputed(model, x, 100, Uniform(3), np.random.default_rng(2))
    plain = expert_query_exact_incremental(model, x[queries], a[queries], [5, 100])
    graphs = all_graphs(3)
    # A prior 100 times against the argmin "110": with 5 labels it decides (the answer is "111",
    # nearly as good on them), with 100 the labels outweigh it (energy n * L_n(G) - log p(G), by hand).
    log_prior = np.log(np.where([to_bits(g) == "110" for g in graphs], 0.01, 1.0))
    steps = expert_query_exact_incremental(model, x[queries], a[queries], [5, 100], log_prior=log_prior, nll_scale=2.0)
    for s, p in zip(steps, plain, strict=True):
        np.testing.assert_allclose(s.losses, p.losses)  # the losses are the prior's to weigh, not to change
        by_hand = s.n_queries * 2.0 * p.losses - log_prior
        assert s.best_index == int(np.argmin(by_hand))
    assert plain[1].best_bits == "110" and steps[1].best_bits == "110"
    assert steps[0].best_bits == "111"
    # a uniform prior changes nothing
    flat = expert_query_exact_incremental(model, x[queries], a[queries], [5, 100], log_prior=np.full(8, -np.log(8)))
    assert [s.best_bits for s in flat] == [s.best_bits for s in plain]
    with pytest.raises(ValueError, match="one entry per candidate"):
        expert_query_exact_incremental(model, x[queries], a[queries], [5], log_prior=np.zeros(3))
    with pytest.raises(ValueError, match="nll_scale"):
        expert_query_exact_incremental(model, x[queries], a[queries], [5], nll_scale=0.0)


def test_expert_query_exact_continuous_actions():
    # Continuous expert a_t = c1 + c2 (MSE loss); nuisance = a_{t-1}, nearly equal to a_t in the demos.
    rng = np.random.default_rng(4)
    x, _ = planted_problem(3001, rng, n_causes=2, lags=(1,), intervene=False)
    act = x[:, :2].sum(axis=1)  # [n]
    x[:, 2] = np.concatenate([[0.0], act[:-1]])
    demo_x, demo_a = x[1:], act[1:, None]  # [n, 3], [n, 1]
    model = train_bc(demo_x, demo_a, discrete=False, n_actions=1, config=TEST_BC, seed=0).model
    q_x = demo_x[:200].copy()
    q_x[:, 2] = rng.permutation(q_x[:, 2])  # intervened: the nuisance decorrelated
    scores = expert_query_exact(model, q_x, demo_a[:200])
    assert scores.best_bits == "110", dict(zip(map(to_bits, scores.graphs), np.round(scores.losses, 3), strict=True))


@pytest.fixture(scope="module")
def planted_6():
    """Three causes, three nuisances (the label lagged by 1, 2 and 3 steps): true graph "111000"."""
    demo_x, demo_a = planted_problem(3000, np.random.default_rng(0), n_causes=3, lags=(1, 2, 3), intervene=False)
    model = train_bc(demo_x, demo_a, discrete=True, n_actions=2, config=TEST_BC, seed=0).model
    x, a = planted_problem(3000, np.random.default_rng(1), n_causes=3, lags=(1, 2, 3), intervene=True)
    queries = most_disputed(model, x, 100, Uniform(6), np.random.default_rng(3))
    return model, x[queries], a[queries]


def test_expert_query_linear_finds_the_exact_answer(planted_6):
    model, qx, qa = planted_6
    exact = expert_query_exact(model, qx, qa)
    assert exact.best_bits == "111000"
    for seed in range(3):
        history = expert_query_linear(model, qx, qa, 100, np.random.default_rng(seed))
        assert to_bits(history.best_graph) == "111000", (seed, np.round(history.w, 2))
        assert not history.maximize and len(history.steps) == 100
        assert (history.w[:3] > 0).all() and (history.w[3:] < 0).all()  # score weights: + cause, - nuisance
    # the values recorded are the graphs' losses on the labels
    np.testing.assert_allclose(history.values[:5], graph_losses(model, qx, qa, history.graphs[:5]), rtol=1e-6)
    batched = expert_query_linear(model, qx, qa, 100, np.random.default_rng(0), samples_per_fit=10)
    assert len(batched.steps) == 100 and to_bits(batched.best_graph) == "111000"


# --- states of pi_mix, and the expert on them ------------------------------------------


class Walk(gym.Env):
    """A 1-D walk: push left (0) or right (1) by 0.2; reward -|x|; 10 steps per episode."""

    observation_space = gym.spaces.Box(-10.0, 10.0, shape=(1,), dtype=np.float32)
    action_space = gym.spaces.Discrete(2)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.x, self.t = float(self.np_random.uniform(-1, 1)), 0
        return np.array([self.x], dtype=np.float32), {}

    def step(self, action):
        self.x += 0.2 if int(action) == 1 else -0.2
        self.t += 1
        return np.array([self.x], dtype=np.float32), -abs(self.x), False, self.t >= 10, {}


def make_confounded_walk() -> gym.Env:
    return PreviousActionWrapper(Walk(), np.zeros(1, dtype=np.float32))


def test_collect_pi_mix_states_and_expert_labels():
    rng = np.random.default_rng(0)
    demo_x = np.stack([rng.uniform(-1, 1, 200), rng.integers(0, 2, 200)], axis=1).astype(np.float32)
    demo_a = (demo_x[:, 0] < 0).astype(np.int64)
    model = train_bc(demo_x, demo_a, discrete=True, n_actions=2, config=BCConfig(graphs="uniform", steps=50), seed=0).model
    states = collect_pi_mix_states(make_confounded_walk, model, Uniform(2), 6, seed=3, rng=np.random.default_rng(1))
    assert states.shape == (60, 2) and states.dtype == np.float32  # 6 episodes of 10 steps
    again = collect_pi_mix_states(make_confounded_walk, model, Uniform(2), 6, seed=3, rng=np.random.default_rng(1))
    np.testing.assert_array_equal(states, again)  # same seeds, same states
    one = collect_pi_mix_states(make_confounded_walk, model, PointMass("10"), 2, seed=3, rng=rng)
    assert one.shape == (20, 2)
    assert collect_pi_mix_states(make_confounded_walk, model, AllOnes(2), 1, seed=0, rng=rng).shape == (10, 2)
    expert = expert_on_original_states(lambda s: (s[:, 0] < 0).astype(np.int64), n_original=1)
    np.testing.assert_array_equal(expert(np.array([[-0.5, 1.0], [0.5, 0.0]])), [1, 0])


def test_policy_execution_on_an_environment():
    rng = np.random.default_rng(0)
    demo_x = np.stack([rng.uniform(-1, 1, 300), rng.integers(0, 2, 300)], axis=1).astype(np.float32)
    demo_a = (demo_x[:, 0] < 0).astype(np.int64)  # the expert walks towards 0; column 1 is a distractor
    model = train_bc(demo_x, demo_a, discrete=True, n_actions=2, config=BCConfig(graphs="uniform", steps=300), seed=0).model
    episode_return = make_episode_return(make_confounded_walk, model, seed=11)
    first, second = episode_return(from_bits("10")), episode_return(from_bits("10"))
    assert first != second  # a new start state per intervention ...
    again = make_episode_return(make_confounded_walk, model, seed=11)
    assert again(from_bits("10")) == first  # ... reproducibly
    history = policy_execution_search(episode_return, 2, 6, np.random.default_rng(0))
    assert len(history.steps) == 6
    best = evaluate_graphs(make_confounded_walk, model, [s.best_graph for s in history.steps], 4, seed=99)
    assert set(best) == set(history.best_graphs)  # each distinct graph evaluated once
    scores = evaluate_graphs(make_confounded_walk, model, ["10", "00", "10"], 4, seed=99)
    assert list(scores) == ["10", "00"]
    assert scores["10"] > scores["00"]  # using the position beats a blind policy


def _walk_return(x0: float, step: float) -> float:
    """The Walk's return by hand: 10 pushes of ``step`` from x0, reward -|x| after each."""
    return -sum(abs(x0 + step * t) for t in range(1, 11))


def _walk_start(seed: int) -> float:
    return float(make_confounded_walk().reset(seed=seed)[0][0])


def test_policy_execution_acts_with_a_policy_per_graph_by_hand():
    # act_for: graph "10" always pushes right, "01" always left (a BC refitted per candidate, in the study); the
    # shared network is never asked. Intervention j is run_episodes' episode 0 of seed episode_seed(11, j), so it resets
    # with episode_seed(episode_seed(11, j), 0); evaluation episode j with episode_seed(99, j).
    from causalcore.envs.rollout import episode_seed
    from causalcore.search.policy_execution import PolicyExecutionConfig
    from causalcore.studies.methods import policy_execution_rows

    pushes = {"10": 1, "01": 0}

    def act_for(graph):
        action = pushes[to_bits(graph)]
        return lambda obs: np.full(len(obs), action)

    step = {"10": 0.2, "01": -0.2}
    model = train_bc(np.zeros((8, 2), np.float32), np.zeros(8, np.int64), discrete=True, n_actions=2, config=BCConfig(steps=1), seed=0).model
    episode_return = make_episode_return(make_confounded_walk, model, seed=11, act_for=act_for)
    for j, bits in enumerate(["10", "01", "10"]):
        assert episode_return(from_bits(bits)) == pytest.approx(_walk_return(_walk_start(episode_seed(episode_seed(11, j), 0)), step[bits]))
    scores = evaluate_graphs(make_confounded_walk, model, ["01", "10", "01"], 3, seed=99, act_for=act_for)
    starts = [_walk_start(episode_seed(99, j)) for j in range(3)]
    assert list(scores) == ["01", "10"]
    for bits, score in scores.items():
        assert score == pytest.approx(np.mean([_walk_return(x0, step[bits]) for x0 in starts]))
    with pytest.raises(KeyError):  # a graph act_for has no policy for is not played by the shared network instead
        evaluate_graphs(make_confounded_walk, model, ["11"], 1, seed=0, act_for=act_for)

    class WalkContext:  # the StudyContext parts policy execution uses, over the 2 candidates "10" and "01"
        seed, prior = 3, "uniform"

        def search_space(self, n_vars):
            return type("TwoCandidates", (), {"k": 1, "expand": staticmethod(lambda sub: np.array([1, 0], np.int8) if sub[0] else np.array([0, 1], np.int8))})()

        def episode_return(self, model, act_for=None):
            return make_episode_return(make_confounded_walk, model, seed=11, act_for=act_for)

        def evaluate_graphs(self, model, graphs, act_for=None):
            return evaluate_graphs(make_confounded_walk, model, graphs, 3, seed=99, act_for=act_for)

        def row(self, method, n_episodes, n_queries, reward, graph):
            return dict(n_episodes=n_episodes, graph=to_bits(graph), reward=reward)

    rows = policy_execution_rows(WalkContext(), model, 4, config=PolicyExecutionConfig(), act_for=act_for)
    assert [r["n_episodes"] for r in rows] == list(range(5))
    for r in rows:  # each row's reward is its answer's own policy, evaluated
        assert r["reward"] == pytest.approx(np.mean([_walk_return(x0, step[r["graph"]]) for x0 in starts]))


def test_label_noise_likelihood_by_hand():
    # logits for 3 actions on two states; labels 0 (likely) and 2 (unlikely)
    out = torch.tensor([[2.0, 0.0, -1.0], [4.0, 0.0, -4.0]])
    y = torch.tensor([0, 2])
    p = torch.softmax(out, dim=-1).numpy()
    eps = 0.1
    by_hand = -np.log((1 - eps) * p[[0, 1], [0, 2]] + eps / 3)
    got = action_loss(out, y, True, reduction="none", label_noise=eps).numpy()
    np.testing.assert_allclose(got, by_hand, rtol=1e-6)
    assert got.max() < np.log(3 / eps)  # one label costs at most log(K / eps) ...
    plain = action_loss(out, y, True, reduction="none").numpy()
    assert plain[1] > np.log(3 / eps)  # ... where plain cross-entropy is unbounded
    with pytest.raises(ValueError, match="continuous"):
        action_loss(out, out, False, label_noise=eps)
    with pytest.raises(ValueError, match=r"\[0, 1\)"):
        action_loss(out, y, True, label_noise=1.0)


def test_label_noise_lets_right_answers_outweigh_confident_mistakes(planted_3):
    # Graph "110" wrong with high confidence on 5 labels of 100: plain cross-entropy picks "111"
    # (measured 0.35 vs 0.48 nats), the eps-noise likelihood the graph right on the other 95.
    model, _, _, x, a = planted_3
    queries = most_disputed(model, x, 100, Uniform(3), np.random.default_rng(2))
    labels = a[queries].copy()
    scores = expert_query_exact(model, x[queries], labels, label_noise=0.1)
    assert scores.best_bits == "110"
    with torch.no_grad():
        pred = model(torch.as_tensor(x[queries]), torch.tensor([[1.0, 1.0, 0.0]]).expand(100, 3))
    conf = torch.softmax(pred, -1).max(-1).values.numpy()
    flip = np.argsort(-conf)[:5]  # its five most confident answers, made wrong
    labels[flip] = 1 - labels[flip]
    plain = expert_query_exact(model, x[queries], labels)
    robust = expert_query_exact(model, x[queries], labels, label_noise=0.1)
    assert plain.best_bits != "110", dict(zip(map(to_bits, plain.graphs), np.round(plain.losses, 3), strict=True))
    assert robust.best_bits == "110", dict(zip(map(to_bits, robust.graphs), np.round(robust.losses, 3), strict=True))


def test_policy_execution_rows_follow_the_budget_config():
    # The study's rows for one seed under Thompson sampling are the search's own answers, evaluated.
    from causalcore.search.policy_execution import PolicyExecutionConfig
    from causalcore.studies.methods import policy_execution_rows

    rng = np.random.default_rng(0)
    demo_x = np.stack([rng.uniform(-1, 1, 300), rng.integers(0, 2, 300)], axis=1).astype(np.float32)
    demo_a = (demo_x[:, 0] < 0).astype(np.int64)
    model = train_bc(demo_x, demo_a, discrete=True, n_actions=2, config=BCConfig(graphs="uniform", steps=300), seed=0).model

    class WalkContext:  # the StudyContext parts policy execution uses
        seed, prior = 3, "uniform"

        def search_space(self, n_vars):
            return None  # every graph

        def episode_return(self, model, act_for=None):
            return make_episode_return(make_confounded_walk, model, seed=11, act_for=act_for)

        def evaluate_graphs(self, model, graphs, act_for=None):
            return evaluate_graphs(make_confounded_walk, model, graphs, 2, seed=99, act_for=act_for)

        def row(self, method, n_episodes, n_queries, reward, graph):
            return dict(method=method, n_episodes=n_episodes, graph=to_bits(graph))

    config = PolicyExecutionConfig(sampler="thompson", episodes_per_graph=2)
    rows = policy_execution_rows(WalkContext(), model, 6, config=config)
    history = policy_execution_search(make_episode_return(make_confounded_walk, model, seed=11), 2, 6, np.random.default_rng(3), config=config)
    assert [r["n_episodes"] for r in rows] == list(range(7))
    assert [r["graph"] for r in rows] == ["00", *history.best_graphs]
    assert [to_bits(g) for g in history.graphs[::2]] == [to_bits(g) for g in history.graphs[1::2]]  # each graph twice
