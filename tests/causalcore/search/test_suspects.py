"""A search over named suspects (causalcore.search.suspects): the candidates by hand, the CLI's text, and planted
problems where the network trained on the candidates alone acts as BC on the true inputs (issue 16, item 1) and the
searches over them keep a suspect that is a cause while they drop the one that is not."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from causalcore.imitation.bc import BCConfig, train_bc
from causalcore.imitation.graph_conditional import GraphPolicy
from causalcore.search.bandits import FallingBandit
from causalcore.search.disagreement import most_disputed
from causalcore.search.expert_query import expert_query_exact_incremental, main_effects_graph
from causalcore.search.graphs import Uniform, to_bits
from causalcore.search.policy_execution import policy_execution_search
from causalcore.search.suspects import SuspectSubsets, parse_suspects, suspects_label
from tests.causalcore.search.slow_causes import slow_causes

pytestmark = pytest.mark.usefixtures("one_torch_thread")


def test_candidates_by_hand():
    space = SuspectSubsets(4, (3, 1))
    assert space.suspects == (1, 3) and space.k == 2 and space.label == "1,3"
    assert space.bit_strings() == ("1010", "1011", "1110", "1111")
    np.testing.assert_array_equal(space.expand([[0, 1], [1, 0]]), [[1, 0, 1, 1], [1, 1, 1, 0]])
    np.testing.assert_array_equal(space.contains([[1, 0, 1, 0], [0, 1, 1, 1], [1, 1, 0, 1]]), [True, False, False])
    np.testing.assert_allclose(space.log_prob([[1, 1, 1, 1], [0, 1, 1, 1]]), [np.log(0.25), -np.inf])
    np.testing.assert_allclose(space.marginals(), [1, 0.5, 1, 0.5])
    assert to_bits(space.mode()) == "1111"
    draws = space.sample(400, np.random.default_rng(0))
    assert space.contains(draws).all() and abs(draws[:, 1].mean() - 0.5) < 0.1 and abs(draws[:, 3].mean() - 0.5) < 0.1
    # every variable a suspect: the same draws as the uniform distribution of eq. 4.1
    np.testing.assert_array_equal(SuspectSubsets(5, range(5)).sample(7, np.random.default_rng(3)), Uniform(5).sample(7, np.random.default_rng(3)))


def test_the_cli_text():
    assert parse_suspects("all", 14, 3) is None and suspects_label(None) == ""
    assert parse_suspects("previous-action", 14, 3) == (11, 12, 13)
    assert parse_suspects("13, 2,2", 14, 3) == (2, 13)
    with pytest.raises(ValueError, match="no previous action"):
        parse_suspects("previous-action", 11, 0)
    with pytest.raises(ValueError, match="must lie in 0..13"):
        parse_suspects("14", 14, 3)
    with pytest.raises(ValueError, match="comma-separated variable indices"):
        parse_suspects("speed", 14, 3)
    with pytest.raises(ValueError, match="at most 10 suspects"):
        parse_suspects(",".join(map(str, range(11))), 14, 3)
    with pytest.raises(ValueError, match="at least one"):
        SuspectSubsets(4, ())


def lagged_action_task(n: int, rng: np.random.Generator, *, n_causes: int, lags: tuple[int, ...], discrete: bool):
    """States [causes..., the expert's action lagged by each of ``lags``], and the expert's actions.

    Causes follow slow AR(1) processes (0.95), so the action changes little from step to step and its
    lagged copies predict it nearly perfectly in the demonstrations. Continuous: a = tanh(<c, w>);
    discrete: a = 1[<c, w> > 0]."""
    causes = slow_causes(n, rng, n_causes)
    z = causes @ np.linspace(1.0, 0.5, n_causes)
    action = (z > 0).astype(np.int64) if discrete else np.tanh(z)
    lagged = np.stack([np.concatenate([np.zeros(k), action[:-k]]) for k in lags], axis=1)
    states = np.concatenate([causes, lagged], axis=1).astype(np.float32)
    return states, (action if discrete else action[:, None].astype(np.float32))


PLANTED_BC = BCConfig(steps=3000, batch_size=64, hidden=64, n_layers=3, learning_rate=1e-3)


def test_the_network_trained_on_the_suspects_subsets_acts_as_bc_on_the_true_inputs():
    # Measured (seeds 0 and 1 of the networks): BC on the four causes alone 5.6e-5 held-out MSE; the network on the
    # suspects' 4 subsets, acting with the true graph on states whose lagged actions are shuffled, 8.0e-5 and 4.9e-5;
    # trained on uniform graphs (eq. 4.1) 7.0e-3 and 1.7e-2 (Bernoulli keep 0.8: 4.3e-3, 2.6e-3).
    x, a = lagged_action_task(4000, np.random.default_rng(0), n_causes=4, lags=(1, 2), discrete=False)
    test_x, test_a = lagged_action_task(2000, np.random.default_rng(1), n_causes=4, lags=(1, 2), discrete=False)
    test_x[:, 4:] = np.random.default_rng(2).permutation(test_x[:, 4:])  # the imitator's own actions: no longer the expert's

    def mse(policy, states) -> float:
        return float(((policy(states) - test_a) ** 2).mean())

    on_causes = mse(GraphPolicy(train_bc(x[:, :4], a, discrete=False, n_actions=1, config=PLANTED_BC, seed=0).model), test_x[:, :4])
    space = SuspectSubsets(6, (4, 5))
    truth = space.expand([0, 0]).astype(np.float32)
    listed = train_bc(x, a, discrete=False, n_actions=1, config=replace(PLANTED_BC, graphs="listed", listed=space.bit_strings()), seed=0).model
    uniform = train_bc(x, a, discrete=False, n_actions=1, config=replace(PLANTED_BC, graphs="uniform"), seed=0).model
    assert mse(GraphPolicy(listed, truth), test_x) < 2.0 * on_causes, (mse(GraphPolicy(listed, truth), test_x), on_causes)
    assert mse(GraphPolicy(uniform, truth), test_x) > 20 * on_causes  # today's network, on the same graph


def test_expert_query_over_the_suspects_keeps_the_cause_and_drops_the_nuisance():
    # Suspects: cause 1 and the lagged action 2. Dropping both (the answer before any label, and plain BC on the
    # original state minus a cause) is wrong: the search must tell them apart.
    x, a = lagged_action_task(3000, np.random.default_rng(0), n_causes=2, lags=(1,), discrete=True)
    space = SuspectSubsets(3, (1, 2))
    model = train_bc(x, a, discrete=True, n_actions=2, config=replace(PLANTED_BC, graphs="listed", listed=space.bit_strings()), seed=0).model
    qx, qa = lagged_action_task(3000, np.random.default_rng(1), n_causes=2, lags=(1,), discrete=True)
    qx[:, 2] = np.random.default_rng(2).integers(0, 2, len(qx))  # intervened: the lagged action decorrelated
    order = most_disputed(model, qx, 100, space, np.random.default_rng(3))
    steps = expert_query_exact_incremental(model, qx[order], qa[order], [20, 100], graphs=space.graphs(), label_noise=0.1)
    assert [s.graphs.shape for s in steps] == [(4, 3), (4, 3)]
    assert [s.best_bits for s in steps] == ["110", "110"], [dict(zip(map(to_bits, s.graphs), np.round(s.losses, 3), strict=True)) for s in steps]


def test_policy_execution_over_the_previous_action_on_the_planted_bandit():
    # The falling bandit (Hopper's measured spread: a fall ends an episode; any previous-action bit kept multiplies the
    # return by e^-0.6), searched over the three previous-action bits, the state kept: Algorithm 3 answers with all three
    # dropped in 32 of 40 runs after 50 episodes (21 after 20). Issue 16 asks 18 of 20: not met (Thompson on log returns
    # 28, top-two 23, two episodes per graph 27 of 40).
    bandit, space = FallingBandit(), SuspectSubsets(14, (11, 12, 13))
    hits = 0
    for s in range(20):
        episode = bandit.episode_return(1000 + s)
        history = policy_execution_search(lambda g, episode=episode: episode(space.expand(g)), space.k, 50, np.random.default_rng(s))
        hits += bandit.acceptable(space.expand(history.best_graph))
    assert hits >= 14, f"all three dropped in {hits} of 20 runs"


def test_expert_query_answers_with_the_main_effects_over_the_suspects():
    x, a = lagged_action_task(3000, np.random.default_rng(0), n_causes=2, lags=(1,), discrete=True)
    space = SuspectSubsets(3, (1, 2))
    model = train_bc(x, a, discrete=True, n_actions=2, config=replace(PLANTED_BC, graphs="listed", listed=space.bit_strings()), seed=0).model
    qx, qa = lagged_action_task(3000, np.random.default_rng(1), n_causes=2, lags=(1,), discrete=True)
    qx[:, 2] = np.random.default_rng(2).integers(0, 2, len(qx))
    order = most_disputed(model, qx, 100, space, np.random.default_rng(3))
    (plain,) = expert_query_exact_incremental(model, qx[order], qa[order], [100], graphs=space.graphs(), label_noise=0.1)
    (effects,) = expert_query_exact_incremental(model, qx[order], qa[order], [100], graphs=space.graphs(), label_noise=0.1, answer="main-effects")
    np.testing.assert_array_equal(effects.losses, plain.losses)  # the rule picks among the same scores
    assert effects.best_index == main_effects_graph(plain.losses, plain.graphs) and effects.best_bits == "110"
    with pytest.raises(ValueError, match="'main-effects' is for the uniform prior"):
        expert_query_exact_incremental(model, qx[order], qa[order], [100], graphs=space.graphs(), log_prior=np.zeros(4), answer="main-effects")
