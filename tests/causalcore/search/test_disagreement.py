"""pi_mix, D(S) = E_G KL(pi_G || pi_mix), the continuous spread, and query selection."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from causalcore.imitation.graph_conditional import GraphConditionalMLP
from causalcore.imitation.init import seeded_init_
from causalcore.search.disagreement import (
    action_spread,
    committee,
    disagreement_scores,
    graph_outputs,
    kl_disagreement,
    mixture_log_probs,
    most_disputed,
    select_queries,
)
from causalcore.search.graphs import AllOnes, NaiveBayes, Uniform, all_graphs


def logits_of(probs) -> np.ndarray:
    with np.errstate(divide="ignore"):
        return np.log(np.asarray(probs, dtype=np.float64))


def test_kl_to_the_mean_by_hand():
    # Two graphs on one state: pi_1 = [1, 0], pi_2 = [0.5, 0.5]; pi_mix = [0.75, 0.25].
    # KL(pi_1 || mix) = 1 * ln(1 / 0.75)                          = ln(4/3)     ≈ 0.28768
    # KL(pi_2 || mix) = 0.5 ln(0.5 / 0.75) + 0.5 ln(0.5 / 0.25)  = 0.5 ln(4/3) ≈ 0.14384
    # D = (0.28768 + 0.14384) / 2 = 0.75 ln(4/3) ≈ 0.21576
    # Check, as a Jensen-Shannon divergence: H(mix) - mean H(pi_k)
    #   = -(0.75 ln 0.75 + 0.25 ln 0.25) - (0 + ln 2) / 2 = 0.56234 - 0.34657 = 0.21576.
    logits = logits_of([[[1.0, 0.0]], [[0.5, 0.5]]])  # [K=2, B=1, A=2], with a -inf logit
    np.testing.assert_allclose(np.exp(mixture_log_probs(logits)), [[0.75, 0.25]])
    d = kl_disagreement(logits)
    assert d.shape == (1,)
    np.testing.assert_allclose(d, [0.75 * math.log(4 / 3)], rtol=1e-12)
    np.testing.assert_allclose(d, [-(0.75 * math.log(0.75) + 0.25 * math.log(0.25)) - math.log(2) / 2], rtol=1e-12)


def test_kl_to_the_mean_with_weights_by_hand():
    # Weights [0.25, 0.75]: mix = 0.25 [1, 0] + 0.75 [0.5, 0.5] = [0.625, 0.375].
    # KL(pi_1 || mix) = ln(1 / 0.625) = ln 1.6                      ≈ 0.470004
    # KL(pi_2 || mix) = 0.5 ln(0.5 / 0.625) + 0.5 ln(0.5 / 0.375)   ≈ 0.032272
    # D = 0.25 * 0.470004 + 0.75 * 0.032272                         ≈ 0.141705
    logits = logits_of([[[1.0, 0.0]], [[0.5, 0.5]]])
    expected = 0.25 * math.log(1.6) + 0.75 * (0.5 * math.log(0.8) + 0.5 * math.log(4 / 3))
    np.testing.assert_allclose(kl_disagreement(logits, weights=[1.0, 3.0]), [expected], rtol=1e-12)
    assert abs(expected - 0.141705) < 1e-5


def test_agreeing_graphs_do_not_disagree_and_logits_are_shift_invariant():
    rng = np.random.default_rng(0)
    same = np.tile(rng.normal(size=(1, 5, 3)), (4, 1, 1))  # [K=4, B=5, A=3], every graph equal
    np.testing.assert_allclose(kl_disagreement(same), np.zeros(5), atol=1e-12)
    logits = rng.normal(size=(3, 5, 4))
    shifted = logits + rng.normal(size=(3, 5, 1))  # softmax is invariant to a per-row shift
    np.testing.assert_allclose(kl_disagreement(logits), kl_disagreement(shifted), rtol=1e-10)
    # one certain graph against another certain, opposite one: KL = ln 2 each -> D = ln 2
    opposite = logits_of([[[1.0, 0.0]], [[0.0, 1.0]]])
    np.testing.assert_allclose(kl_disagreement(opposite), [math.log(2)])
    # a graph without weight takes no part
    np.testing.assert_allclose(kl_disagreement(opposite, weights=[1.0, 0.0]), [0.0], atol=1e-12)


def test_continuous_spread_by_hand():
    # Two graphs, 2-D actions [0, 0] and [2, 0]: mean [1, 0], squared distances 1 and 1 -> D = 1.
    np.testing.assert_allclose(action_spread([[[0.0, 0.0]], [[2.0, 0.0]]]), [1.0])
    # Three graphs, 1-D actions 0, 1, 5: mean 2, squared distances 4, 1, 9 -> D = 14 / 3.
    np.testing.assert_allclose(action_spread(np.array([[[0.0]], [[1.0]], [[5.0]]])), [14 / 3])
    # Weights [0.5, 0.25, 0.25]: mean 0.25 + 1.25 = 1.5; distances 2.25, 0.25, 12.25
    #   -> D = 0.5 * 2.25 + 0.25 * 0.25 + 0.25 * 12.25 = 4.25.
    np.testing.assert_allclose(action_spread(np.array([[[0.0]], [[1.0]], [[5.0]]]), [2, 1, 1]), [4.25])
    # [K, B] is read as one action dimension
    np.testing.assert_allclose(action_spread(np.array([[0.0, 3.0], [2.0, 3.0]])), [1.0, 0.0])


def test_select_queries():
    scores = np.array([0.1, 0.5, 0.3, 0.5, 0.0])
    np.testing.assert_array_equal(select_queries(scores, 2), [1, 3])  # ties: lower index first
    np.testing.assert_array_equal(select_queries(scores, 3), [1, 3, 2])
    np.testing.assert_array_equal(select_queries(scores, 99), [1, 3, 2, 0, 4])
    with pytest.raises(ValueError, match="positive"):
        select_queries(scores, 0)
    with pytest.raises(ValueError, match="NaN"):
        select_queries([0.1, np.nan], 1)


def test_validation_messages():
    with pytest.raises(ValueError, match=r"\[K graphs, B states, A actions\]"):
        kl_disagreement(np.zeros((2, 3)))
    with pytest.raises(ValueError, match="one weight per graph"):
        kl_disagreement(np.zeros((2, 1, 3)), weights=[1.0])
    with pytest.raises(ValueError, match="non-negative"):
        action_spread(np.zeros((2, 1, 1)), weights=[1.0, -1.0])


def test_committee_exact_and_sampled():
    rng = np.random.default_rng(0)
    graphs, weights = committee(Uniform(3), rng)
    np.testing.assert_array_equal(graphs, all_graphs(3))
    np.testing.assert_allclose(weights, np.full(8, 1 / 8))
    graphs, weights = committee(AllOnes(3), rng)  # zero-probability graphs are dropped
    np.testing.assert_array_equal(graphs, [[1, 1, 1]])
    np.testing.assert_allclose(weights, [1.0])
    nb = NaiveBayes([1.0, -1.0])
    graphs, weights = committee(nb, rng)
    np.testing.assert_allclose(weights, np.exp(nb.log_prob(all_graphs(2))))
    graphs, weights = committee(Uniform(14), rng, max_graphs=64)  # 2^14 > 64: sampled
    assert graphs.shape == (64, 14) and np.allclose(weights, 1 / 64)


def _model(n_vars: int, n_out: int, discrete: bool, seed: int = 0) -> GraphConditionalMLP:
    model = GraphConditionalMLP(n_vars, n_out, discrete=discrete, hidden=16, n_layers=3)
    seeded_init_(model, torch.Generator().manual_seed(seed))
    return model.eval()


@pytest.mark.parametrize("discrete", [True, False])
def test_disagreement_scores_match_a_loop_over_graphs(discrete):
    rng = np.random.default_rng(1)
    model = _model(3, 3 if discrete else 2, discrete)
    states = rng.normal(size=(10, 3)).astype(np.float32)
    graphs = all_graphs(3)
    with torch.no_grad():
        loop = np.stack([model(torch.as_tensor(states), torch.as_tensor(g, dtype=torch.float32)).numpy() for g in graphs])
    out = graph_outputs(model, states, graphs)  # one batched pass
    np.testing.assert_allclose(out, loop, rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(graph_outputs(model, states, graphs, max_rows=7), out, rtol=1e-5, atol=1e-6)
    score = kl_disagreement if discrete else action_spread
    expected = score(loop)
    np.testing.assert_allclose(disagreement_scores(model, states, graphs), expected, rtol=1e-5, atol=1e-7)
    np.testing.assert_allclose(disagreement_scores(model, states, graphs, batch_states=3), expected, rtol=1e-5, atol=1e-7)
    idx = most_disputed(model, states, 4, Uniform(3), rng)
    np.testing.assert_array_equal(idx, select_queries(expected, 4))
