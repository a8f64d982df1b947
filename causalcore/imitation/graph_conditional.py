"""The graph-conditional imitator f([X * G, G]) of eq. 4.1.

One network serves every causal graph G (a binary mask over the N state
variables): masked variables are set to zero after standardization, that is to
their demonstration mean, and the mask itself is an input so the network knows
which variables it may use. Plain behavioural cloning is the all-ones graph.

Discrete actions: logits of a softmax policy, trained with cross-entropy.
Continuous actions: a deterministic action, trained with mean squared error.
"""

from __future__ import annotations

import numpy as np
import torch
from torch import nn

from causalcore.imitation.init import seeded_init_


class GraphConditionalMLP(nn.Module):
    """An MLP of ``n_layers`` linear layers on [X * G, G] (the thesis's 4-layer MLP)."""

    def __init__(
        self,
        n_vars: int,
        n_outputs: int,
        *,
        discrete: bool,
        hidden: int = 64,
        n_layers: int = 4,
        obs_mean: np.ndarray | None = None,
        obs_std: np.ndarray | None = None,
    ):
        super().__init__()
        if n_layers < 2:
            raise ValueError(f"n_layers must be at least 2, got {n_layers}")
        self.n_vars, self.n_outputs, self.discrete = n_vars, n_outputs, discrete
        sizes = [2 * n_vars] + [hidden] * (n_layers - 1)
        layers: list[nn.Module] = []
        for fan_in, fan_out in zip(sizes[:-1], sizes[1:], strict=True):
            layers += [nn.Linear(fan_in, fan_out), nn.ReLU()]
        layers.append(nn.Linear(sizes[-1], n_outputs))
        self.net = nn.Sequential(*layers)
        mean = torch.zeros(n_vars) if obs_mean is None else torch.as_tensor(obs_mean, dtype=torch.float32)
        std = torch.ones(n_vars) if obs_std is None else torch.as_tensor(obs_std, dtype=torch.float32)
        self.register_buffer("obs_mean", mean)
        self.register_buffer("obs_std", std.clamp_min(1e-6))

    def forward(self, x: torch.Tensor, graph: torch.Tensor) -> torch.Tensor:
        """x: [B, N] raw states; graph: [B, N] or [N] in {0, 1} -> [B, n_outputs]."""
        z = (x - self.obs_mean) / self.obs_std  # [B, N]
        graph = graph.to(z.dtype).expand_as(z)  # [B, N]
        return self.net(torch.cat([z * graph, graph], dim=-1))

    def forward_graphs(self, x: torch.Tensor, graphs: torch.Tensor) -> torch.Tensor:
        """Every graph on every state in one pass: x [B, N], graphs [K, N] -> [K, B, n_outputs]."""
        k, b = graphs.shape[0], x.shape[0]
        xs = x.unsqueeze(0).expand(k, b, -1).reshape(k * b, -1)  # [K*B, N]
        gs = graphs.unsqueeze(1).expand(k, b, -1).reshape(k * b, -1)  # [K*B, N]
        return self.forward(xs, gs).reshape(k, b, -1)

    def config(self) -> dict:
        hidden = self.net[0].out_features
        n_layers = sum(isinstance(m, nn.Linear) for m in self.net)
        return dict(n_vars=self.n_vars, n_outputs=self.n_outputs, discrete=self.discrete, hidden=hidden, n_layers=n_layers)


def imitator_for(
    x: torch.Tensor, n_outputs: int, *, discrete: bool, hidden: int, n_layers: int, generator: torch.Generator
) -> GraphConditionalMLP:
    """A fresh f([X * G, G]) for states ``x`` [n, N]: inputs standardized by their statistics,
    weights drawn from ``generator`` (behavioural cloning and causal discovery share it)."""
    model = GraphConditionalMLP(
        x.shape[1],
        n_outputs,
        discrete=discrete,
        hidden=hidden,
        n_layers=n_layers,
        obs_mean=x.mean(0).numpy(),
        obs_std=x.std(0).numpy() if len(x) > 1 else None,
    )
    seeded_init_(model, generator)
    return model


class GraphPolicy:
    """The batched act function of one graph's policy: pi_G(obs) -> actions."""

    def __init__(self, model: GraphConditionalMLP, graph: np.ndarray | None = None):
        self.model = model
        ones = np.ones(model.n_vars, dtype=np.float32)
        self.graph = torch.as_tensor(ones if graph is None else np.asarray(graph, dtype=np.float32))

    @torch.no_grad()
    def __call__(self, obs: np.ndarray) -> np.ndarray:
        out = self.model(torch.as_tensor(np.asarray(obs, dtype=np.float32)), self.graph)
        if self.model.discrete:
            return out.argmax(dim=-1).numpy()
        return out.numpy()
