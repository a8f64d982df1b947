"""Causal graphs over the state variables, and distributions over them (thesis section 4.2).

A causal graph G is a binary mask over the N state variables: ``G[i] == 1``
says variable X^i is a cause of the expert's action, ``0`` a nuisance. It is
an ``np.int8`` array of shape [N]; a batch of graphs is [K, N]. Its text form
is a bit string, first variable first: ``"110"`` = the first two variables are
causes (the ``graph`` column of the ``interventions/`` table).

Distributions over graphs share one small interface (:class:`GraphDistribution`):

- ``sample(n, rng) -> [n, N]`` int8 graphs (the RNG is always passed in);
- ``log_prob(graphs [K, N]) -> [K]`` natural-log probabilities;
- ``mode() -> [N]`` the most probable graph;
- ``marginals() -> [N]`` P(G_i = 1).

:class:`Uniform` is the training distribution of eq. 4.1; :class:`AllOnes` is
plain behavioural cloning (and the dropout baseline at test time);
:class:`NaiveBayes` is the p(G) ∝ exp(<w, G> / T) of Algorithms 2 and 3;
:class:`Categorical` is an arbitrary distribution over all 2^N graphs, for
small N (e.g. a learned q(G)).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Protocol, runtime_checkable

import numpy as np

MAX_ENUMERATE_VARS = 20  # 2^20 graphs x 20 bytes = 20 MiB; beyond that, sample instead.

# A policy per graph: graph [N] int8 -> pi_G's batched act function (the shared network's, or a refit's).
ActFor = Callable[[np.ndarray], Callable[[np.ndarray], np.ndarray]]


# --- a single graph -----------------------------------------------------------------


def as_graph(graph, n_vars: int | None = None) -> np.ndarray:
    """``graph`` (a sequence of 0/1, or a bit string) as an int8 [N] mask, validated."""
    if isinstance(graph, str):
        return from_bits(graph) if n_vars is None else _check_len(from_bits(graph), n_vars)
    g = np.asarray(graph)
    if g.ndim != 1:
        raise ValueError(f"a graph is a 1-D mask over the state variables, got shape {g.shape}")
    if not np.isin(g, (0, 1)).all():
        raise ValueError(f"a graph holds only 0 (nuisance) and 1 (cause), got {g.tolist()}")
    g = g.astype(np.int8)
    return g if n_vars is None else _check_len(g, n_vars)


def as_graphs(graphs, n_vars: int | None = None) -> np.ndarray:
    """A batch of graphs as int8 [K, N] (one graph [N] becomes [1, N]; bit strings work), validated."""
    if isinstance(graphs, str):
        graphs = [graphs]
    if isinstance(graphs, (list, tuple)) and graphs and all(isinstance(b, str) for b in graphs):
        graphs = [from_bits(b) for b in graphs]
    g = np.asarray(graphs)
    if g.ndim == 1:
        g = g[None, :]
    if g.ndim != 2:
        raise ValueError(f"a batch of graphs has shape [K, N], got {g.shape}")
    if not np.isin(g, (0, 1)).all():
        raise ValueError("graphs hold only 0 (nuisance) and 1 (cause)")
    if n_vars is not None and g.shape[1] != n_vars:
        raise ValueError(f"expected graphs over {n_vars} variables, got {g.shape[1]}")
    return g.astype(np.int8)


def _check_len(g: np.ndarray, n_vars: int) -> np.ndarray:
    if len(g) != n_vars:
        raise ValueError(f"expected a graph over {n_vars} variables, got {len(g)}")
    return g


def to_bits(graph) -> str:
    """The bit string of a graph, first variable first: [1, 1, 0] -> "110"."""
    return "".join("1" if b else "0" for b in as_graph(graph))


def from_bits(bits: str) -> np.ndarray:
    """A bit string as an int8 mask: "110" -> [1, 1, 0] (the first two variables are causes)."""
    if not bits or set(bits) - {"0", "1"}:
        raise ValueError(f"a graph's bit string is made of '0' and '1' only, got {bits!r}")
    return (np.frombuffer(bits.encode(), dtype=np.uint8) - ord("0")).astype(np.int8)


def hamming(a, b) -> int:
    """The number of variables on which two graphs disagree (e.g. to the true graph)."""
    a, b = as_graph(a), as_graph(b)
    if a.shape != b.shape:
        raise ValueError(f"graphs over different numbers of variables: {len(a)} and {len(b)}")
    return int(np.sum(a != b))


# --- exact enumeration --------------------------------------------------------------


def _check_enumerable(n_vars: int) -> None:
    if n_vars <= 0:
        raise ValueError(f"the number of state variables must be positive, got {n_vars}")
    if n_vars > MAX_ENUMERATE_VARS:
        raise ValueError(
            f"refusing to enumerate all 2^{n_vars} graphs (at most N = {MAX_ENUMERATE_VARS}); "
            "sample graphs instead (e.g. the linear model of Algorithm 2)"
        )


def all_graphs(n_vars: int) -> np.ndarray:
    """Every graph over ``n_vars`` variables: int8 [2^N, N].

    Row ``i`` is ``i`` written in binary, first variable = most significant bit,
    so ``to_bits(all_graphs(n)[i]) == format(i, f"0{n}b")`` and
    ``graph_index`` inverts it. Refuses N > ``MAX_ENUMERATE_VARS``.
    """
    _check_enumerable(n_vars)
    idx = np.arange(2**n_vars, dtype=np.int64)[:, None]  # [2^N, 1]
    shifts = np.arange(n_vars - 1, -1, -1, dtype=np.int64)[None, :]  # [1, N]
    return ((idx >> shifts) & 1).astype(np.int8)  # [2^N, N]


def graph_index(graphs) -> np.ndarray:
    """The row of each graph in ``all_graphs(N)``: [K, N] -> [K] int64 (a [N] graph -> scalar)."""
    single = np.asarray(graphs).ndim == 1
    g = as_graphs(graphs).astype(np.int64)  # [K, N]
    n = g.shape[1]
    weights = 1 << np.arange(n - 1, -1, -1, dtype=np.int64)  # [N]
    idx = g @ weights  # [K]
    return idx[0] if single else idx


# --- distributions ------------------------------------------------------------------


@runtime_checkable
class GraphDistribution(Protocol):
    """What every distribution over graphs offers."""

    n_vars: int

    def sample(self, n: int, rng: np.random.Generator) -> np.ndarray:
        """``n`` graphs drawn independently: int8 [n, N]."""
        ...

    def log_prob(self, graphs) -> np.ndarray:
        """log p(G) for each graph: [K, N] -> [K]."""
        ...

    def mode(self) -> np.ndarray:
        """The most probable graph: int8 [N]."""
        ...

    def marginals(self) -> np.ndarray:
        """P(G_i = 1) for every variable: [N]."""
        ...


def _check_n(n: int) -> None:
    if n < 0:
        raise ValueError(f"the number of graphs to sample must be non-negative, got {n}")


def _log_sigmoid(z: np.ndarray) -> np.ndarray:
    return -np.logaddexp(0.0, -z)


class Uniform:
    """Every graph equally likely: each G_i ~ Bernoulli(1/2) (the training distribution of eq. 4.1).

    Its mode is not unique; ``mode()`` returns the all-ones graph (plain BC).
    """

    def __init__(self, n_vars: int):
        if n_vars <= 0:
            raise ValueError(f"the number of state variables must be positive, got {n_vars}")
        self.n_vars = n_vars

    def sample(self, n: int, rng: np.random.Generator) -> np.ndarray:
        _check_n(n)
        return rng.integers(0, 2, size=(n, self.n_vars), dtype=np.int8)

    def log_prob(self, graphs) -> np.ndarray:
        g = as_graphs(graphs, self.n_vars)
        return np.full(len(g), -self.n_vars * np.log(2.0))

    def mode(self) -> np.ndarray:
        return np.ones(self.n_vars, dtype=np.int8)

    def marginals(self) -> np.ndarray:
        return np.full(self.n_vars, 0.5)

    def __repr__(self) -> str:
        return f"Uniform(n_vars={self.n_vars})"


class PointMass:
    """All probability on one graph."""

    def __init__(self, graph):
        self.graph = as_graph(graph)
        self.n_vars = len(self.graph)

    def sample(self, n: int, rng: np.random.Generator) -> np.ndarray:
        _check_n(n)
        return np.tile(self.graph, (n, 1))

    def log_prob(self, graphs) -> np.ndarray:
        g = as_graphs(graphs, self.n_vars)
        return np.where((g == self.graph).all(axis=1), 0.0, -np.inf)

    def mode(self) -> np.ndarray:
        return self.graph.copy()

    def marginals(self) -> np.ndarray:
        return self.graph.astype(np.float64)

    def __repr__(self) -> str:
        return f"PointMass({to_bits(self.graph)!r})"


class AllOnes(PointMass):
    """Every variable a cause: plain behavioural cloning, and the dropout baseline's test graph."""

    def __init__(self, n_vars: int):
        if n_vars <= 0:
            raise ValueError(f"the number of state variables must be positive, got {n_vars}")
        super().__init__(np.ones(n_vars, dtype=np.int8))

    def __repr__(self) -> str:
        return f"AllOnes(n_vars={self.n_vars})"


class NaiveBayes:
    """p(G) ∝ exp(<w, G> / T): independent Bernoullis with logits w / T (Algorithms 2 and 3).

    Normalizing over the 2^N graphs factorizes, p(G) = prod_i sigmoid(z_i)^G_i
    sigmoid(-z_i)^(1 - G_i) with z = w / T. The mode sets G_i = 1 iff w_i > 0
    (w_i = 0 is a tie, broken towards 0). ``w`` is a score: larger w_i makes
    variable i more likely to be a cause.
    """

    def __init__(self, w, temperature: float = 1.0):
        w = np.asarray(w, dtype=np.float64)
        if w.ndim != 1 or len(w) == 0:
            raise ValueError(f"w holds one weight per state variable, got shape {w.shape}")
        if not np.isfinite(w).all():
            raise ValueError(f"w must be finite, got {w.tolist()}")
        if not (temperature > 0 and np.isfinite(temperature)):
            raise ValueError(f"the temperature must be positive and finite, got {temperature}")
        self.w = w
        self.temperature = float(temperature)
        self.n_vars = len(w)

    @property
    def logits(self) -> np.ndarray:
        """w / T: [N]."""
        return self.w / self.temperature

    def marginals(self) -> np.ndarray:
        """sigmoid(w / T): [N]."""
        return np.exp(_log_sigmoid(self.logits))

    def sample(self, n: int, rng: np.random.Generator) -> np.ndarray:
        _check_n(n)
        u = rng.random((n, self.n_vars))  # [n, N]
        return (u < self.marginals()).astype(np.int8)

    def log_prob(self, graphs) -> np.ndarray:
        g = as_graphs(graphs, self.n_vars).astype(np.float64)  # [K, N]
        z = self.logits  # [N]
        return g @ _log_sigmoid(z) + (1.0 - g) @ _log_sigmoid(-z)  # [K]

    def mode(self) -> np.ndarray:
        return (self.w > 0).astype(np.int8)

    def entropy(self) -> float:
        p = self.marginals()
        z = self.logits
        return float(-np.sum(p * _log_sigmoid(z) + (1 - p) * _log_sigmoid(-z)))

    @classmethod
    def from_marginals(cls, p, temperature: float = 1.0) -> NaiveBayes:
        """The naive-Bayes distribution with P(G_i = 1) = p_i: w = T * logit(p)."""
        p = np.clip(np.asarray(p, dtype=np.float64), 1e-12, 1 - 1e-12)
        return cls(temperature * (np.log(p) - np.log1p(-p)), temperature)

    def __repr__(self) -> str:
        return f"NaiveBayes(w={np.round(self.w, 4).tolist()}, temperature={self.temperature})"


class Categorical:
    """Any distribution over all 2^N graphs, for small N: one logit per row of ``all_graphs(N)``."""

    def __init__(self, logits):
        logits = np.asarray(logits, dtype=np.float64)
        if logits.ndim != 1:
            raise ValueError(f"expected one logit per graph, got shape {logits.shape}")
        n_vars = int(round(np.log2(len(logits)))) if len(logits) else 0
        if n_vars <= 0 or 2**n_vars != len(logits):
            raise ValueError(f"expected 2^N logits (one per graph, N >= 1), got {len(logits)}")
        _check_enumerable(n_vars)
        if np.isnan(logits).any() or not np.isfinite(logits).any():
            raise ValueError("the logits must not be NaN and at least one must be finite")
        self.n_vars = n_vars
        top = np.max(logits)
        self._log_probs = logits - (top + np.log(np.sum(np.exp(logits - top))))  # [2^N], normalized

    @classmethod
    def from_probs(cls, probs) -> Categorical:
        probs = np.asarray(probs, dtype=np.float64)
        if (probs < 0).any() or probs.sum() <= 0:
            raise ValueError("probabilities must be non-negative with a positive sum")
        with np.errstate(divide="ignore"):
            return cls(np.log(probs))

    @classmethod
    def from_distribution(cls, dist: GraphDistribution) -> Categorical:
        """The exact table of another distribution (small N)."""
        return cls(dist.log_prob(all_graphs(dist.n_vars)))

    @property
    def probs(self) -> np.ndarray:
        """p(G) for every row of ``all_graphs(N)``: [2^N]."""
        return np.exp(self._log_probs)

    def sample(self, n: int, rng: np.random.Generator) -> np.ndarray:
        _check_n(n)
        idx = rng.choice(len(self._log_probs), size=n, p=self.probs)  # [n]
        return all_graphs(self.n_vars)[idx]

    def log_prob(self, graphs) -> np.ndarray:
        g = as_graphs(graphs, self.n_vars)
        return self._log_probs[graph_index(g)]

    def mode(self) -> np.ndarray:
        return all_graphs(self.n_vars)[int(np.argmax(self._log_probs))]

    def marginals(self) -> np.ndarray:
        return self.probs @ all_graphs(self.n_vars).astype(np.float64)  # [N]

    def __repr__(self) -> str:
        return f"Categorical(n_vars={self.n_vars}, mode={to_bits(self.mode())!r})"
