"""The variational families q(G) of variational causal discovery (eq. 4.2), as modules and as distributions.

``CategoricalQ`` (one logit per graph), ``IndependentQ`` (a product of
Bernoullis) and ``LatentQ`` (q(G) = ∫ prod_i q(G_i | U) q(U) dU with an
InfoGAN posterior b(U | G)) are trained by ``causalcore.search.discovery``;
their ``distribution()`` is a ``causalcore.search.graphs`` distribution
(``LatentGraphDistribution`` for the latent family).
"""

from __future__ import annotations

import math

import numpy as np
import torch
from torch import nn

from causalcore.imitation.init import seeded_init_
from causalcore.search.graphs import Categorical, NaiveBayes, all_graphs, as_graphs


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
