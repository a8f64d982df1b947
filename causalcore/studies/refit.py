"""A fresh behavioural cloning on the graph a search chose (after the search; issue 16, item 1).

The graph-conditional network of eq. 4.1 serves every graph at once so that a
search can try graphs cheaply, but one network for 2^N graphs is a weaker
imitator of any one of them than BC on that graph's inputs (on Hopper, acting
with the true graph it scored below BC on the original state). Once a search
has answered, the answer's own policy is refitted: the one BC loop
(``causalcore.imitation.bc.train_bc``) on the columns of the confounded
demonstrations that graph keeps, and it acts on those columns alone. With the
true graph the refit *is* BC on the causes alone (BC original, draw for draw,
and the same floats when it acts: Hopper's returns change by hundreds under
float-rounding differences in the actions, so "the same" has to be exact);
with the all-ones graph it is BC confounded.

The study keeps both numbers: ``interventions`` rows hold the shared
network's reward (the curves over the budget), ``refits`` rows the refit's
reward for each seed's final graph, evaluated on the same episodes
(``causalcore.studies.final_answers`` sets them side by side). This module
knows no method of the study: the task that refits (``tasks.refits``) is keyed
by the code it trains with, not by the method registry.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, replace

import numpy as np

from causalcore.data.demonstrations import Demonstrations
from causalcore.data.variables import columns
from causalcore.imitation.bc import BCConfig, train_bc
from causalcore.imitation.graph_conditional import GraphConditionalMLP, GraphPolicy
from causalcore.imitation.serialize import load_policy
from causalcore.search.graphs import ActFor, as_graphs, from_bits, to_bits


def graph_columns(states: np.ndarray, graph: np.ndarray) -> np.ndarray:
    """[n, N] states -> [n, k] the columns ``graph`` keeps, float32 in C order (as BC on those columns alone
    reads them: the same kernels, the same floats); the empty graph keeps one constant column of zeros."""
    keep = np.flatnonzero(graph)
    if not len(keep):
        return np.zeros((len(states), 1), dtype=np.float32)
    return columns(np.asarray(states, dtype=np.float32), keep)


@dataclass(frozen=True)
class Refit:
    """Plain BC on the columns ``graph`` keeps; ``model`` reads those columns alone (``graph_columns``)."""

    model: GraphConditionalMLP
    graph: np.ndarray  # [N] int8
    train_loss: float

    def act(self, obs: np.ndarray) -> np.ndarray:
        """The batched act function on full (confounded) observations [B, N]."""
        return GraphPolicy(self.model)(graph_columns(obs, self.graph))


def refit_on_graph(
    states: np.ndarray, actions: np.ndarray, graph: np.ndarray, *, discrete: bool, n_actions: int, bc: BCConfig, seed: int,
    episodes: np.ndarray | None = None,
) -> Refit:
    """Plain BC (``bc``, graphs all-ones, ``seed``) on the columns of ``states`` [n, N] that ``graph`` [N] keeps.

    The columns alone, not all N masked: with the true graph of a confounded state (the original
    variables first) the refit is BC original, draw for draw, and acts as it does; with all ones
    it is BC confounded. ``episodes``: each sample's episode, for early stopping's split (``train_bc``).
    """
    g = np.asarray(graph)
    if g.shape != (states.shape[1],) or not np.isin(g, (0, 1)).all():
        raise ValueError(f"a graph over {states.shape[1]} variables is {states.shape[1]} bits in {{0, 1}}, got {g!r}")
    result = train_bc(graph_columns(states, g), actions, discrete=discrete, n_actions=n_actions, config=replace(bc, graphs="all-ones"), seed=seed,
                      episodes=episodes)
    return Refit(model=result.model, graph=g.astype(np.int8), train_loss=result.train_loss)


def refit_demos(demos: Demonstrations, graph: np.ndarray, *, n_actions: int, bc: BCConfig, seed: int) -> Refit:
    """:func:`refit_on_graph` on a seed's confounded demonstrations."""
    return refit_on_graph(demos.states("confounded"), demos.action, graph, discrete=demos.discrete, n_actions=n_actions, bc=bc, seed=seed,
                          episodes=demos.episode)


def refit_candidates(demos: Demonstrations, graphs, *, n_actions: int, bc: BCConfig, seed: int) -> dict[str, Refit]:
    """:func:`refit_demos` on each candidate graph (``graphs`` [M, N]), keyed by bit string: for a search whose
    pi_G is a BC refitted on G (``refits_act_for``), where the candidates are few (a ``SuspectSubsets`` space)."""
    return {to_bits(g): refit_demos(demos, g, n_actions=n_actions, bc=bc, seed=seed) for g in as_graphs(graphs, demos.states("confounded").shape[1])}


def load_refits(paths: Mapping[str, str]) -> dict[str, Refit]:
    """Refits saved by the study (``save_policy`` beside each ``refits`` row), by graph bit string: ``paths`` maps
    each graph to its ``.pt``. ``train_loss`` is NaN here: the file holds the network, its row the loss."""
    return {bits: Refit(model=load_policy(path), graph=from_bits(bits), train_loss=float("nan")) for bits, path in paths.items()}


def refits_act_for(refits: Mapping[str, Refit]) -> ActFor:
    """pi_G acting as the refit of G (``policy_execution_rows``' ``act_for``); a graph without a refit is an error
    that names it (the search left its candidates)."""

    def act_for(graph: np.ndarray) -> Callable[[np.ndarray], np.ndarray]:
        bits = to_bits(graph)
        if bits not in refits:
            raise ValueError(f"no refit for graph {bits}; refitted: {', '.join(sorted(refits))}")
        return refits[bits].act

    return act_for
