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
reward for each seed's final graph, evaluated on the same episodes.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, replace

import numpy as np
import pandas as pd

from causalcore.data.demonstrations import Demonstrations
from causalcore.data.variables import columns
from causalcore.imitation.bc import BCConfig, train_bc
from causalcore.imitation.graph_conditional import GraphConditionalMLP, GraphPolicy
from causalcore.imitation.serialize import load_policy
from causalcore.search.graphs import as_graphs, from_bits, to_bits
from causalcore.search.policy_execution import ActFor
from causalcore.studies.methods import BY_NAME
from causalcore.studies.statistics import standard_error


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


def final_rows(rows: pd.DataFrame) -> pd.DataFrame:
    """Each (method, prior, seed, n_demos) series' final row (its largest budget).

    A method spends episodes or queries, never both in one series (policy execution's queries are 0,
    expert query's exploration episodes fixed), so the last row in (n_episodes, n_queries) order is the final one.
    """
    last = rows.sort_values(["n_episodes", "n_queries"], kind="stable").groupby(["method", "prior", "seed", "n_demos"]).tail(1)
    return last.reset_index(drop=True)


def final_answers(rows: pd.DataFrame) -> pd.DataFrame:
    """:func:`final_rows` of the methods that answer with a graph."""
    graph_methods = [name for name, m in BY_NAME.items() if m.answers_graph]
    return final_rows(rows[rows.method.isin(graph_methods) & (rows.graph != "")])


def refit_summary(rows: pd.DataFrame, refits: pd.DataFrame) -> pd.DataFrame:
    """Per (method, prior): the shared network's and the refit's reward over seeds at the final answers.

    ``rows``: the interventions table; ``refits``: the refits table (a row per seed and graph).
    Columns method, prior, n_seeds, reward_mean, reward_se (shared network), refit_mean, refit_se.
    A final answer without its refit row makes the refit missing (NaN), never zero. Methods that act with refits
    (``needs_refits``) are left out: their rows' reward is the refit's already, no shared network's to set beside it.
    """
    columns = ["method", "prior", "n_seeds", "reward_mean", "reward_se", "refit_mean", "refit_se"]
    keyed = refits[["seed", "n_demos", "graph", "reward"]].drop_duplicates(["seed", "n_demos", "graph"], keep="last")
    shared = final_answers(rows)
    shared = shared[~shared.method.isin([name for name, m in BY_NAME.items() if m.needs_refits])]
    joined = shared.merge(keyed.rename(columns={"reward": "refit"}), on=["seed", "n_demos", "graph"], how="left")
    out = []
    for (method, prior), part in joined.groupby(["method", "prior"]):
        whole = bool(part.refit.notna().all())
        out.append(dict(
            method=method, prior=prior, n_seeds=int(part.seed.nunique()),
            reward_mean=float(part.reward.mean()), reward_se=standard_error(part.reward),
            refit_mean=float(part.refit.mean()) if whole else float("nan"),
            refit_se=standard_error(part.refit) if whole else float("nan"),
        ))
    return pd.DataFrame(out, columns=columns)
