"""Targeted intervention by expert query (thesis section 4.3.1, Algorithms 1 and 2).

The expert labels the states the causal hypotheses dispute most
(``causalcore.search.disagreement``); the graphs are then scored by their
action loss on those labels (``causalcore.search.graph_losses``):

- :func:`expert_query_exact` (Algorithm 1): the argmin over all 2^N graphs;
  :func:`expert_query_exact_incremental` gives it after each batch of labels,
  optionally as the MAP graph under a prior log p(G) (:class:`GraphScores`).
- :func:`expert_query_linear` (Algorithm 2): the same loss, scored by the
  linear graph model with sampling (``causalcore.search.linear_model``) when
  2^N is too many to enumerate.

:class:`ExpertQueryConfig` says which states may be queried. The thesis takes the most
disputed of all states pi_mix visits; where pi_mix soon leaves the demonstrations (Hopper),
those are the states where every graph's policy is an extrapolation, and the loss then
ranks how tame a graph's extrapolation is, not whether its variables are the expert's causes.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, fields

import numpy as np

from causalcore.imitation.graph_conditional import GraphConditionalMLP
from causalcore.search.graph_losses import graph_losses, per_sample_graph_losses
from causalcore.search.graphs import (
    all_graphs,
    as_graph,
    as_graphs,
    to_bits,
)
from causalcore.search.linear_model import (
    DEFAULT_RIDGE,
    LOSS_TEMPERATURE,
    GaussianPrior,
    SearchHistory,
    linear_graph_search,
)

QUERY_ANSWERS = ("argmin", "densest", "main-effects")


@dataclass(frozen=True)
class ExpertQueryConfig:
    """Which states the expert is asked about (the defaults are the thesis's Algorithms 1 and 2).

    ``action_noise``: the probability that pi_mix executes a uniformly random action at a step instead of
    pi_G's (``disagreement.collect_pi_mix_states``), a soft intervention on the previous action.
    ``support_radius``: only states within this standardized distance of the demonstrations' original
    variables are candidates for a query (``causalcore.search.support``); None: every visited state.
    ``answer`` (Algorithm 1): "argmin", the thesis's; "densest", the graph with the most variables whose
    loss is within one standard error of the argmin's (:func:`densest_within_noise`); "main-effects", the
    mode of the linear model of the log loss over the candidates (:func:`main_effects_graph`).
    """

    action_noise: float = 0.0
    support_radius: float | None = None
    answer: str = "argmin"

    def __post_init__(self) -> None:
        if self.answer not in QUERY_ANSWERS:
            raise ValueError(f"ExpertQueryConfig.answer must be one of {', '.join(QUERY_ANSWERS)}, got {self.answer!r}")
        if not 0.0 <= self.action_noise <= 1.0:
            raise ValueError(f"ExpertQueryConfig.action_noise is a probability, got {self.action_noise!r}")
        if self.support_radius is not None and not (self.support_radius > 0 and np.isfinite(self.support_radius)):
            raise ValueError(f"ExpertQueryConfig.support_radius must be positive (or None), got {self.support_radius!r}")

    def to_dict(self) -> dict:
        return {f.name: getattr(self, f.name) for f in fields(self)}


# --- Algorithm 1: expert query, exact argmin ------------------------------------------


@dataclass(frozen=True)
class GraphScores:
    """The loss of every candidate graph on ``n_queries`` expert labels, and the best graph.

    Without a prior the best graph is the argmin of the mean loss (Algorithm 1).
    With ``log_prior`` (log p(G) per candidate, e.g. a learned q(G)) it is the
    MAP graph: the labels' log-likelihood is -n * ``nll_scale`` * L_n(G) up to a
    constant (``nll_scale`` = 1 for the cross-entropy of discrete actions), so
    the best graph minimizes n * nll_scale * L_n(G) - log p(G) (``energies``).
    """

    graphs: np.ndarray  # [K, N] int8
    losses: np.ndarray  # [K]
    n_queries: int
    log_prior: np.ndarray | None = None  # [K]
    nll_scale: float = 1.0
    chosen: int | None = None  # the answer's row where a rule other than the minimum chose it (answer "densest", "main-effects")

    @property
    def energies(self) -> np.ndarray:
        """What the best graph minimizes: the mean loss, or the negative log posterior (up to a constant)."""
        if self.log_prior is None:
            return self.losses
        return self.n_queries * self.nll_scale * self.losses - self.log_prior

    @property
    def best_index(self) -> int:
        if self.chosen is not None:
            return self.chosen
        return int(np.argmin(self.energies))  # ties: the first, i.e. the lowest row

    @property
    def best_graph(self) -> np.ndarray:
        return self.graphs[self.best_index]

    @property
    def best_bits(self) -> str:
        return to_bits(self.best_graph)

    @property
    def best_loss(self) -> float:
        return float(self.losses[self.best_index])

    def loss_of(self, graph) -> float:
        g = as_graph(graph, self.graphs.shape[1])  # [N]; a bit string works too
        match = np.flatnonzero((self.graphs == g).all(axis=1))
        if len(match) == 0:
            raise KeyError(f"graph {to_bits(graph)} is not among the candidates")
        return float(self.losses[match[0]])


def _candidates(graphs, n_vars: int) -> np.ndarray:
    return all_graphs(n_vars) if graphs is None else as_graphs(graphs, n_vars)


def _check_labels(model: GraphConditionalMLP, states, actions) -> tuple[np.ndarray, np.ndarray]:
    states = np.asarray(states, dtype=np.float32)
    actions = np.asarray(actions)
    if states.ndim != 2 or states.shape[1] != model.n_inputs:
        raise ValueError(f"expected query states of shape [Q, {model.n_inputs}], got {states.shape}")
    if len(states) == 0:
        raise ValueError("need at least one expert label to score graphs")
    if len(actions) != len(states):
        raise ValueError(f"got {len(actions)} expert actions for {len(states)} query states")
    return states, actions


def expert_query_exact(
    model: GraphConditionalMLP,
    states,
    expert_actions,
    *,
    graphs=None,
    max_rows: int = 1 << 18,
    label_noise: float = 0.0,
) -> GraphScores:
    """Algorithm 1's answer: argmin_G E_(S, A) in T l(pi_G(S), A) over all 2^N graphs.

    states [Q, N] (the queried, most disputed states), expert_actions [Q] int
    or [Q, k] float: the labels T. ``graphs`` restricts the candidates (default:
    ``all_graphs(N)``, which refuses N > 20). Scored with
    ``causalcore.search.graph_losses.graph_losses``: one batched pass, or one per chunk of graphs
    when K * Q exceeds ``max_rows``. Every label is one expert query.
    ``label_noise`` (discrete actions): score the labels' likelihood under
    eps-uniform label noise (``policy.action_loss``), robust to a few
    confidently wrong predictions.
    """
    states, actions = _check_labels(model, states, expert_actions)
    cand = _candidates(graphs, model.n_vars)  # [K, N]
    per_chunk = max(1, max_rows // len(states))
    losses = np.concatenate(
        [graph_losses(model, states, actions, cand[i : i + per_chunk], label_noise=label_noise) for i in range(0, len(cand), per_chunk)]
    )  # [K]
    return GraphScores(graphs=cand, losses=losses, n_queries=len(states))


def expert_query_exact_incremental(
    model: GraphConditionalMLP,
    states,
    expert_actions,
    batch_size: int | Sequence[int],
    *,
    graphs=None,
    max_rows: int = 1 << 18,
    log_prior=None,
    nll_scale: float = 1.0,
    label_noise: float = 0.0,
    answer: str = "argmin",
) -> list[GraphScores]:
    """Algorithm 1 as the queries come in: the argmin after each batch of labels.

    ``states`` / ``expert_actions`` are in the order they are queried (most
    disputed first, e.g. from ``disagreement.most_disputed``); since the m most
    disputed states are a prefix of that order, the scores after ``n`` labels
    are Algorithm 1 with a budget of ``n`` queries. ``batch_size`` is a batch
    size (checkpoints b, 2b, ..., and Q) or an increasing sequence of query
    counts. One forward pass for all graphs and labels, then prefix means.

    ``log_prior`` (log p(G) for each candidate, [K]) makes the answer the MAP
    graph under that prior (:class:`GraphScores`): disc-intervention's
    "maximum a posteriori instead of regression" for the exact search.
    ``nll_scale``: the negative log-likelihood of one label per unit of loss
    (1 for discrete actions; k / (2 sigma^2) for a Gaussian policy over k
    action dimensions, whose loss is the mean squared error). ``label_noise``:
    as in :func:`expert_query_exact`. ``answer="densest"`` (no prior): after each
    count, :func:`densest_within_noise` of that prefix of labels.
    """
    if answer not in QUERY_ANSWERS:
        raise ValueError(f"answer must be one of {', '.join(QUERY_ANSWERS)}, got {answer!r}")
    if answer != "argmin" and log_prior is not None:
        raise ValueError(f"with a prior the answer is the MAP graph; answer {answer!r} is for the uniform prior")
    states, actions = _check_labels(model, states, expert_actions)
    if not (nll_scale > 0 and np.isfinite(nll_scale)):
        raise ValueError(f"nll_scale must be positive and finite, got {nll_scale}")
    q = len(states)
    if isinstance(batch_size, int):
        if batch_size <= 0:
            raise ValueError(f"the batch size must be positive, got {batch_size}")
        counts = list(range(batch_size, q, batch_size)) + [q]
    else:
        counts = [int(c) for c in batch_size]
        if not counts or any(c <= 0 or c > q for c in counts) or sorted(set(counts)) != counts:
            raise ValueError(f"query counts must be increasing, within 1..{q}, got {counts}")
    cand = _candidates(graphs, model.n_vars)  # [K, N]
    if log_prior is not None:
        log_prior = np.asarray(log_prior, dtype=np.float64)
        if log_prior.shape != (len(cand),):
            raise ValueError(f"log_prior needs one entry per candidate graph ({len(cand)}), got shape {log_prior.shape}")
        if np.isnan(log_prior).any() or (log_prior == np.inf).any():
            raise ValueError("log_prior must be finite or -inf (graphs the prior rules out)")
    losses = per_sample_graph_losses(model, states, actions, cand, max_rows=max_rows, label_noise=label_noise)  # [K, Q]
    prefix = np.cumsum(losses.astype(np.float64), axis=1)  # [K, Q]
    return [
        GraphScores(graphs=cand, losses=prefix[:, c - 1] / c, n_queries=c, log_prior=log_prior, nll_scale=float(nll_scale),
                    chosen=_chosen(answer, losses[:, :c], prefix[:, c - 1] / c, cand))
        for c in counts
    ]


def _chosen(answer: str, per_sample_losses: np.ndarray, losses: np.ndarray, graphs: np.ndarray) -> int | None:
    """The row an answer rule picks (None: the argmin, GraphScores' own)."""
    if answer == "densest":
        return densest_within_noise(per_sample_losses, graphs)
    if answer == "main-effects":
        return main_effects_graph(losses, graphs)
    return None


def main_effects_graph(losses, graphs) -> int:
    """The row of the graph that keeps each variable whose candidates that keep it have the lower mean log loss.

    ``losses`` [K] (each candidate's mean loss on the labels), ``graphs`` [K, N]. Over every graph of the
    variables that vary (all 2^N, or a search space of suspects: a balanced design), these differences of
    means are the least-squares coefficients of log L(G) linear in G, the model of Algorithm 2, fitted
    exactly; the graph is its mode. A variable every candidate keeps (or drops) stays so. Why: on Hopper's
    queried states most causes are redundant, so the argmin over 2^14 graphs drops some at random
    (the true graph ranked 57th-683rd over seeds 0-9), while each variable's effect averaged over every
    graph is steady: kept or dropped by it, the answer was within 2 variables of the true graph on every
    seed, the previous action dropped on all 10 (bench/hopper_two_stage.py).
    """
    log_loss = np.log(np.maximum(np.asarray(losses, dtype=np.float64), 1e-12))  # [K]
    g = np.asarray(graphs)
    if log_loss.shape != (len(g),):
        raise ValueError(f"expected one loss per candidate ({len(g)}), got shape {log_loss.shape}")
    mode = g[0].copy()
    for i in range(g.shape[1]):
        kept = g[:, i] == 1
        if kept.any() and not kept.all():
            mode[i] = log_loss[kept].mean() < log_loss[~kept].mean()
    match = np.flatnonzero((g == mode).all(axis=1))
    if not len(match):
        raise ValueError("the main-effects graph is not among the candidates: score every graph, or every subset of the suspects")
    return int(match[0])


def densest_within_noise(per_sample_losses, graphs) -> int:
    """The row of the graph with the most variables among those the labels cannot tell from the argmin.

    ``per_sample_losses`` [K, n] (every candidate on the same n labels), ``graphs`` [K, N]. A graph is
    within noise when its mean loss exceeds the argmin's by at most one standard error of the paired
    per-label difference (zero with one label). Ties: the lowest mean loss, then the lowest row.
    Why: on Hopper's queried states (near one narrow gait) most causes are redundant, so many subsets
    of them fit the labels about as well and the argmin drops causes by chance; a nuisance the labels
    expose (the copied previous action) costs far more than that noise. Dropping a cause is not the
    search's aim, and a graph short of causes fails off the gait.
    """
    losses = np.asarray(per_sample_losses, dtype=np.float64)  # [K, n]
    g = np.asarray(graphs)
    if losses.ndim != 2 or losses.shape[0] != len(g) or losses.shape[1] == 0:
        raise ValueError(f"expected per-sample losses [K={len(g)}, n >= 1], got shape {losses.shape}")
    mean = losses.mean(axis=1)  # [K]
    best = int(np.argmin(mean))
    n = losses.shape[1]
    diff = losses - losses[best]  # [K, n]
    se = diff.std(axis=1, ddof=1) / np.sqrt(n) if n > 1 else np.zeros(len(g))  # [K]
    within = np.flatnonzero(mean - mean[best] <= se)  # the argmin itself included
    size = g[within].sum(axis=1)  # [W]
    order = np.lexsort((within, mean[within], -size))  # most variables, then lowest loss, then lowest row
    return int(within[order[0]])


# --- Algorithm 2: expert query with the linear model -----------------------------------


def expert_query_linear(
    model: GraphConditionalMLP,
    states,
    expert_actions,
    budget: int,
    rng: np.random.Generator,
    *,
    temperature: float = LOSS_TEMPERATURE,
    ridge: float = DEFAULT_RIDGE,
    prior: GaussianPrior | None = None,
    standardize: bool = True,
    log_loss: bool = True,
    samples_per_fit: int = 1,
    label_noise: float = 0.0,
) -> SearchHistory:
    """Algorithm 2: sample G ~ p(G), score its loss L(G) on the labels, refit, ``budget`` times.

    Labels as in :func:`expert_query_exact`. The linear model is fitted to
    -L(G) (score weights w; the loss coefficients are -w), so
    p(G) ∝ exp(<w, G> / T) = exp(-<v, G> / T) favours low loss; the answer,
    ``history.best_graph``, is its mode (G_i = 1 iff w_i > 0). ``budget``
    counts graph evaluations, not expert queries: the labels are collected
    once (``len(states)`` queries). ``samples_per_fit`` graphs are scored per
    batched pass before the sampling distribution is updated.

    ``log_loss`` (default) regresses log L(G) instead of L(G): a variable's
    effect on the loss is closer to multiplicative than additive (dropping a
    cause costs more when other causes are missing too), and on planted
    problems the log model recovers the true graph far more reliably (tests).
    Ordering of graphs by loss, hence the meaning of w's signs, is unchanged.
    ``log_loss=False`` is the thesis's literal regression. History values are
    the losses L(G) either way.
    """
    states, actions = _check_labels(model, states, expert_actions)

    def evaluate(graphs: np.ndarray) -> np.ndarray:
        return graph_losses(model, states, actions, graphs, label_noise=label_noise)  # [n]

    transform = (lambda v: np.log(np.maximum(v, 1e-12))) if log_loss else None
    return linear_graph_search(
        evaluate,
        model.n_vars,
        budget,
        rng,
        maximize=False,
        temperature=temperature,
        ridge=ridge,
        prior=prior,
        standardize=standardize,
        samples_per_fit=samples_per_fit,
        transform=transform,
    )


# --- collecting intervened states, and the expert on them ---------------------------


def expert_on_original_states(
    expert_act: Callable[[np.ndarray], np.ndarray], n_original: int
) -> Callable[[np.ndarray], np.ndarray]:
    """Wrap an expert that acts on original states so it labels confounded ones.

    The confounded state appends the previous action after the ``n_original``
    original variables (``causalcore.envs.environments``); the expert sees only those.
    """
    if n_original <= 0:
        raise ValueError(f"n_original must be positive, got {n_original}")

    def act(states: np.ndarray) -> np.ndarray:
        states = np.asarray(states, dtype=np.float32)
        return np.asarray(expert_act(states[:, :n_original]))

    return act
