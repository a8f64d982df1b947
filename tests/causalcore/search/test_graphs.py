"""Graphs as masks, exact enumeration, and the shared interface of graph distributions."""

from __future__ import annotations

import math

import numpy as np
import pytest

from causalcore.search.graphs import (
    MAX_ENUMERATE_VARS,
    AllOnes,
    Categorical,
    GraphDistribution,
    NaiveBayes,
    PointMass,
    Uniform,
    all_graphs,
    as_graph,
    as_graphs,
    from_bits,
    graph_index,
    hamming,
    to_bits,
)


def binomial_ok(count: int, n: int, p: float, z: float = 5.0) -> bool:
    """|count - n p| within z binomial standard deviations."""
    return abs(count - n * p) <= z * math.sqrt(n * p * (1 - p)) + 1e-9


def test_bit_string_round_trip():
    assert to_bits([1, 1, 0]) == "110"
    np.testing.assert_array_equal(from_bits("110"), [1, 1, 0])
    assert from_bits("110").dtype == np.int8
    for g in all_graphs(5):
        np.testing.assert_array_equal(from_bits(to_bits(g)), g)
    for bits in ("0", "1", "0101", "11111111111111"):
        assert to_bits(from_bits(bits)) == bits


@pytest.mark.parametrize("bad", ["", "12", "1 0", "abc"])
def test_from_bits_rejects_non_binary(bad):
    with pytest.raises(ValueError, match="'0' and '1'"):
        from_bits(bad)


def test_as_graph_validates():
    with pytest.raises(ValueError, match="only 0"):
        as_graph([0, 2, 1])
    with pytest.raises(ValueError, match="1-D"):
        as_graph([[0, 1]])
    with pytest.raises(ValueError, match="over 3 variables"):
        as_graph("11", n_vars=3)


def test_as_graphs_accepts_bit_strings():
    np.testing.assert_array_equal(as_graphs(["10", "01"]), [[1, 0], [0, 1]])
    np.testing.assert_array_equal(as_graphs("110"), [[1, 1, 0]])
    assert as_graphs([1, 0, 1]).shape == (1, 3)


def test_hamming():
    assert hamming("110", "011") == 2
    assert hamming([1, 0, 1], [1, 0, 1]) == 0
    assert hamming(np.ones(14, dtype=np.int8), from_bits("11111111111000")) == 3
    with pytest.raises(ValueError, match="different numbers"):
        hamming("11", "110")


def test_all_graphs_is_binary_counting():
    g = all_graphs(3)
    assert g.shape == (8, 3) and g.dtype == np.int8
    assert [to_bits(row) for row in g] == ["000", "001", "010", "011", "100", "101", "110", "111"]
    g10 = all_graphs(10)
    assert len(np.unique(g10, axis=0)) == 1024
    np.testing.assert_array_equal(graph_index(g10), np.arange(1024))
    assert graph_index(from_bits("110")) == 6


def test_all_graphs_refuses_large_n():
    with pytest.raises(ValueError, match=f"at most N = {MAX_ENUMERATE_VARS}"):
        all_graphs(MAX_ENUMERATE_VARS + 1)
    with pytest.raises(ValueError, match="positive"):
        all_graphs(0)


def test_every_distribution_shares_the_interface():
    rng = np.random.default_rng(0)
    dists = [Uniform(4), AllOnes(4), PointMass("0110"), NaiveBayes([1.0, -1.0, 0.5, 0.0]), Categorical(np.zeros(16))]
    for dist in dists:
        assert isinstance(dist, GraphDistribution)
        s = dist.sample(7, rng)
        assert s.shape == (7, 4) and s.dtype == np.int8 and np.isin(s, (0, 1)).all()
        assert dist.mode().shape == (4,) and dist.mode().dtype == np.int8
        lp = dist.log_prob(all_graphs(4))
        assert lp.shape == (16,)
        np.testing.assert_allclose(np.exp(lp).sum(), 1.0, atol=1e-12)  # normalized over all graphs
        assert dist.marginals().shape == (4,)
        assert dist.sample(0, rng).shape == (0, 4)


def test_sampling_uses_only_the_given_rng():
    nb = NaiveBayes([0.3, -0.2, 1.0], temperature=0.7)
    a = nb.sample(50, np.random.default_rng(123))
    np.random.seed(999)  # the global RNG must not matter
    b = nb.sample(50, np.random.default_rng(123))
    np.testing.assert_array_equal(a, b)


def test_uniform_and_all_ones():
    rng = np.random.default_rng(1)
    u = Uniform(3)
    s = u.sample(20_000, rng)
    for i in range(3):
        assert binomial_ok(int(s[:, i].sum()), 20_000, 0.5)
    np.testing.assert_allclose(u.log_prob([[1, 0, 1], [0, 0, 0]]), [-3 * math.log(2)] * 2)
    ones = AllOnes(3)
    assert (ones.sample(5, rng) == 1).all()
    np.testing.assert_array_equal(ones.log_prob([[1, 1, 1], [1, 0, 1]]), [0.0, -np.inf])
    assert to_bits(ones.mode()) == "111"


def test_naive_bayes_probabilities_by_hand():
    # w = [1, -2], T = 0.5: unnormalized exp(<w, G> / T) = exp(0), exp(-4), exp(2), exp(-2)
    # for G = 00, 01, 10, 11; Z is their sum.
    nb = NaiveBayes([1.0, -2.0], temperature=0.5)
    unnorm = np.array([math.exp(0), math.exp(-4), math.exp(2), math.exp(-2)])
    np.testing.assert_allclose(np.exp(nb.log_prob(all_graphs(2))), unnorm / unnorm.sum(), rtol=1e-12)
    # marginals sigmoid(w / T) = sigmoid([2, -4])
    np.testing.assert_allclose(nb.marginals(), [1 / (1 + math.exp(-2)), 1 / (1 + math.exp(4))], rtol=1e-12)
    assert to_bits(nb.mode()) == "10"


def test_naive_bayes_mode_and_sampling_frequencies():
    w = np.array([2.0, -1.0, 0.3, -0.3, 0.0])
    nb = NaiveBayes(w, temperature=0.8)
    assert to_bits(nb.mode()) == "10100"  # G_i = 1 iff w_i > 0 (the tie w_i = 0 goes to 0)
    no_tie = NaiveBayes(w[:4], temperature=0.8)  # the mode is the argmax of the exact table
    np.testing.assert_array_equal(no_tie.mode(), Categorical.from_distribution(no_tie).mode())
    n = 40_000
    s = nb.sample(n, np.random.default_rng(7))
    p = 1 / (1 + np.exp(-w / 0.8))  # sigmoid(w / T)
    for i in range(len(w)):
        assert binomial_ok(int(s[:, i].sum()), n, p[i]), (i, s[:, i].mean(), p[i])
    # independence: the joint frequency of (G_0, G_1) = (1, 1) is the product of the marginals
    assert binomial_ok(int((s[:, 0] & s[:, 1]).sum()), n, p[0] * p[1])


def test_naive_bayes_from_marginals_and_validation():
    nb = NaiveBayes.from_marginals([0.9, 0.2], temperature=2.0)
    np.testing.assert_allclose(nb.marginals(), [0.9, 0.2])
    np.testing.assert_allclose(nb.w, 2.0 * np.log([9.0, 0.25]))
    with pytest.raises(ValueError, match="temperature"):
        NaiveBayes([1.0], temperature=0.0)
    with pytest.raises(ValueError, match="finite"):
        NaiveBayes([np.nan])
    # the entropy of independent Bernoullis: sum of binary entropies
    p = nb.marginals()
    np.testing.assert_allclose(nb.entropy(), float(-(p * np.log(p) + (1 - p) * np.log(1 - p)).sum()))


def test_categorical_over_all_graphs():
    probs = np.zeros(8)
    probs[[6, 7, 1]] = [0.6, 0.3, 0.1]  # "110", "111", "001"
    cat = Categorical.from_probs(probs)
    assert to_bits(cat.mode()) == "110"
    np.testing.assert_allclose(np.exp(cat.log_prob([[1, 1, 0], [0, 0, 0]])), [0.6, 0.0])
    # marginals by hand: P(G_0)=P(G_1)=0.6+0.3, P(G_2)=0.3+0.1
    np.testing.assert_allclose(cat.marginals(), [0.9, 0.9, 0.4])
    n = 30_000
    s = cat.sample(n, np.random.default_rng(3))
    counts = np.bincount(graph_index(s), minlength=8)
    for i, p in enumerate(probs):
        assert binomial_ok(int(counts[i]), n, p), (i, counts[i], p)
    with pytest.raises(ValueError, match="2\\^N"):
        Categorical(np.zeros(6))
    with pytest.raises(ValueError, match="at most N"):
        Categorical(np.zeros(2 ** (MAX_ENUMERATE_VARS + 1)))


def test_categorical_matches_naive_bayes_table():
    nb = NaiveBayes([0.5, -1.5, 2.0])
    cat = Categorical.from_distribution(nb)
    g = all_graphs(3)
    np.testing.assert_allclose(cat.log_prob(g), nb.log_prob(g), atol=1e-12)
    np.testing.assert_allclose(cat.marginals(), nb.marginals(), atol=1e-12)
