"""Targeted intervention: scoring causal hypotheses (thesis section 4.3, Algorithms 1-3).

Three searches over graphs for a trained graph-conditional policy f([X * G, G]):

- :func:`policy_execution_search` (Algorithm 3): a bandit over graphs. Sample
  G ~ p(G) ∝ exp(<w, G> / T), run one episode of pi_G, refit the linear model
  R(G) ≈ <w, G> + b on every (G, R) pair so far; the answer is the mode of
  p(G), G_i = 1 iff w_i > 0.
- :func:`expert_query_exact` (Algorithm 1): the argmin over all 2^N graphs of
  the action loss on expert labels of the most disputed states.
- :func:`expert_query_linear` (Algorithm 2): the same loss, scored by the
  linear model with sampling when 2^N is too many to enumerate.

Sign convention (one for all three): ``w`` is always a *score* weight, larger
is better, and p(G) ∝ exp(<w, G> / T). Algorithm 3 fits w to the episode
return; Algorithm 2 fits w to the *negative* loss, i.e. the loss model is
L(G) ≈ <-w, G> + b' and p(G) ∝ exp(-<v, G> / T) with v = -w the loss
coefficients: low loss is likely.

Scale of the targets, temperature and prior
--------------------------------------------
Returns live on very different scales (MountainCar -200..-100, Hopper
0..3500), and so do losses. By default (``standardize=True``) the targets are
standardized, y' = (y - mean(y)) / std(y) over the pairs collected so far,
before every refit, so w is measured in standard deviations of the observed
targets per variable. This is the same as fitting the raw targets and tying
the temperature (and the prior) to their spread: T_raw = T * std(y). The
default T = ``DEFAULT_TEMPERATURE`` = 0.5 then means: a variable whose
inclusion moves the target by one standard deviation is included with
probability sigmoid(2) ≈ 0.88. As sampling concentrates on good graphs the
spread of the observed targets shrinks and p(G) sharpens on its own. (The
authors' MountainCar code used T = 10 on raw returns, about 0.2-0.25 in
these units: greedier.) Chosen on planted bandits, 200 runs each, sweeping
T in 0.1..2 and ridge in 0.1..3: with T = 0.5, ridge 1, a linear
MountainCar-scale bandit (N = 3, 10 episodes) ends on the best graph in 98%
of runs, a linear Hopper-scale one (N = 14, 50 episodes) in 98%, a
non-linear Hopper-like one (reward only with every cause) in ~88%; T = 0.1
gets stuck early (68-90%), T = 2 explores too long on the non-linear one (58%).

Algorithm 2 regresses the log-loss by default, at ``LOSS_TEMPERATURE`` =
0.25 (see :func:`expert_query_linear`): its evaluations cost no episodes and
no queries, so it can afford to exploit more.

The regression is MAP under a Gaussian prior on w (:class:`GaussianPrior`,
mean mu and precision Lambda, in the standardized units) with a flat prior
on the intercept b:

    w = argmin ||y' - G w - b||^2 + (w - mu)^T Lambda (w - mu).

The default prior, mean 0 and precision ``ridge`` * I, is ridge regression
(to 0). "disc-intervention" passes the prior derived from a learned q(G)
(:meth:`GaussianPrior.from_marginals`: mean T * logit(q_i), so that before any
data the search samples from q(G) itself). Before any data, and with a single
pair (no contrast yet), w is the prior mean. Algorithm 1 needs no linear
model for a prior: with ``log_prior`` its answer is the MAP graph itself
(:class:`GraphScores`).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np
import torch

from causalcore.bc import graph_losses
from causalcore.graphs import (
    GraphDistribution,
    NaiveBayes,
    all_graphs,
    as_graph,
    as_graphs,
    to_bits,
)
from causalcore.policy import GraphConditionalMLP, GraphPolicy, action_loss
from causalcore.rollout import episode_seed, run_episodes

DEFAULT_TEMPERATURE = 0.5  # Algorithm 3, on standardized returns
LOSS_TEMPERATURE = 0.25  # Algorithm 2, on standardized log-losses (evaluations are cheap: exploit more)
DEFAULT_RIDGE = 1.0


# --- the linear model of Algorithms 2 and 3 -----------------------------------------


@dataclass(frozen=True)
class GaussianPrior:
    """A Gaussian prior on the score weights w: mean [N], precision [N] (diagonal) or [N, N].

    In the units of the (standardized) regression targets. The intercept is unpenalized.
    """

    mean: np.ndarray
    precision: np.ndarray

    def __post_init__(self) -> None:
        mean = np.asarray(self.mean, dtype=np.float64)
        prec = np.asarray(self.precision, dtype=np.float64)
        if mean.ndim != 1 or len(mean) == 0:
            raise ValueError(f"the prior mean has one entry per state variable, got shape {mean.shape}")
        n = len(mean)
        if prec.shape not in ((n,), (n, n)):
            raise ValueError(f"the prior precision must be [{n}] (diagonal) or [{n}, {n}], got {prec.shape}")
        if not (np.isfinite(mean).all() and np.isfinite(prec).all()):
            raise ValueError("the prior mean and precision must be finite")
        if prec.ndim == 1 and (prec < 0).any():
            raise ValueError(f"a diagonal precision must be non-negative, got {prec.tolist()}")
        if prec.ndim == 2 and (np.linalg.eigvalsh((prec + prec.T) / 2) < -1e-9).any():
            raise ValueError("the prior precision matrix must be positive semi-definite")
        object.__setattr__(self, "mean", mean)
        object.__setattr__(self, "precision", prec)

    @property
    def n_vars(self) -> int:
        return len(self.mean)

    def matrix(self) -> np.ndarray:
        """The precision as an [N, N] matrix."""
        return np.diag(self.precision) if self.precision.ndim == 1 else self.precision

    @classmethod
    def ridge(cls, n_vars: int, strength: float = DEFAULT_RIDGE) -> GaussianPrior:
        """Ridge regression: w ~ N(0, I / strength)."""
        if n_vars <= 0:
            raise ValueError(f"the number of state variables must be positive, got {n_vars}")
        if strength < 0:
            raise ValueError(f"the ridge strength must be non-negative, got {strength}")
        return cls(np.zeros(n_vars), np.full(n_vars, float(strength)))

    @classmethod
    def from_marginals(
        cls, p, temperature: float = DEFAULT_TEMPERATURE, strength: float = DEFAULT_RIDGE
    ) -> GaussianPrior:
        """The prior whose mean makes p(G) ∝ exp(<w, G> / T) have marginals ``p`` (e.g. a learned q(G)).

        mean = T * logit(p) (p clipped to [1e-3, 1 - 1e-3]), precision ``strength`` * I.
        """
        p = np.clip(np.asarray(p, dtype=np.float64), 1e-3, 1 - 1e-3)
        return cls(temperature * (np.log(p) - np.log1p(-p)), np.full(len(p), float(strength)))

    @classmethod
    def from_distribution(
        cls, dist: GraphDistribution, temperature: float = DEFAULT_TEMPERATURE, strength: float = DEFAULT_RIDGE
    ) -> GaussianPrior:
        """``from_marginals`` of any graph distribution's marginals."""
        return cls.from_marginals(dist.marginals(), temperature, strength)


@dataclass(frozen=True)
class LinearFit:
    """y ≈ offset + scale * (<w, G> + b): w, b in standardized units, ``predict`` in the targets' units."""

    w: np.ndarray  # [N]
    b: float
    offset: float = 0.0
    scale: float = 1.0

    def predict(self, graphs) -> np.ndarray:
        g = as_graphs(graphs, len(self.w)).astype(np.float64)  # [K, N]
        return self.offset + self.scale * (g @ self.w + self.b)  # [K]


def fit_linear(graphs, targets, prior: GaussianPrior, *, standardize: bool = True) -> LinearFit:
    """MAP fit of targets ≈ <w, G> + b under ``prior`` on w (flat on b); see the module docstring.

    graphs [n, N] in {0, 1}; targets [n]. With ``standardize``, targets are
    first mapped to (y - mean) / std (std taken as 1 when it is 0 or n < 2).
    Closed form on centred data: w = (Gc^T Gc + Lambda)^+ (Gc^T yc + Lambda mu),
    b = mean(y') - mean(G) . w.
    """
    n_vars = prior.n_vars
    y = np.asarray(targets, dtype=np.float64).reshape(-1)  # [n]
    if len(y) == 0:
        return LinearFit(w=prior.mean.copy(), b=0.0)
    g = as_graphs(graphs, n_vars).astype(np.float64)  # [n, N]
    if len(g) != len(y):
        raise ValueError(f"got {len(g)} graphs for {len(y)} targets")
    if not np.isfinite(y).all():
        raise ValueError("regression targets must be finite")
    offset, scale = 0.0, 1.0
    if standardize:
        offset = float(y.mean())
        std = float(y.std())
        scale = std if len(y) >= 2 and std > 1e-12 * max(1.0, abs(offset)) else 1.0
    ys = (y - offset) / scale  # [n]
    g_mean = g.mean(axis=0)  # [N]
    gc = g - g_mean  # [n, N]
    yc = ys - ys.mean()  # [n]
    lam = prior.matrix()  # [N, N]
    lhs = gc.T @ gc + lam  # [N, N]
    rhs = gc.T @ yc + lam @ prior.mean  # [N]
    w = np.linalg.lstsq(lhs, rhs, rcond=None)[0]  # [N]; min-norm when singular (flat prior)
    b = float(ys.mean() - g_mean @ w)
    return LinearFit(w=w, b=b, offset=offset, scale=scale)


# --- the search history -------------------------------------------------------------


@dataclass(frozen=True)
class SearchStep:
    """One evaluated graph, and the model refitted right after it.

    ``iteration`` counts evaluations so far (1-based: episodes for Algorithm 3,
    graph-loss evaluations for Algorithm 2). ``value`` is what was measured
    (the episode return, or the loss); ``w`` and ``b`` the score weights after
    the refit; ``best_graph`` the mode of p(G) ∝ exp(<w, G> / T) after it.
    """

    iteration: int
    graph: np.ndarray  # [N] int8, the graph evaluated
    value: float
    w: np.ndarray  # [N]
    b: float
    best_graph: np.ndarray  # [N] int8

    @property
    def best_bits(self) -> str:
        return to_bits(self.best_graph)

    def to_record(self) -> dict:
        return {
            "iteration": self.iteration,
            "graph": to_bits(self.graph),
            "value": self.value,
            "best_graph": self.best_bits,
            "w": self.w.tolist(),
        }


@dataclass(frozen=True)
class SearchHistory:
    """Everything a linear-model search did, one :class:`SearchStep` per evaluation.

    ``maximize`` says whether ``value`` was maximized (returns) or minimized
    (losses); ``initial_graph`` is the answer before any evaluation (the mode of
    the prior mean: all zeros under plain ridge, since w_i = 0 ties to 0).
    """

    steps: list[SearchStep]
    temperature: float
    prior: GaussianPrior
    maximize: bool
    initial_graph: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int8))

    @property
    def best_graph(self) -> np.ndarray:
        """The final answer: the mode of p(G) after the last evaluation."""
        return self.steps[-1].best_graph if self.steps else self.initial_graph

    @property
    def w(self) -> np.ndarray:
        return self.steps[-1].w if self.steps else self.prior.mean

    @property
    def graphs(self) -> np.ndarray:
        """Every graph evaluated, in order: [M, N]."""
        return np.stack([s.graph for s in self.steps])

    @property
    def values(self) -> np.ndarray:
        """Every measured value, in order: [M]."""
        return np.array([s.value for s in self.steps])

    @property
    def best_graphs(self) -> list[str]:
        """The answer after each evaluation, as bit strings: [M]."""
        return [s.best_bits for s in self.steps]

    def distribution(self) -> NaiveBayes:
        """The final p(G) ∝ exp(<w, G> / T)."""
        return NaiveBayes(self.w, self.temperature)

    def to_records(self) -> list[dict]:
        return [s.to_record() for s in self.steps]


def linear_graph_search(
    evaluate: Callable[[np.ndarray], np.ndarray],
    n_vars: int,
    budget: int,
    rng: np.random.Generator,
    *,
    maximize: bool = True,
    temperature: float = DEFAULT_TEMPERATURE,
    ridge: float = DEFAULT_RIDGE,
    prior: GaussianPrior | None = None,
    standardize: bool = True,
    samples_per_fit: int = 1,
    transform: Callable[[np.ndarray], np.ndarray] | None = None,
    progress: Callable[[SearchStep], None] | None = None,
) -> SearchHistory:
    """The loop shared by Algorithms 2 and 3: sample from exp(<w, G> / T), evaluate, refit w.

    ``evaluate(graphs [n, N]) -> values [n]`` measures a batch of graphs; the
    score regressed is ``t(value)`` if ``maximize`` else ``-t(value)``, with
    ``t = transform`` (monotone increasing; identity by default). Each round
    draws ``samples_per_fit`` graphs from the current p(G) (1 = the thesis's
    algorithms), evaluates them in one call, then refits after each of them so
    the history has one step per evaluation. ``prior`` (default: ridge to 0 of
    strength ``ridge``) is the MAP prior on w; w starts at its mean.
    """
    if budget <= 0:
        raise ValueError(f"the budget must be a positive number of evaluations, got {budget}")
    if samples_per_fit <= 0:
        raise ValueError(f"samples_per_fit must be positive, got {samples_per_fit}")
    if not (temperature > 0 and np.isfinite(temperature)):
        raise ValueError(f"the temperature must be positive and finite, got {temperature}")
    prior = GaussianPrior.ridge(n_vars, ridge) if prior is None else prior
    if prior.n_vars != n_vars:
        raise ValueError(f"the prior is over {prior.n_vars} variables, the search over {n_vars}")
    sign = 1.0 if maximize else -1.0
    w = prior.mean.copy()
    initial = NaiveBayes(w, temperature).mode()
    seen_graphs: list[np.ndarray] = []
    seen_scores: list[float] = []
    steps: list[SearchStep] = []
    while len(steps) < budget:
        n = min(samples_per_fit, budget - len(steps))
        graphs = NaiveBayes(w, temperature).sample(n, rng)  # [n, N]
        values = np.asarray(evaluate(graphs), dtype=np.float64).reshape(-1)  # [n]
        if len(values) != n:
            raise ValueError(f"evaluate returned {len(values)} values for {n} graphs")
        targets = values if transform is None else np.asarray(transform(values), dtype=np.float64)  # [n]
        for graph, value, target in zip(graphs, values, targets, strict=True):
            seen_graphs.append(graph)
            seen_scores.append(sign * float(target))
            fit = fit_linear(np.stack(seen_graphs), seen_scores, prior, standardize=standardize)
            w = fit.w
            step = SearchStep(
                iteration=len(steps) + 1,
                graph=graph.copy(),
                value=float(value),
                w=w.copy(),
                b=fit.b,
                best_graph=NaiveBayes(w, temperature).mode(),
            )
            steps.append(step)
            if progress is not None:
                progress(step)
    return SearchHistory(steps=steps, temperature=temperature, prior=prior, maximize=maximize, initial_graph=initial)


# --- Algorithm 3: intervention by policy execution ------------------------------------


def policy_execution_search(
    episode_return: Callable[[np.ndarray], float],
    n_vars: int,
    budget: int,
    rng: np.random.Generator,
    *,
    temperature: float = DEFAULT_TEMPERATURE,
    ridge: float = DEFAULT_RIDGE,
    prior: GaussianPrior | None = None,
    standardize: bool = True,
    progress: Callable[[SearchStep], None] | None = None,
) -> SearchHistory:
    """Algorithm 3: ``budget`` episodes, each of the policy of a graph G ~ exp(<w, G> / T).

    ``episode_return(graph [N] int8) -> float`` runs one episode of pi_G (an
    intervention) and returns its return; e.g. for an environment::

        counter = itertools.count()
        def episode_return(g):
            return run_episodes(make_env, GraphPolicy(model, g), 1, seed=episode_seed(s, next(counter))).returns[0]

    After every episode, w is refitted by MAP / ridge regression on all
    (G, R) pairs (module docstring: scaling, temperature, prior) and the
    history records the current most probable graph (G_i = 1 iff w_i > 0);
    evaluate those graphs on separate episodes, which are not interventions.
    """
    return linear_graph_search(
        lambda graphs: np.array([float(episode_return(g)) for g in graphs]),
        n_vars,
        budget,
        rng,
        maximize=True,
        temperature=temperature,
        ridge=ridge,
        prior=prior,
        standardize=standardize,
        progress=progress,
    )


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

    @property
    def energies(self) -> np.ndarray:
        """What the best graph minimizes: the mean loss, or the negative log posterior (up to a constant)."""
        if self.log_prior is None:
            return self.losses
        return self.n_queries * self.nll_scale * self.losses - self.log_prior

    @property
    def best_index(self) -> int:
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
    if states.ndim != 2 or states.shape[1] != model.n_vars:
        raise ValueError(f"expected query states of shape [Q, {model.n_vars}], got {states.shape}")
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
    ``causalcore.bc.graph_losses``: one batched pass, or one per chunk of graphs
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


@torch.no_grad()
def per_sample_graph_losses(
    model: GraphConditionalMLP, states, actions, graphs, *, max_rows: int = 1 << 18, label_noise: float = 0.0
) -> np.ndarray:
    """l(pi_G(s), a) for every graph and labelled state: [K, Q] (rows chunked by ``max_rows``)."""
    states, actions = _check_labels(model, states, actions)
    x = torch.as_tensor(states)  # [Q, N]
    g = torch.as_tensor(as_graphs(graphs, model.n_vars).astype(np.float32))  # [K, N]
    if model.discrete:
        y = torch.as_tensor(np.asarray(actions).reshape(-1), dtype=torch.long)  # [Q]
    else:
        y = torch.as_tensor(np.asarray(actions, dtype=np.float32).reshape(len(states), -1))  # [Q, k]
    q = len(states)
    per_chunk = max(1, max_rows // q)
    parts = []
    for i in range(0, len(g), per_chunk):
        out = model.forward_graphs(x, g[i : i + per_chunk])  # [k_chunk, Q, out]
        kc = out.shape[0]
        yy = y.unsqueeze(0).expand(kc, *y.shape).reshape(kc * q, *y.shape[1:])  # [k_chunk*Q, ...]
        loss = action_loss(out.reshape(kc * q, -1), yy, model.discrete, reduction="none", label_noise=label_noise)  # [k_chunk*Q]
        parts.append(loss.reshape(kc, q))
    return torch.cat(parts, dim=0).numpy()  # [K, Q]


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
    as in :func:`expert_query_exact`.
    """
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
        GraphScores(graphs=cand, losses=prefix[:, c - 1] / c, n_queries=c, log_prior=log_prior, nll_scale=float(nll_scale))
        for c in counts
    ]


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


def collect_pi_mix_states(
    make_env: Callable,
    model: GraphConditionalMLP,
    graph_dist: GraphDistribution,
    n_episodes: int,
    seed: int,
    rng: np.random.Generator,
    *,
    max_parallel: int = 64,
) -> np.ndarray:
    """States visited by pi_mix: one graph G ~ ``graph_dist`` per episode, pi_G for the whole episode.

    The exploration of section 4.3.1 (soft intervention on A_{t-1}). Episodes
    use ``rollout.run_episodes`` seeding (episode j resets with
    ``episode_seed(seed, j)``); episodes sharing a graph share one batched
    policy. Returns the visited states as the policy sees them: [T_total, N].
    """
    if n_episodes <= 0:
        raise ValueError(f"n_episodes must be positive, got {n_episodes}")
    graphs = graph_dist.sample(n_episodes, rng)  # [n_episodes, N]
    policies: dict[str, GraphPolicy] = {}
    acts = []
    for g in graphs:
        key = to_bits(g)
        if key not in policies:
            policies[key] = GraphPolicy(model, g)
        acts.append(policies[key])
    episodes = run_episodes(make_env, acts, n_episodes, seed, record=True, max_parallel=max_parallel)
    return np.concatenate([np.asarray(o, dtype=np.float32).reshape(len(o), -1) for o in episodes.obs])


def make_episode_return(
    make_env: Callable, model: GraphConditionalMLP, seed: int
) -> Callable[[np.ndarray], float]:
    """The ``episode_return`` of :func:`policy_execution_search` for a real environment.

    The j-th call runs one episode of pi_G (the greedy ``GraphPolicy``) reset
    with seed ``episode_seed(seed, j)``: every intervention meets a new start
    state, reproducibly. Use a ``seed`` apart from the evaluation episodes'.
    """
    calls = 0

    def episode_return(graph: np.ndarray) -> float:
        nonlocal calls
        episodes = run_episodes(make_env, GraphPolicy(model, graph), 1, seed=episode_seed(seed, calls))
        calls += 1
        return float(episodes.returns[0])

    return episode_return


def evaluate_graphs(
    make_env: Callable, model: GraphConditionalMLP, graphs, n_episodes: int, seed: int
) -> dict[str, float]:
    """Mean return of each distinct graph's policy over ``n_episodes`` evaluation episodes.

    Keyed by bit string (a history's best graphs repeat: each is run once).
    Every graph meets the same start states (the same ``seed``: common random
    numbers), so differences between graphs are not start-state noise. These
    episodes are measurements, not interventions: do not count them.
    """
    out: dict[str, float] = {}
    for g in as_graphs(graphs, model.n_vars):
        key = to_bits(g)
        if key not in out:
            out[key] = run_episodes(make_env, GraphPolicy(model, g), n_episodes, seed).mean_return
    return out


def expert_on_original_states(
    expert_act: Callable[[np.ndarray], np.ndarray], n_original: int
) -> Callable[[np.ndarray], np.ndarray]:
    """Wrap an expert that acts on original states so it labels confounded ones.

    The confounded state appends the previous action after the ``n_original``
    original variables (``causalcore.envs``); the expert sees only those.
    """
    if n_original <= 0:
        raise ValueError(f"n_original must be positive, got {n_original}")

    def act(states: np.ndarray) -> np.ndarray:
        states = np.asarray(states, dtype=np.float32)
        return np.asarray(expert_act(states[:, :n_original]))

    return act
