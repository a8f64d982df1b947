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
the learned distribution through the ``causalcore.search.graphs`` interface
(``sample``, ``log_prob``, ``mode``, ``marginals``: a ``graphs.Categorical``,
a ``graphs.NaiveBayes`` or a :class:`LatentGraphDistribution`) and a training
log; :func:`save_discovery` / :func:`load_discovery` store it as one ``.pt``
file of plain values and tensors (loaded with ``weights_only=True``).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field, replace

import numpy as np
import torch
from torch import nn

from causalcore.imitation.bc import fit_minibatches
from causalcore.imitation.graph_conditional import GraphConditionalMLP, imitator_for
from causalcore.imitation.losses import action_loss
from causalcore.search.discovery_q import (
    CategoricalQ,
    IndependentQ,
    LatentGraphDistribution,
    LatentQ,
    _bernoulli_entropy,
    _binary_concrete,
    _gumbel,
)
from causalcore.search.graph_losses import graph_sample_losses
from causalcore.search.graphs import Categorical, NaiveBayes

VARIANTS = ("categorical", "latent", "independent")
ESTIMATORS = ("exact", "gumbel", "straight-through", "relaxed")
CATEGORICAL_MAX_VARS = 10  # 2^10 graphs a minibatch is the most the exact expectation should afford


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


def discovery_label(variant: str, likelihood_weight: float, sparsity: float) -> str:
    """A short name of the q(G) a disc-intervention run used, e.g. "latent-w20-l0.5": its rows say which."""
    return f"{variant}-w{likelihood_weight:g}-l{sparsity:g}"


# --- the variational families (torch) -------------------------------------------------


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
            def nll_of(out: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
                return _nll(out, target, model.discrete, log_std)

            # Every graph in one pass (max_rows: no chunks), as the expectation is taken over all of them.
            losses = graph_sample_losses(model, x, y, q.graphs, nll_of, max_rows=len(q.graphs) * b).mean(dim=1)  # [K]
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
    def warmup_loss(idx: torch.Tensor) -> torch.Tensor:
        graph = torch.randint(0, 2, (len(idx), n_vars), generator=generator).float()  # [B, N]
        return action_loss(model(x[idx], graph), y[idx], discrete)

    def log_warmup(step: int, loss: torch.Tensor) -> None:
        if (step + 1) % config.log_every == 0:
            log.append({"phase": "warmup", "step": step + 1, "losses/bc": loss.item()})

    loss = fit_minibatches(
        policy_opt, n, steps=config.warmup_steps, batch_size=batch, generator=generator, loss=warmup_loss, on_step=log_warmup
    )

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
