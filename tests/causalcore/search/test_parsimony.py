"""The cyclic design and the one-standard-error answer, against values worked out by hand."""

import numpy as np
import pytest

from causalcore.search.graphs import to_bits
from causalcore.search.linear_model import linear_graph_search
from causalcore.search.parsimony import CyclicDesign, simplest_within_one_se


def test_the_answer_is_the_sparsest_graph_within_one_standard_error_of_the_best():
    # 11: mean 11, sd sqrt(2) over 2 -> s.e. 1, so the reach is 10; 01 (mean 10.3) is within, 00 (9.1) is not.
    graphs = [[1, 1], [1, 1], [0, 1], [0, 1], [0, 0], [0, 0]]
    scores = [10.0, 12.0, 10.5, 10.1, 9.0, 9.2]
    assert to_bits(simplest_within_one_se(graphs, scores)) == "01"
    # 00 at 10.2 is within reach too, and keeps fewer variables.
    assert to_bits(simplest_within_one_se(graphs, scores[:4] + [10.2, 10.2])) == "00"


def test_a_measurably_better_graph_is_kept():
    graphs = [[1, 1], [1, 1], [0, 0], [0, 0]]
    assert to_bits(simplest_within_one_se(graphs, [11.0, 11.2, 5.0, 5.2])) == "11"


def test_ties_in_size_go_to_the_higher_mean_and_an_unrepeated_best_uses_the_pooled_spread():
    # The best, 11 (one score, 11.5), takes the pooled sd of 01 and 10: both have variance 0.5, so s.e. sqrt(0.5) ~ 0.71
    # and the reach is 11.5 - 0.71 = 10.79: 01 (10.9) and 10 (11.4) are within and keep one variable each, 10 has the
    # higher mean; 00 (10.5) is not within.
    graphs = [[1, 1], [0, 1], [0, 1], [1, 0], [1, 0], [0, 0]]
    scores = [11.5, 10.4, 11.4, 10.9, 11.9, 10.5]
    assert to_bits(simplest_within_one_se(graphs, scores)) == "10"
    # Nothing repeated: no spread is known, every graph is within reach, the sparsest wins.
    assert to_bits(simplest_within_one_se([[1, 1], [0, 1]], [5.0, 1.0])) == "01"
    assert simplest_within_one_se(np.zeros((0, 2)), []) is None


def test_graphs_closer_than_the_margin_are_equal_however_many_standard_errors_apart():
    # 11 and 00 are 0.5 apart, five standard errors (0.1), but the means span 40, and 5% of that is 2.
    graphs = [[1, 1], [1, 1], [0, 0], [0, 0], [0, 1], [0, 1]]
    scores = [100.0, 100.2, 99.5, 99.7, 60.0, 60.2]
    assert to_bits(simplest_within_one_se(graphs, scores)) == "00"
    assert to_bits(simplest_within_one_se(graphs, scores, margin=0.0)) == "11"


def test_the_cyclic_design_plays_every_graph_once_per_cycle():
    design = CyclicDesign(3, np.random.default_rng(0))
    first, second = design.draw(8), design.draw(5)
    assert sorted(map(to_bits, first)) == [format(i, "03b") for i in range(8)]
    assert len(set(map(to_bits, second))) == 5
    assert to_bits(first[0]) != to_bits(second[0]) or list(map(to_bits, first[:5])) != list(map(to_bits, second))
    with pytest.raises(ValueError, match="at most 64 graphs"):
        CyclicDesign(7, np.random.default_rng(0))


def test_the_search_answers_by_the_rule_after_every_evaluation():
    # Returns: the empty graph and graph 10 tie at the top, 01 and 11 are far below.
    means = {"00": 100.0, "10": 100.0, "01": 60.0, "11": 50.0}
    rng_noise = np.random.default_rng(1)
    history = linear_graph_search(lambda gs: np.array([means[to_bits(g)] + rng_noise.normal(0, 2) for g in gs]), 2, 24,
                                  np.random.default_rng(0), sampler="cyclic", answer="simplest")
    counts = {b: sum(to_bits(g) == b for g in history.graphs) for b in means}
    assert counts == dict.fromkeys(means, 6)
    assert history.best_graphs[-1] == "00"
    for step in range(1, 25):  # each step's answer is the rule applied to the evaluations so far
        expected = simplest_within_one_se(history.graphs[:step], history.values[:step])
        assert history.best_graphs[step - 1] == to_bits(expected)
