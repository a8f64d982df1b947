"""A search over named suspects: every variable is a cause but the suspects, whose 2^k subsets are the hypotheses.

The thesis searches all 2^N graphs. On Hopper (14 variables) the shared graph-conditional network
acts well only on graphs it was trained on among a few (issue 16; causalcore.studies.defaults), so
a search there must train on its own candidates and cannot cover all 2^14 of them. Naming the
suspects (in the confounded setting, the previous action that was added to the state) shrinks the
hypotheses to the subsets of the suspects, the other variables kept as causes.

:class:`SuspectSubsets` is the uniform distribution over those graphs (a ``GraphDistribution``:
pi_mix draws from it) and maps a search over the k suspect bits to whole graphs and back.
``parse_suspects`` reads the CLI's ``--suspect``: ``all`` (no suspects named: the thesis's search
over every graph), ``previous-action`` (the confounded setting's added variables) or variable indices.
"""

from __future__ import annotations

import numpy as np

from causalcore.search.graphs import all_graphs, as_graphs, to_bits

# 2^10 candidates: the network trains on each (BCConfig graphs="listed"), and every one is a hypothesis to tell apart.
MAX_SUSPECTS = 10
SUSPECT_CHOICES = ("all", "previous-action")
# The disc prior's q(G) (causalcore.search.discovery) is learned over every graph, not over a search space of suspects.
UNIFORM_PRIOR_ONLY = "named suspects are searched under the uniform prior; the learned q(G) (--prior disc) is over every graph"


class SuspectSubsets:
    """Uniform over the graphs that keep every variable but ``suspects`` (0-based indices), each suspect
    kept or dropped with probability 1/2. With every variable a suspect, it draws as ``Uniform``."""

    def __init__(self, n_vars: int, suspects):
        suspects = tuple(sorted({int(i) for i in suspects}))
        if not suspects:
            raise ValueError("name at least one suspect variable")
        if suspects[0] < 0 or suspects[-1] >= n_vars:
            raise ValueError(f"suspect variables must lie in 0..{n_vars - 1}, got {list(suspects)}")
        if len(suspects) > MAX_SUSPECTS:
            raise ValueError(f"at most {MAX_SUSPECTS} suspects (2^{MAX_SUSPECTS} candidate graphs), got {len(suspects)}; "
                             "to search every graph, use --suspect all")
        self.n_vars, self.suspects = n_vars, suspects
        self.k = len(suspects)

    def expand(self, sub) -> np.ndarray:
        """Graphs over the suspects [..., k] -> whole graphs [..., N], every other variable kept."""
        sub = np.asarray(sub, dtype=np.int8)
        if sub.shape[-1] != self.k:
            raise ValueError(f"expected graphs over the {self.k} suspects, got shape {sub.shape}")
        out = np.ones(sub.shape[:-1] + (self.n_vars,), dtype=np.int8)
        out[..., list(self.suspects)] = sub
        return out

    def graphs(self) -> np.ndarray:
        """Every candidate [2^k, N], in the order of the suspect bits counted in binary (first suspect slowest)."""
        return self.expand(all_graphs(self.k))

    def bit_strings(self) -> tuple[str, ...]:
        """The candidates as bit strings: BCConfig(graphs="listed", listed=...) trains the network on them alone."""
        return tuple(to_bits(g) for g in self.graphs())

    def contains(self, graphs) -> np.ndarray:
        """Whether each graph [K, N] is a candidate (keeps every variable that is not a suspect)."""
        g = as_graphs(graphs, self.n_vars)
        others = np.setdiff1d(np.arange(self.n_vars), self.suspects)
        return (g[:, others] == 1).all(axis=1)

    # --- GraphDistribution ---

    def sample(self, n: int, rng: np.random.Generator) -> np.ndarray:
        if n < 0:
            raise ValueError(f"the number of graphs to sample must be non-negative, got {n}")
        return self.expand(rng.integers(0, 2, size=(n, self.k), dtype=np.int8))

    def log_prob(self, graphs) -> np.ndarray:
        return np.where(self.contains(graphs), -self.k * np.log(2.0), -np.inf)

    def mode(self) -> np.ndarray:
        return np.ones(self.n_vars, dtype=np.int8)  # not unique: all ones, as Uniform's

    def marginals(self) -> np.ndarray:
        out = np.ones(self.n_vars)
        out[list(self.suspects)] = 0.5
        return out

    @property
    def label(self) -> str:
        """The ``suspects`` column of the interventions table: the indices, comma-separated."""
        return suspects_label(self.suspects)

    def __repr__(self) -> str:
        return f"SuspectSubsets(n_vars={self.n_vars}, suspects={list(self.suspects)})"


def suspects_label(suspects: tuple[int, ...] | None) -> str:
    """"" for a search over every graph, else the suspects' indices ("11,12,13")."""
    return "" if suspects is None else ",".join(str(i) for i in suspects)


def parse_suspects(text: str, n_vars: int, n_nuisance: int) -> tuple[int, ...] | None:
    """``--suspect``: None for "all", the last ``n_nuisance`` variables for "previous-action", else the
    comma-separated 0-based indices (checked against ``n_vars``)."""
    text = str(text).strip()
    if text == "all":
        return None
    if text == "previous-action":
        if not n_nuisance:
            raise ValueError("--suspect previous-action: this state holds no previous action")
        return tuple(range(n_vars - n_nuisance, n_vars))
    try:
        indices = tuple(sorted({int(part) for part in text.split(",") if part.strip()}))
    except ValueError:
        raise ValueError(f"--suspect must be {' or '.join(SUSPECT_CHOICES)} or comma-separated variable indices, got {text!r}") from None
    return SuspectSubsets(n_vars, indices).suspects  # checks range and count
