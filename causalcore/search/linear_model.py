"""The linear graph model of Algorithms 2 and 3: R(G) ≈ <w, G> + b, and the search that refits it.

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

Thompson sampling (``sampler="thompson"``, Hopper's default for Algorithm 3) draws w from the
Bayesian posterior of the same regression (:func:`posterior`: normal-inverse-gamma, the noise
variance estimated from the residuals) and plays the graph that draw ranks best. On the planted
bandit with Hopper's measured returns (``causalcore.search.bandits``, 100 runs of 50 episodes) its
answer was acceptable in 19 runs against 12 for T = 0.5 sampling; on a linear one with sigma = 600
per episode and 200 per variable, 15 against 11, where least squares on 50 uniformly drawn graphs
gets 14 and a perfectly balanced design 22 (each bit's sign right with probability 0.88): at that
noise 50 episodes cannot tell 14 bits apart (``bench/bench_policy_execution.py``). Top-two sampling
(``sampler="top-two"``) on log returns (``PolicyExecutionConfig.log_return``) answers acceptably in 27
of those 100 runs (113 of 400 against Thompson's 79), at the same share of the best graph's return
(0.75); after 100, 200, 300 episodes 49, 80, 90 against Thompson's 44, 78, 93. No search that keeps
a bit by the sign of its estimate can reach 90 at 50 episodes there (``causalcore.search.bandits``).

Algorithm 2 regresses the log-loss by default, at ``LOSS_TEMPERATURE`` =
0.25 (see ``expert_query.expert_query_linear``): its evaluations cost no episodes and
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
(``expert_query.GraphScores``).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from causalcore.search.graphs import (
    GraphDistribution,
    NaiveBayes,
    as_graphs,
    to_bits,
)
from causalcore.search.parsimony import CyclicDesign, simplest_within_one_se

DEFAULT_TEMPERATURE = 0.5  # Algorithm 3, on standardized returns


LOSS_TEMPERATURE = 0.25  # Algorithm 2, on standardized log-losses (evaluations are cheap: exploit more)


DEFAULT_RIDGE = 1.0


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


# Thompson sampling's prior on the noise variance s2 of the standardized targets: InvGamma(2, 1), mean 1
# (before any data, all of the targets' spread is taken for noise) and weak (worth two observations).
NOISE_SHAPE = 2.0
NOISE_RATE = 1.0


@dataclass(frozen=True)
class LinearPosterior:
    """Bayesian linear regression's posterior on the score weights (normal-inverse-gamma, standardized units).

    s2 ~ InvGamma(shape, rate) is the noise variance, estimated from the residuals; given it,
    w | s2 ~ N(fit.w, s2 * precision^-1). The mean ``fit.w`` is :func:`fit_linear`'s MAP w, the
    intercept is integrated out under its flat prior (one degree of freedom). The prior on w
    (``GaussianPrior``: mean mu, precision Lambda) is read as Lambda / s2, i.e. in units of the noise.
    """

    fit: LinearFit
    precision: np.ndarray  # [N, N]: Gc^T Gc + Lambda
    shape: float
    rate: float

    @property
    def noise_variance(self) -> float:
        """The posterior mean of s2 (rate / (shape - 1); shape >= NOISE_SHAPE > 1)."""
        return self.rate / (self.shape - 1.0)

    def covariance(self) -> np.ndarray:
        """The marginal covariance of w [N, N]: E[s2] * precision^-1 (the multivariate t's covariance)."""
        return self.noise_variance * np.linalg.inv(self.precision)

    def sample(self, n: int, rng: np.random.Generator) -> np.ndarray:
        """``n`` draws of w [n, N]: s2 from its inverse gamma, then w from N(mean, s2 * precision^-1)."""
        chol = np.linalg.cholesky(self.precision)  # precision = L L^T
        s2 = self.rate / rng.gamma(self.shape, size=n)  # [n]
        z = rng.standard_normal((n, len(self.fit.w)))  # [n, N]
        return self.fit.w + np.sqrt(s2)[:, None] * np.linalg.solve(chol.T, z.T).T  # L^-T z ~ N(0, precision^-1)


def posterior(
    graphs, targets, prior: GaussianPrior, *, standardize: bool = True, noise_shape: float = NOISE_SHAPE, noise_rate: float = NOISE_RATE
) -> LinearPosterior:
    """The posterior of targets ≈ <w, G> + b + noise (:class:`LinearPosterior`), on top of :func:`fit_linear`.

    shape = a0 + (n - 1) / 2; rate = b0 + (yc^T yc + mu^T Lambda mu - w^T P w) / 2 with P = Gc^T Gc + Lambda,
    i.e. b0 + (residual sum of squares + (w - mu)^T Lambda (w - mu)) / 2. Needs a proper prior (P
    positive definite): with ridge 0 and fewer graphs than variables, w is not identified.
    """
    fit = fit_linear(graphs, targets, prior, standardize=standardize)
    y = np.asarray(targets, dtype=np.float64).reshape(-1)  # [n]
    lam = prior.matrix()  # [N, N]
    if len(y) == 0:
        return LinearPosterior(fit=fit, precision=lam, shape=noise_shape, rate=noise_rate)
    g = as_graphs(graphs, prior.n_vars).astype(np.float64)  # [n, N]
    gc = g - g.mean(axis=0)  # [n, N]
    ys = (y - fit.offset) / fit.scale  # [n]
    resid = ys - (g @ fit.w + fit.b)  # [n]
    dev = fit.w - prior.mean  # [N]
    rate = noise_rate + 0.5 * (float(resid @ resid) + float(dev @ lam @ dev))
    return LinearPosterior(fit=fit, precision=gc.T @ gc + lam, shape=noise_shape + 0.5 * (len(y) - 1), rate=rate)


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


SAMPLERS = ("boltzmann", "thompson", "top-two", "cyclic")
# Top-two Thompson sampling (Russo 2016, best-arm identification): the leader, the graph of the first draw,
# is played with this probability; otherwise w is drawn again until it ranks another graph best.
TOP_TWO_LEADER = 0.5
TOP_TWO_TRIES = 100  # draws looking for a challenger; when every one ranks the leader best, the leader is played
ANSWERS = ("mean", "draw", "simplest")


def temperature_at(step: int, budget: int, start: float, end: float | None) -> float:
    """The sampling temperature before evaluation ``step`` (0-based) of ``budget``: geometric from ``start``
    at step 0 to ``end`` at the last step; constant ``start`` when ``end`` is None."""
    if end is None or budget <= 1:
        return start
    return float(start * (end / start) ** (step / (budget - 1)))


def top_two_challenger(post: LinearPosterior, leader: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """The first of ``TOP_TWO_TRIES`` posterior draws that ranks a graph other than ``leader`` best (the
    leader when none does): top-two sampling's second candidate."""
    for _ in range(TOP_TWO_TRIES):
        g = (post.sample(1, rng)[0] > 0).astype(np.int8)
        if (g != leader).any():
            return g
    return leader


def posterior_draws(post: LinearPosterior, n: int, rng: np.random.Generator, *, top_two: bool) -> np.ndarray:
    """``n`` graphs [n, N] int8 from the posterior on w: each the graph a draw ranks best (Thompson sampling), or with
    ``top_two`` that leader only with probability ``TOP_TWO_LEADER`` and else a challenger (:func:`top_two_challenger`)."""
    drawn = (post.sample(n, rng) > 0).astype(np.int8)  # [n, N]
    if top_two:
        drawn = np.stack([g if rng.random() < TOP_TWO_LEADER else top_two_challenger(post, g, rng) for g in drawn])
    return drawn


def _checked_search(n_vars: int, budget: int, *, temperature: float, ridge: float, prior: GaussianPrior | None, samples_per_fit: int,
                    sampler: str, temperature_end: float | None, repeats: int, answer: str) -> GaussianPrior:
    """:func:`linear_graph_search`'s arguments checked, one line per fault; returns the prior on w it uses."""
    if budget <= 0:
        raise ValueError(f"the budget must be a positive number of evaluations, got {budget}")
    if samples_per_fit <= 0:
        raise ValueError(f"samples_per_fit must be positive, got {samples_per_fit}")
    if repeats <= 0:
        raise ValueError(f"repeats (evaluations per sampled graph) must be positive, got {repeats}")
    for name, t in (("temperature", temperature), ("temperature_end", temperature if temperature_end is None else temperature_end)):
        if not (t > 0 and np.isfinite(t)):
            raise ValueError(f"the {name} must be positive and finite, got {t}")
    if sampler not in SAMPLERS:
        raise ValueError(f"the sampler must be one of {', '.join(SAMPLERS)}, got {sampler!r}")
    if answer not in ANSWERS:
        raise ValueError(f"the answer must be one of {', '.join(ANSWERS)}, got {answer!r}")
    prior = GaussianPrior.ridge(n_vars, ridge) if prior is None else prior
    if prior.n_vars != n_vars:
        raise ValueError(f"the prior is over {prior.n_vars} variables, the search over {n_vars}")
    if sampler == "cyclic":
        CyclicDesign(n_vars, np.random.default_rng(0))  # refuses more graphs than it can cycle through
    if sampler in ("thompson", "top-two") and np.linalg.eigvalsh(prior.matrix()).min() <= 0:
        raise ValueError("Thompson sampling needs a proper prior on w (a positive ridge or prior precision)")
    return prior


def answer_after(answer: str, graphs: list[np.ndarray], scores: list[float], w: np.ndarray, temperature: float) -> np.ndarray:
    """The search's answer after the evaluations ``graphs`` [M of N] and their ``scores``, under the fitted ``w``:
    ``"mean"``, the mode under the posterior mean (G_i = 1 iff w_i > 0, the thesis's arg max p(G)); ``"draw"``, the
    graph last drawn; ``"simplest"``, the graph keeping the fewest variables whose mean score is within one standard
    error (or a margin of practical equivalence) of the best graph's (:func:`causalcore.search.parsimony.simplest_within_one_se`)."""
    if answer == "draw":
        return graphs[-1].copy()
    if answer == "simplest":
        return simplest_within_one_se(np.stack(graphs), scores)
    return NaiveBayes(w, temperature).mode()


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
    sampler: str = "boltzmann",
    temperature_end: float | None = None,
    repeats: int = 1,
    answer: str = "mean",
    progress: Callable[[SearchStep], None] | None = None,
) -> SearchHistory:
    """The loop shared by Algorithms 2 and 3: sample graphs from the model, evaluate, refit w.

    ``evaluate(graphs [n, N]) -> values [n]`` measures a batch of graphs; the
    score regressed is ``t(value)`` if ``maximize`` else ``-t(value)``, with
    ``t = transform`` (monotone increasing; identity by default). Each round
    draws ``samples_per_fit`` graphs, evaluates each ``repeats`` times in one
    call (every evaluation counts in ``budget``), then refits after each
    evaluation so the history has one step per evaluation. ``prior`` (default:
    ridge to 0 of strength ``ridge``) is the MAP prior on w; w starts at its mean.

    How graphs are drawn (``sampler``):

    - ``"boltzmann"`` (the thesis): G ~ p(G) ∝ exp(<w, G> / T) with w the MAP
      fit; T is ``temperature``, annealed geometrically to ``temperature_end``
      over the budget when that is given (:func:`temperature_at`).
    - ``"thompson"``: draw w from the Bayesian posterior (:func:`posterior`,
      the noise variance estimated from the residuals) and take the graph it
      ranks best, G_i = 1 iff w_i > 0. It explores a variable as long as the
      data leave the sign of its effect in doubt, however noisy the values.
    - ``"cyclic"``: every one of the 2^N graphs once per cycle, in a fresh random order each cycle
      (:class:`causalcore.search.parsimony.CyclicDesign`; at most ``CYCLIC_MAX_GRAPHS`` graphs).
    - ``"top-two"``: Thompson sampling's draw (the leader) half the time
      (``TOP_TWO_LEADER``), otherwise the best graph of a new draw that ranks
      another graph best (:func:`top_two_challenger`): it keeps measuring the
      runner-up, which is what identifying the best graph needs, rather than
      replaying the leader, which is what maximizing the returns along the way needs.

    The answer after each evaluation (``SearchStep.best_graph``) is ``answer``'s (:func:`answer_after`).
    """
    prior = _checked_search(n_vars, budget, temperature=temperature, ridge=ridge, prior=prior, samples_per_fit=samples_per_fit,
                            sampler=sampler, temperature_end=temperature_end, repeats=repeats, answer=answer)
    sign = 1.0 if maximize else -1.0
    w = prior.mean.copy()
    initial = NaiveBayes(w, temperature).mode()
    seen_graphs: list[np.ndarray] = []
    seen_scores: list[float] = []
    steps: list[SearchStep] = []
    design = CyclicDesign(n_vars, rng) if sampler == "cyclic" else None
    while len(steps) < budget:
        n = -(-min(samples_per_fit * repeats, budget - len(steps)) // repeats)  # graphs this round
        if sampler in ("thompson", "top-two"):
            post = posterior(np.array(seen_graphs).reshape(-1, n_vars), seen_scores, prior, standardize=standardize)
            drawn = posterior_draws(post, n, rng, top_two=sampler == "top-two")
        else:
            drawn = design.draw(n) if design is not None else NaiveBayes(w, temperature_at(len(steps), budget, temperature, temperature_end)).sample(n, rng)
        graphs = np.repeat(drawn, repeats, axis=0)[: budget - len(steps)]  # [n * repeats, N]
        values = np.asarray(evaluate(graphs), dtype=np.float64).reshape(-1)  # [n * repeats]
        if len(values) != len(graphs):
            raise ValueError(f"evaluate returned {len(values)} values for {len(graphs)} graphs")
        targets = values if transform is None else np.asarray(transform(values), dtype=np.float64)
        for graph, value, target in zip(graphs, values, targets, strict=True):
            seen_graphs.append(graph)
            seen_scores.append(sign * float(target))
            fit = fit_linear(np.stack(seen_graphs), seen_scores, prior, standardize=standardize)
            w = fit.w
            best = answer_after(answer, seen_graphs, seen_scores, w, temperature)
            step = SearchStep(iteration=len(steps) + 1, graph=graph.copy(), value=float(value), w=w.copy(), b=fit.b, best_graph=best)
            steps.append(step)
            if progress is not None:
                progress(step)
    return SearchHistory(steps=steps, temperature=temperature, prior=prior, maximize=maximize, initial_graph=initial)
