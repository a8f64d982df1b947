"""Expert query's "main-effects" answer: the mode of the log loss's linear model over the candidates, by hand."""

from __future__ import annotations

import numpy as np
import pytest

from causalcore.search.expert_query import ExpertQueryConfig, main_effects_graph
from causalcore.search.graphs import all_graphs, from_bits, to_bits
from causalcore.search.suspects import SuspectSubsets


def scored(table: dict[str, float]) -> tuple[np.ndarray, np.ndarray]:
    graphs = np.stack([from_bits(b) for b in table])
    return graphs, np.array(list(table.values()))


def test_main_effects_by_hand():
    # log2 L: 000 3, 001 2, 010 4, 011 -2, 100 1, 101 0, 110 2, 111 1. Means kept / dropped: variable 0, 1 / 1.75;
    # variable 1, 1.25 / 1.5; variable 2, 0.25 / 2.5: every variable kept, where the argmin is "011".
    graphs, losses = scored({"000": 8, "001": 4, "010": 16, "011": 0.25, "100": 2, "101": 1, "110": 4, "111": 2})
    assert to_bits(graphs[main_effects_graph(losses, graphs)]) == "111"
    assert to_bits(graphs[int(np.argmin(losses))]) == "011"
    # The order of the candidates does not matter (all_graphs' own order here).
    order = [to_bits(g) for g in all_graphs(3)]
    reordered = np.stack([from_bits(b) for b in order])
    assert to_bits(reordered[main_effects_graph(np.array([dict(zip(map(to_bits, graphs), losses, strict=True))[b] for b in order]), reordered)]) == "111"


def test_main_effects_over_the_subsets_of_suspects():
    # Variables 0 and 2 are kept by every candidate; variable 1: log-mean (0 + log 3) / 2 kept against (log 4 + log 8) / 2
    # dropped, so kept; variable 3: (log 8 + log 3) / 2 kept against (log 4 + 0) / 2, so dropped.
    space = SuspectSubsets(4, (1, 3))
    losses = np.array([{"1010": 4.0, "1011": 8.0, "1110": 1.0, "1111": 3.0}[b] for b in space.bit_strings()])
    assert space.bit_strings()[main_effects_graph(losses, space.graphs())] == "1110"


def test_main_effects_needs_its_graph_among_the_candidates():
    graphs, losses = scored({"100": 1.0, "011": 1.0})  # ties drop every variable: "000", not a candidate
    with pytest.raises(ValueError, match="not among the candidates"):
        main_effects_graph(losses, graphs)
    with pytest.raises(ValueError, match="one loss per candidate"):
        main_effects_graph(losses[:1], graphs)
    assert ExpertQueryConfig(answer="main-effects").answer == "main-effects"
