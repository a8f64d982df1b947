"""A search over few candidate graphs that answers with the simplest graph the evidence cannot tell from the best.

Over named suspects (``causalcore.search.suspects``: 8 graphs for Hopper's three previous-action
variables) Algorithm 3's linear model ranks graphs by the sign of each bit's estimated effect. On
Hopper that answer wanders (issue 16): the refits of several graphs act within a few percent of
one another, so the signs are noise, and the linear model also misfits returns in which two
suspects interact. Two levers for that case, both usable only when the candidates are few enough
to play each one several times:

- :class:`CyclicDesign` (``sampler="cyclic"``): play every candidate once per cycle, in a fresh
  random order each cycle, so every graph is measured about ``budget / 2^N`` times.
- :func:`simplest_within_one_se` (``answer="simplest"``): the one-standard-error rule of model
  selection (Hastie, Tibshirani and Friedman, *The Elements of Statistical Learning*, 7.10): take
  the graph with the best mean score, then answer with the graph that keeps the fewest variables
  among those whose mean lies within one standard error of that best mean, or within a margin of
  practical equivalence (``SIMPLEST_MARGIN`` of the spread between the best and the worst graph's
  means), whichever is wider. A suspect stays in the answer only if keeping it pays, measurably
  and by more than a trifle: two Hopper refits whose episodes barely vary can differ by ten
  standard errors and half a percent of return.
"""

from __future__ import annotations

import numpy as np

from causalcore.search.graphs import all_graphs, as_graphs, to_bits

SIMPLEST_MARGIN = 0.05  # of the spread of the graphs' mean scores: closer than that, two graphs are practically equal
CYCLIC_MAX_GRAPHS = 64  # 2^6: more candidates than that cannot each be played several times in a study's episodes


class CyclicDesign:
    """Draws every graph over ``n_vars`` variables once per cycle, each cycle in a new random order."""

    def __init__(self, n_vars: int, rng: np.random.Generator):
        if 2**n_vars > CYCLIC_MAX_GRAPHS:
            raise ValueError(f"the cyclic sampler plays every one of the 2^{n_vars} graphs in turn; it takes at most "
                             f"{CYCLIC_MAX_GRAPHS} graphs (name fewer suspects)")
        self.graphs = all_graphs(n_vars)  # [2^N, N]
        self.rng = rng
        self.queue: list[np.ndarray] = []

    def draw(self, n: int) -> np.ndarray:
        """The next ``n`` graphs of the design [n, N]."""
        out = []
        for _ in range(n):
            if not self.queue:
                self.queue = list(self.graphs[self.rng.permutation(len(self.graphs))])
            out.append(self.queue.pop(0))
        return np.stack(out).astype(np.int8)


def simplest_within_one_se(graphs, scores, margin: float = SIMPLEST_MARGIN) -> np.ndarray | None:
    """The one-standard-error answer over evaluated graphs [M, N] and their scores [M] (larger is better).

    Each distinct graph's mean score; the best is the graph of highest mean. Its standard error is
    its own sample standard deviation over sqrt(count) when it was scored at least twice; scored
    once, it is the pooled within-graph standard deviation of the graphs scored twice or more (the
    standard error of a single score), infinite when there are none (then every graph is within reach). The reach is the larger of that standard error
    and ``margin`` times (best mean - worst mean). The answer is the graph with the fewest kept
    variables among those whose mean is at least the best mean minus the reach, the higher mean
    breaking ties. None when nothing was evaluated.
    """
    y = np.asarray(scores, dtype=np.float64).reshape(-1)  # [M]
    if len(y) == 0:
        return None
    g = as_graphs(graphs, np.asarray(graphs).shape[-1])  # [M, N]
    keys = [to_bits(row) for row in g]
    by_graph: dict[str, list[float]] = {}
    first: dict[str, np.ndarray] = {}
    for key, row, value in zip(keys, g, y, strict=True):
        by_graph.setdefault(key, []).append(float(value))
        first.setdefault(key, row)
    means = {k: float(np.mean(v)) for k, v in by_graph.items()}
    repeated = [v for v in by_graph.values() if len(v) >= 2]
    pooled_var = (sum(float(np.var(v, ddof=1)) * (len(v) - 1) for v in repeated) / sum(len(v) - 1 for v in repeated)
                  if repeated else np.inf)
    best = max(means, key=lambda k: means[k])
    n_best = len(by_graph[best])
    se = float(np.std(by_graph[best], ddof=1)) / np.sqrt(n_best) if n_best >= 2 else float(np.sqrt(pooled_var))
    reach = max(se, margin * (means[best] - min(means.values())))
    return first[sparsest_within(means, reach)].astype(np.int8).copy()


def sparsest_within(means: dict[str, float], reach: float) -> str:
    """Of graphs (bit strings) and their mean scores, the one keeping the fewest variables among those whose mean is at
    least the best mean minus ``reach``; the higher mean breaks ties."""
    top = max(means.values())
    within = [k for k in means if means[k] >= top - reach]
    return min(within, key=lambda k: (k.count("1"), -means[k]))
