"""Variational causal discovery (thesis section 4.5, eq. 4.2).

Learns, jointly with the graph-conditional policy f([X * G, G]) of eq. 4.1, a
distribution q(G) over causal graphs from the demonstrations alone, by
maximizing

    E_(S,A)~D E_U~q(U), G~q(G|U) [ w * log pi(A | X, G) + log p(G) ] + H_q(G)      (4.2)

with the sparsity prior log p(G) = -lambda * sum_i G_i (+ const). Three
families for q(G) (``DiscoveryConfig.variant``):

- ``"categorical"``: one logit per graph, a categorical over all 2^N graphs
  (small N: MountainCar's N = 3). By default the expectation over G is taken
  *exactly* (every graph on every minibatch, ``estimator="exact"``: 2^N
  forward passes batched into one) and H_q(G) is the exact categorical
  entropy; ``estimator="gumbel"`` draws one graph per sample with the
  straight-through Gumbel-softmax over the 2^N categories instead.
- ``"latent"``: q(G) = ∫ prod_i q(G_i | U) q(U) dU, U ~ N(0, I_M) (M = 10),
  q(G_i = 1 | U) = sigmoid(g(U))_i with g a 2-layer MLP (Hopper's N = 14,
  Atari latents). One U and one G per sample, G by the binary-concrete
  (Gumbel-softmax over {0, 1}) relaxation, straight-through by default (the
  policy sees hard graphs, the gradient flows through the relaxed ones). The
  entropy is replaced by the InfoGAN lower bound

      H_q(G) = H(G|U) + I(U; G) >= E_U[ sum_i H(Bernoulli(g(U)_i)) ] + H(U) + E_{U,G} log b(U | G)

  with b(U | G) a learned diagonal Gaussian (a 2-layer MLP of G). H(G|U) is
  taken in closed form given U (the expectation of -sum_i log q(G_i | U)).
- ``"independent"``: a product of N Bernoullis (exact entropy, binary-concrete
  gradients). The thesis found that it puts most of its mass on the graph with
  every variable a cause; it is here to show that.

The likelihood pi(A | X, G): the softmax policy's for discrete actions; for
continuous ones (Hopper) a Gaussian around the network's deterministic action
with one learned standard deviation, so the likelihood is measured in nats
whatever the action units (a mean squared error would not be).

Scale of the likelihood. Eq. 4.2 averages the log-likelihood over the
demonstrations, so ``likelihood_weight = 1`` is the equation as written: the
per-sample differences in log-likelihood between graphs (tenths of a nat) then
compete with an entropy of up to N log 2 nats and the prior, and q(G) stays
close to exp(-lambda |G|). The Bayesian posterior over graphs would weigh the
*sum* over the n demonstrations (``likelihood_weight = n``) and collapse to one
graph. ``likelihood_weight`` interpolates (a tempered posterior); the exact
optimum of the categorical family makes its meaning plain:

    q*(G) ∝ exp( -likelihood_weight * L(G) - lambda * |G| )

with L(G) the policy's mean loss (negative log-likelihood) with graph G.

Training. ``warmup_steps`` first train the policy alone on uniformly drawn
graphs (eq. 4.1), so that every graph's policy is reasonable before q(G)
starts to prefer some (otherwise the graphs q likes early get trained more,
and are liked more: the rich get richer). Then both are trained jointly: the
policy on graphs from q (weighted by q for the exact estimator), q on the
objective above, each with its own Adam optimizer. The relaxation temperature
is annealed geometrically from ``tau_start`` to ``tau_end`` over the joint
steps. Randomness comes from one seeded ``torch.Generator`` (never the global
seed), so the same seed and config give the same q(G) and network on the CPU.

The result (:class:`Discovery`) holds the policy (a ``GraphConditionalMLP``),
the learned distribution through the ``causalcore.graphs`` interface
(``sample``, ``log_prob``, ``mode``, ``marginals``: a ``graphs.Categorical``,
a ``graphs.NaiveBayes`` or a :class:`LatentGraphDistribution`) and a training
log; :func:`save_discovery` / :func:`load_discovery` store it as one ``.pt``
file of plain values and tensors (loaded with ``weights_only=True``).
"""

from __future__ import annotations

import math
import os
import tempfile
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

import numpy as np
import torch
from torch import nn

from causalcore.graphs import Categorical, NaiveBayes, all_graphs, as_graphs, to_bits
from causalcore.policy import GraphConditionalMLP, action_loss, imitator_for, seeded_init_

VARIANTS = ("categorical", "latent", "independent")
ESTIMATORS = ("exact", "gumbel", "straight-through", "relaxed")
CATEGORICAL_MAX_VARS = 10  # 2^10 graphs a minibatch is the most the exact expectation should afford
FORMAT = "ccil-discovery-v1"
GRAPH_PROBS_MAX_VARS = 6  # graph_mass lists q(G) of every graph up to 64 of them (a figure's worth)


# --- configuration ------------------------------------------------------------------


@dataclass(frozen=True, kw_only=True)
class DiscoveryConfig:
    """Hyperparameters of variational causal discovery (eq. 4.2) and of the policy trained with it.

    variant: "categorical" (all 2^N graphs), "latent" (U ~ N(0, I_M), 2-layer MLP
        q(G_i | U)), "independent" (product of Bernoullis), or "auto":
        categorical for N <= ``auto_categorical_max``, latent above.
    estimator: how gradients pass through the discrete G. Categorical: "exact"
        (the expectation over every graph, exact entropy) or "gumbel"
        (straight-through Gumbel-softmax over the 2^N categories). Latent and
        independent: "straight-through" (hard graphs forward, relaxed backward)
        or "relaxed" (the policy sees the relaxed, soft graphs). "auto": exact
        for categorical, straight-through otherwise.
    sparsity: lambda of the prior log p(G) = -lambda * sum_i G_i.
    likelihood_weight: w multiplying the mean log-likelihood (module docstring;
        1 is eq. 4.2 as written).
    tau_start, tau_end: Gumbel-softmax temperature, annealed geometrically.
    warmup_steps: policy-only steps on uniform graphs before the joint training.
    steps: joint steps (after the warm-up).
    """

    variant: str = "auto"
    estimator: str = "auto"
    steps: int = 3000
    warmup_steps: int = 1000
    batch_size: int = 64
    learning_rate: float = 1e-3
    graph_learning_rate: float = 1e-2
    hidden: int = 64
    n_layers: int = 4
    sparsity: float = 0.5
    likelihood_weight: float = 20.0
    tau_start: float = 1.0
    tau_end: float = 0.2
    n_latent: int = 10
    latent_hidden: int = 64
    auto_categorical_max: int = 6
    log_every: int = 100

    def __post_init__(self) -> None:
        for name in ("steps", "batch_size", "hidden", "n_layers", "n_latent", "latent_hidden", "log_every", "auto_categorical_max"):
            if getattr(self, name) <= 0:
                raise ValueError(f"DiscoveryConfig.{name} must be positive, got {getattr(self, name)}")
        if self.warmup_steps < 0:
            raise ValueError(f"DiscoveryConfig.warmup_steps must be non-negative, got {self.warmup_steps}")
        for name in ("learning_rate", "graph_learning_rate", "likelihood_weight", "tau_start", "tau_end"):
            value = getattr(self, name)
            if not (value > 0 and math.isfinite(value)):
                raise ValueError(f"DiscoveryConfig.{name} must be positive and finite, got {value}")
        if not (self.sparsity >= 0 and math.isfinite(self.sparsity)):
            raise ValueError(f"DiscoveryConfig.sparsity (lambda) must be non-negative and finite, got {self.sparsity}")
        if self.variant not in VARIANTS + ("auto",):
            raise ValueError(f"DiscoveryConfig.variant must be one of {VARIANTS + ('auto',)}, got {self.variant!r}")
        if self.estimator not in ESTIMATORS + ("auto",):
            raise ValueError(f"DiscoveryConfig.estimator must be one of {ESTIMATORS + ('auto',)}, got {self.estimator!r}")
        if self.variant == "categorical" and self.estimator not in ("auto", "exact", "gumbel"):
            raise ValueError(f"the categorical variant takes estimator 'exact' or 'gumbel', got {self.estimator!r}")
        if self.variant in ("latent", "independent") and self.estimator not in ("auto", "straight-through", "relaxed"):
            raise ValueError(f"the {self.variant} variant takes estimator 'straight-through' or 'relaxed', got {self.estimator!r}")

    def resolve(self, n_vars: int) -> DiscoveryConfig:
        """The config with "auto" variant and estimator decided for ``n_vars`` variables."""
        variant = self.variant
        if variant == "auto":
            variant = "categorical" if n_vars <= self.auto_categorical_max else "latent"
        if variant == "categorical" and n_vars > CATEGORICAL_MAX_VARS:
            raise ValueError(
                f"the categorical q(G) enumerates 2^{n_vars} graphs (at most N = {CATEGORICAL_MAX_VARS}); use variant 'latent'"
            )
        estimator = self.estimator
        if estimator == "auto":
            estimator = "exact" if variant == "categorical" else "straight-through"
        if variant == "categorical" and estimator not in ("exact", "gumbel"):
            raise ValueError(f"the categorical variant takes estimator 'exact' or 'gumbel', got {estimator!r}")
        if variant != "categorical" and estimator not in ("straight-through", "relaxed"):
            raise ValueError(f"the {variant} variant takes estimator 'straight-through' or 'relaxed', got {estimator!r}")
        return replace(self, variant=variant, estimator=estimator)

    def tau(self, step: int) -> float:
        """The relaxation temperature at joint step ``step`` (0-based): geometric from tau_start to tau_end."""
        frac = min(1.0, step / max(1, self.steps - 1))
        return self.tau_start * (self.tau_end / self.tau_start) ** frac

    def to_dict(self) -> dict:
        return asdict(self)


# Per-environment defaults: MountainCar is the categorical over 8 graphs, Hopper the latent model.
# MountainCar's w = 100: its expert acts on (position, velocity) alone, so given both the previous
# action adds no likelihood (conditional MI 0, Table 4.1) and the sparsity prior removes it, while
# graphs that swap a cause for it lose likelihood. The sharper the tempered posterior, the more q(G)
# sees this: over w = 1, 5, 20, 100, 200 (5 seeds each, `ccil intervene --env mountaincar --prior
# disc --likelihood-weight W`) the true graph "110" held 0.11, 0.19, 0.35, 0.66, 0.71 of the mass,
# and it was the mode on 0, 1, 5, 5, 5 seeds; w = 100 held on seeds 5-9 too (0.57-0.76, mode on all).
ENV_DEFAULTS: dict[str, dict] = {
    "mountaincar": dict(variant="categorical", hidden=128, warmup_steps=2000, steps=3000, likelihood_weight=100.0),
    "hopper": dict(variant="latent", hidden=256, batch_size=256, warmup_steps=5000, steps=15000),
}


def discovery_label(variant: str, likelihood_weight: float, sparsity: float) -> str:
    """A short name of the q(G) a disc-intervention run used, e.g. "latent-w20-l0.5": its rows say which."""
    return f"{variant}-w{likelihood_weight:g}-l{sparsity:g}"


def discovery_config(env: str, overrides: dict | None = None) -> DiscoveryConfig:
    """The environment's default discovery configuration, with ``overrides`` applied."""
    return DiscoveryConfig(**{**ENV_DEFAULTS.get(env, {}), **(overrides or {})})


# --- the learned distributions, through the causalcore.graphs interface ---------------


def _np_sigmoid(z: np.ndarray) -> np.ndarray:
    return np.exp(-np.logaddexp(0.0, -z))


class LatentGraphDistribution:
    """q(G) = ∫ prod_i Bernoulli(G_i; sigmoid(g(U))_i) N(U; 0, I_M) dU, g a 2-layer MLP (NumPy).

    ``sample`` is exact (draw U, then G). ``log_prob`` and ``marginals`` are
    Monte-Carlo estimates over ``n_mc`` fixed draws of U (from ``mc_seed``, so
    they are deterministic): log q(G) ≈ log mean_s prod_i q(G_i | U_s), and
    P(G_i = 1) ≈ mean_s g(U_s)_i. ``mode`` enumerates all graphs for
    N <= 12 and otherwise takes the most frequent per-U mode among the draws.
    """

    def __init__(self, w1, b1, w2, b2, *, n_mc: int = 4096, mc_seed: int = 0):
        self.w1 = np.asarray(w1, dtype=np.float64)  # [H, M]
        self.b1 = np.asarray(b1, dtype=np.float64)  # [H]
        self.w2 = np.asarray(w2, dtype=np.float64)  # [N, H]
        self.b2 = np.asarray(b2, dtype=np.float64)  # [N]
        if self.w1.ndim != 2 or self.w2.ndim != 2 or self.w2.shape[1] != self.w1.shape[0]:
            raise ValueError(f"inconsistent MLP weights: w1 {self.w1.shape}, w2 {self.w2.shape}")
        if n_mc <= 0:
            raise ValueError(f"n_mc must be positive, got {n_mc}")
        self.n_vars = self.w2.shape[0]
        self.n_latent = self.w1.shape[1]
        self.n_mc = n_mc
        self._u = np.random.default_rng(mc_seed).standard_normal((n_mc, self.n_latent))  # [S, M]
        self._z = self.logits_given(self._u)  # [S, N]
        self._p = _np_sigmoid(self._z)  # [S, N]

    def logits_given(self, u) -> np.ndarray:
        """g(U), the logits of q(G_i = 1 | U), for each row of U: [S, M] -> [S, N]."""
        h = np.maximum(np.asarray(u, dtype=np.float64) @ self.w1.T + self.b1, 0.0)  # [S, H]
        return h @ self.w2.T + self.b2  # [S, N]

    def probs_given(self, u) -> np.ndarray:
        """q(G_i = 1 | U) for each row of U: [S, M] -> [S, N]."""
        return _np_sigmoid(self.logits_given(u))

    def sample(self, n: int, rng: np.random.Generator) -> np.ndarray:
        if n < 0:
            raise ValueError(f"the number of graphs to sample must be non-negative, got {n}")
        p = self.probs_given(rng.standard_normal((n, self.n_latent)))  # [n, N]
        return (rng.random((n, self.n_vars)) < p).astype(np.int8)

    def log_prob(self, graphs) -> np.ndarray:
        g = as_graphs(graphs, self.n_vars).astype(np.float64)  # [K, N]
        log_p, log_q = -np.logaddexp(0.0, -self._z), -np.logaddexp(0.0, self._z)  # [S, N], finite
        terms = g @ log_p.T + (1.0 - g) @ log_q.T  # [K, S]
        top = terms.max(axis=1, keepdims=True)  # [K, 1]
        return top[:, 0] + np.log(np.mean(np.exp(terms - top), axis=1))  # [K]

    def marginals(self) -> np.ndarray:
        return self._p.mean(axis=0)  # [N]

    def prob_none(self, mask) -> float:
        """P(G_i = 0 for every i in ``mask``), [N] bool: given U the G_i are independent."""
        mask = np.asarray(mask, dtype=bool)
        return float(np.prod(1.0 - self._p[:, mask], axis=1).mean())

    def mode(self) -> np.ndarray:
        if self.n_vars <= 12:
            graphs = all_graphs(self.n_vars)
            return graphs[int(np.argmax(self.log_prob(graphs)))]
        modes = (self._p > 0.5).astype(np.int8)  # [S, N]
        uniq, counts = np.unique(modes, axis=0, return_counts=True)
        top = uniq[counts == counts.max()]
        return top[int(np.argmax(self.log_prob(top)))]

    def __repr__(self) -> str:
        return f"LatentGraphDistribution(n_vars={self.n_vars}, n_latent={self.n_latent}, marginals={np.round(self.marginals(), 3).tolist()})"


def sparsity_prior(graphs, sparsity: float) -> np.ndarray:
    """p(G) ∝ exp(-lambda |G|) of each graph [K, N]: independent Bernoullis with P(G_i = 1) = sigmoid(-lambda)."""
    g = as_graphs(graphs)
    on = 1.0 / (1.0 + math.exp(sparsity))
    return np.prod(np.where(g == 1, on, 1.0 - on), axis=1)  # [K]


def graph_mass(distribution, truth, n_nuisance: int, sparsity: float) -> dict:
    """How a learned q(G) weighs the true graph and the nuisance-free graphs, beside two references.

    ``truth``: the expert's graph [N]; the last ``n_nuisance`` variables are the
    nuisances (the previous action). Returns the mass q(G) puts on the true graph
    and on graphs with no nuisance as a cause, the same masses under the uniform
    prior (2^-N and 2^-k) and under the sparsity prior alone, p(G) ∝ exp(-lambda |G|)
    (independent Bernoullis with P(G_i = 1) = sigmoid(-lambda)): what eq. 4.2
    gives before the demonstrations have any say. And the mode, and whether it is the truth,
    and for N <= ``GRAPH_PROBS_MAX_VARS`` q(G) of every graph in ``all_graphs`` order
    (``graph_probs``; None above). Exact for N <= 12 (every graph enumerated) and for the
    latent family (given U the G_i are independent: the mean over its fixed draws of U);
    else from the marginals.
    """
    truth = as_graphs(truth)[0]
    n_vars = len(truth)
    if not 0 < n_nuisance < n_vars:
        raise ValueError(f"need between 1 and {n_vars - 1} nuisance variables, got {n_nuisance}")
    nuisance = np.arange(n_vars) >= n_vars - n_nuisance  # [N]
    probs = None
    if n_vars <= 12:
        graphs = all_graphs(n_vars)  # [K, N]
        probs = np.exp(distribution.log_prob(graphs))  # [K]
        free = float(probs[~graphs[:, nuisance].any(axis=1)].sum())
    elif isinstance(distribution, LatentGraphDistribution):
        free = distribution.prob_none(nuisance)
    else:  # independent Bernoullis
        free = float(np.prod(1.0 - distribution.marginals()[nuisance]))
    mode = distribution.mode()
    return {
        "p_true_graph": float(np.exp(distribution.log_prob(truth[None])[0])),
        "p_nuisance_free": free,
        "uniform_true_graph": 2.0**-n_vars,
        "uniform_nuisance_free": 2.0**-n_nuisance,
        "prior_true_graph": float(sparsity_prior(truth[None], sparsity)[0]),
        "prior_nuisance_free": float(sparsity_prior(np.zeros((1, n_nuisance), dtype=np.int8), sparsity)[0]),
        "mode": to_bits(mode),
        "mode_is_true": bool((mode == truth).all()),
        "graph_probs": probs.tolist() if probs is not None and n_vars <= GRAPH_PROBS_MAX_VARS else None,
    }


# --- the variational families (torch) -------------------------------------------------


def _gumbel(shape, generator: torch.Generator) -> torch.Tensor:
    u = torch.rand(shape, generator=generator).clamp(1e-10, 1 - 1e-10)
    return -torch.log(-torch.log(u))


def _binary_concrete(logits: torch.Tensor, tau: float, generator: torch.Generator, hard: bool) -> torch.Tensor:
    """A relaxed Bernoulli(sigmoid(logits)) draw (Gumbel-softmax over {0, 1}); ``hard``: straight-through."""
    u = torch.rand(logits.shape, generator=generator).clamp(1e-10, 1 - 1e-10)
    soft = torch.sigmoid((logits + torch.log(u) - torch.log1p(-u)) / tau)
    if not hard:
        return soft
    return (soft > 0.5).to(soft.dtype) + soft - soft.detach()


def _bernoulli_entropy(logits: torch.Tensor) -> torch.Tensor:
    """H(Bernoulli(sigmoid(logits))), elementwise."""
    p = torch.sigmoid(logits)
    return -(p * nn.functional.logsigmoid(logits) + (1 - p) * nn.functional.logsigmoid(-logits))


class CategoricalQ(nn.Module):
    """q(G) over all 2^N graphs: one logit per row of ``all_graphs(N)``, initialized uniform."""

    def __init__(self, n_vars: int):
        super().__init__()
        self.n_vars = n_vars
        self.logits = nn.Parameter(torch.zeros(2**n_vars))
        self.register_buffer("graphs", torch.as_tensor(all_graphs(n_vars), dtype=torch.float32))  # [K, N]

    def distribution(self) -> Categorical:
        return Categorical(self.logits.detach().double().numpy())


class IndependentQ(nn.Module):
    """q(G) = prod_i Bernoulli(sigmoid(theta_i)), initialized uniform."""

    def __init__(self, n_vars: int):
        super().__init__()
        self.n_vars = n_vars
        self.logits = nn.Parameter(torch.zeros(n_vars))

    def distribution(self) -> NaiveBayes:
        return NaiveBayes(self.logits.detach().double().numpy(), 1.0)


class LatentQ(nn.Module):
    """q(G_i = 1 | U) = sigmoid(g(U))_i, g a 2-layer MLP; and the InfoGAN posterior b(U | G)."""

    def __init__(self, n_vars: int, n_latent: int = 10, hidden: int = 64):
        super().__init__()
        self.n_vars, self.n_latent = n_vars, n_latent
        self.g = nn.Sequential(nn.Linear(n_latent, hidden), nn.ReLU(), nn.Linear(hidden, n_vars))
        self.b = nn.Sequential(nn.Linear(n_vars, hidden), nn.ReLU(), nn.Linear(hidden, 2 * n_latent))

    def init_(self, generator: torch.Generator) -> None:
        seeded_init_(self, generator)
        with torch.no_grad():  # start (nearly) uniform: small output weights, zero bias
            self.g[2].weight.mul_(0.1)
            self.g[2].bias.zero_()

    def log_b(self, u: torch.Tensor, graphs: torch.Tensor) -> torch.Tensor:
        """log b(U | G), a diagonal Gaussian: u [B, M], graphs [B, N] -> [B]."""
        mean, log_std = self.b(graphs).chunk(2, dim=-1)  # [B, M] each
        log_std = log_std.clamp(-5.0, 2.0)
        z = (u - mean) * torch.exp(-log_std)
        return (-0.5 * z**2 - log_std - 0.5 * math.log(2 * math.pi)).sum(dim=-1)

    def distribution(self, n_mc: int = 4096) -> LatentGraphDistribution:
        lin1, lin2 = self.g[0], self.g[2]
        return LatentGraphDistribution(
            lin1.weight.detach().double().numpy(),
            lin1.bias.detach().double().numpy(),
            lin2.weight.detach().double().numpy(),
            lin2.bias.detach().double().numpy(),
            n_mc=n_mc,
        )


def _make_q(variant: str, n_vars: int, config: DiscoveryConfig, generator: torch.Generator) -> nn.Module:
    if variant == "categorical":
        return CategoricalQ(n_vars)
    if variant == "independent":
        return IndependentQ(n_vars)
    q = LatentQ(n_vars, config.n_latent, config.latent_hidden)
    q.init_(generator)
    return q


# --- one step of eq. 4.2 per variant ------------------------------------------------


def _nll(out: torch.Tensor, y: torch.Tensor, discrete: bool, log_std: torch.Tensor | None) -> torch.Tensor:
    """-log pi(A | X, G) per sample: [B, out] -> [B].

    Discrete: the softmax policy's cross-entropy. Continuous: a Gaussian around
    the deterministic action with one learned standard deviation for every
    action dimension, so the likelihood's scale is the data's, not the units'
    (with sigma at its optimum, graphs differ by k/2 log(MSE_G / MSE_G')).
    """
    if discrete:
        return nn.functional.cross_entropy(out, y, reduction="none")
    k = out.shape[-1]
    ls = log_std.clamp(-7.0, 2.0)
    return 0.5 * (((out - y) * torch.exp(-ls)) ** 2).sum(dim=-1) + k * ls + 0.5 * k * math.log(2 * math.pi)


def _objective(
    q: nn.Module,
    model: GraphConditionalMLP,
    x: torch.Tensor,
    y: torch.Tensor,
    config: DiscoveryConfig,
    tau: float,
    generator: torch.Generator,
    log_std: torch.Tensor | None = None,
) -> tuple[torch.Tensor, dict]:
    """The minibatch estimate of eq. 4.2 (to maximize) and its parts.

    Returns (objective, metrics): objective = w * E log pi + E log p(G) + entropy (bound).
    ``log_std``: the Gaussian policy's log standard deviation (continuous actions).
    """
    lam, weight = config.sparsity, config.likelihood_weight
    b = x.shape[0]
    if isinstance(q, CategoricalQ):
        log_q = torch.log_softmax(q.logits, dim=0)  # [K]
        probs = log_q.exp()  # [K]
        sizes = q.graphs.sum(dim=1)  # [K]
        entropy = -(probs * log_q).sum()
        if config.estimator == "exact":
            out = model.forward_graphs(x, q.graphs)  # [K, B, out]
            k = out.shape[0]
            yy = y.unsqueeze(0).expand(k, *y.shape).reshape(k * b, *y.shape[1:])
            losses = _nll(out.reshape(k * b, -1), yy, model.discrete, log_std).reshape(k, b).mean(dim=1)  # [K]
            nll = (probs * losses).sum()
            n_causes = (probs * sizes).sum()
        else:  # straight-through Gumbel-softmax over the 2^N categories, one graph per sample
            scores = (q.logits.unsqueeze(0) + _gumbel((b, len(q.logits)), generator)) / tau  # [B, K]
            soft = torch.softmax(scores, dim=-1)
            hard = nn.functional.one_hot(soft.argmax(dim=-1), soft.shape[-1]).to(soft.dtype)
            onehot = hard + soft - soft.detach()  # [B, K]
            graphs = onehot @ q.graphs  # [B, N]
            nll = _nll(model(x, graphs), y, model.discrete, log_std).mean()
            n_causes = (probs * sizes).sum()  # the prior's expectation in closed form
        bound = entropy
        extra = {}
    else:
        if isinstance(q, IndependentQ):
            logits = q.logits.unsqueeze(0).expand(b, -1)  # [B, N]
            u = None
        else:
            u = torch.randn((b, q.n_latent), generator=generator)  # [B, M]
            logits = q.g(u)  # [B, N]
        graphs = _binary_concrete(logits, tau, generator, hard=config.estimator == "straight-through")  # [B, N]
        nll = _nll(model(x, graphs), y, model.discrete, log_std).mean()
        n_causes = torch.sigmoid(logits).sum(dim=1).mean()  # E sum_i G_i, in closed form given U
        cond_entropy = _bernoulli_entropy(logits).sum(dim=1).mean()  # H(G | U) (exact entropy if independent)
        extra = {}
        if u is None:
            bound = cond_entropy
        else:
            log_b = q.log_b(u, graphs).mean()  # E log b(U | G)
            h_u = 0.5 * q.n_latent * math.log(2 * math.pi * math.e)  # H(U): makes the bound a bound on H(G)
            bound = cond_entropy + h_u + log_b
            extra = {"entropy/conditional": cond_entropy.item(), "entropy/log_b": log_b.item()}
    objective = -weight * nll - lam * n_causes + bound
    if log_std is not None:
        extra["losses/noise_std"] = float(log_std.detach().clamp(-7.0, 2.0).exp())
    metrics = {"losses/nll": nll.item(), "graph/n_causes": n_causes.item(), "entropy/bound": bound.item(), "objective": objective.item(), **extra}
    return objective, metrics


# --- training -----------------------------------------------------------------------


@dataclass
class Discovery:
    """A fitted variational causal discovery: the policy, q(G) and the training log."""

    model: GraphConditionalMLP
    distribution: Categorical | NaiveBayes | LatentGraphDistribution
    config: DiscoveryConfig  # resolved: no "auto" left
    log: list[dict] = field(default_factory=list)
    q_state: dict = field(default_factory=dict)  # the variational parameters (tensors), for saving
    noise_std: float | None = None  # continuous actions: the Gaussian policy's learned sigma

    def marginals(self) -> np.ndarray:
        return self.distribution.marginals()

    def nll_scale(self) -> float:
        """One label's negative log-likelihood per unit of ``policy.action_loss``, up to a constant.

        1 for discrete actions (the loss is the cross-entropy); k / (2 sigma^2) for the
        Gaussian policy over k action dimensions (the loss is their mean squared error).
        """
        if self.noise_std is None:
            return 1.0
        return self.model.n_outputs / (2.0 * self.noise_std**2)


def fit_discovery(
    states: np.ndarray,
    actions: np.ndarray,
    *,
    discrete: bool,
    n_actions: int,
    config: DiscoveryConfig,
    seed: int,
) -> Discovery:
    """Maximize eq. 4.2 over the policy f([X * G, G]) and q(G) jointly, from demonstrations alone.

    states: [n, N] float (the confounded state); actions: [n] int (discrete) or
    [n, k] float; n_actions: number of discrete actions, or the action
    dimension k. The policy is built and normalized as in ``bc.train_bc``.
    """
    if len(states) == 0:
        raise ValueError("variational causal discovery needs at least one demonstration")
    x = torch.as_tensor(np.asarray(states, dtype=np.float32))  # [n, N]
    y = torch.tensor(np.asarray(actions), dtype=torch.long if discrete else torch.float32)
    n, n_vars = x.shape
    config = config.resolve(n_vars)
    generator = torch.Generator().manual_seed(seed)
    model = imitator_for(x, n_actions, discrete=discrete, hidden=config.hidden, n_layers=config.n_layers, generator=generator)
    q = _make_q(config.variant, n_vars, config, generator)
    policy_opt = torch.optim.Adam(model.parameters(), lr=config.learning_rate)
    q_opt = torch.optim.Adam(q.parameters(), lr=config.graph_learning_rate)
    log_std = None if discrete else nn.Parameter(torch.zeros(()))  # the Gaussian policy's log sigma
    batch = min(config.batch_size, n)
    log: list[dict] = []
    model.train()

    # 1. Warm-up: the policy alone, one uniform graph per sample (eq. 4.1).
    for step in range(config.warmup_steps):
        idx = torch.randint(0, n, (batch,), generator=generator)
        graph = torch.randint(0, 2, (batch, n_vars), generator=generator).float()  # [B, N]
        loss = action_loss(model(x[idx], graph), y[idx], discrete)
        policy_opt.zero_grad(set_to_none=True)
        loss.backward()
        policy_opt.step()
        if (step + 1) % config.log_every == 0:
            log.append({"phase": "warmup", "step": step + 1, "losses/bc": loss.item()})

    # 2. Joint: ascend eq. 4.2 in the policy and in q(G). Continuous actions: sigma starts at the
    # warm-up's root-mean-square error and is learned with the policy.
    if log_std is not None:
        with torch.no_grad():
            if config.warmup_steps:
                log_std.fill_(0.5 * math.log(max(loss.item(), 1e-12)))
        policy_opt.add_param_group({"params": [log_std]})
    for step in range(config.steps):
        tau = config.tau(step)
        idx = torch.randint(0, n, (batch,), generator=generator)
        objective, metrics = _objective(q, model, x[idx], y[idx], config, tau, generator, log_std)
        policy_opt.zero_grad(set_to_none=True)
        q_opt.zero_grad(set_to_none=True)
        (-objective).backward()
        policy_opt.step()
        q_opt.step()
        if (step + 1) % config.log_every == 0 or step + 1 == config.steps:
            with torch.no_grad():
                marg = _marginals_now(q)
            log.append({"phase": "joint", "step": config.warmup_steps + step + 1, "tau": tau, **metrics,
                        "graph/marginals": [float(m) for m in marg]})
    model.eval()
    q_state = {k: v.detach().clone() for k, v in q.state_dict().items()}
    noise_std = None if log_std is None else float(log_std.detach().clamp(-7.0, 2.0).exp())
    return Discovery(model=model, distribution=q.distribution(), config=config, log=log, q_state=q_state, noise_std=noise_std)


def _marginals_now(q: nn.Module) -> np.ndarray:
    if isinstance(q, CategoricalQ):
        return (torch.softmax(q.logits, 0) @ q.graphs).numpy()
    if isinstance(q, IndependentQ):
        return torch.sigmoid(q.logits).numpy()
    gen = torch.Generator().manual_seed(0)
    return torch.sigmoid(q.g(torch.randn((1024, q.n_latent), generator=gen))).mean(0).numpy()


# --- files ----------------------------------------------------------------------------


def save_discovery(result: Discovery, path) -> None:
    """One ``.pt`` of plain values and tensors: the config, policy and q(G) state dicts, the log. Atomic."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    blob = {
        "format": FORMAT,
        "config": result.config.to_dict(),
        "policy_config": result.model.config(),
        "policy_state": result.model.state_dict(),
        "q_state": result.q_state,
        "n_vars": result.model.n_vars,
        "log": result.log,
        "noise_std": result.noise_std,
    }
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    os.close(fd)
    try:
        torch.save(blob, tmp)
        os.chmod(tmp, 0o644)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def load_discovery(path) -> Discovery:
    """Read a file written by :func:`save_discovery` (``weights_only``: tensors and plain values, never code)."""
    try:
        blob = torch.load(path, map_location="cpu", weights_only=True)
    except FileNotFoundError:
        raise
    except Exception as err:  # truncated or foreign files
        raise ValueError(f"{path}: not a readable discovery file ({type(err).__name__}: {err}); delete it and refit") from err
    if not isinstance(blob, dict) or blob.get("format") != FORMAT:
        raise ValueError(f"{path}: not a discovery file (expected format {FORMAT!r}); delete it and refit")
    config = DiscoveryConfig(**blob["config"])
    model = GraphConditionalMLP(**blob["policy_config"])
    model.load_state_dict(blob["policy_state"])
    model.eval()
    n_vars = int(blob["n_vars"])
    q = _make_q(config.variant, n_vars, config, torch.Generator().manual_seed(0))
    q.load_state_dict(blob["q_state"])
    return Discovery(
        model=model, distribution=q.distribution(), config=config, log=list(blob["log"]), q_state=blob["q_state"],
        noise_std=blob.get("noise_std"),
    )
