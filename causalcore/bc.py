"""Behavioural cloning, with a graph drawn per sample (eq. 4.1).

``graphs="all-ones"`` is plain behavioural cloning; ``graphs="uniform"``
trains the graph-conditional policy of chapter 4 on every graph at once.
Training runs in minibatches from one tensor copy of the data, seeded by a
``torch.Generator`` (never the global seed), so the same seed and config give
the same network on the CPU, from any thread.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np
import torch

from causalcore.policy import GraphConditionalMLP, action_loss, imitator_for

GRAPH_SAMPLING = ("all-ones", "uniform")


@dataclass(frozen=True, kw_only=True)
class BCConfig:
    """Hyperparameters of behavioural cloning (the thesis's 4-layer MLP)."""

    hidden: int = 64
    n_layers: int = 4
    learning_rate: float = 1e-3
    weight_decay: float = 0.0
    batch_size: int = 64
    steps: int = 2000
    graphs: str = "all-ones"

    def __post_init__(self) -> None:
        for name in ("hidden", "n_layers", "batch_size", "steps"):
            if getattr(self, name) <= 0:
                raise ValueError(f"BCConfig.{name} must be positive, got {getattr(self, name)}")
        if self.graphs not in GRAPH_SAMPLING:
            raise ValueError(f"BCConfig.graphs must be one of {GRAPH_SAMPLING}, got {self.graphs!r}")

    def to_dict(self) -> dict:
        return asdict(self)


# Per-environment defaults (README, "Protocols"): measured, not tuned per seed.
ENV_DEFAULTS: dict[str, dict] = {
    "mountaincar": dict(steps=500),
    "hopper": dict(hidden=256, steps=5000, batch_size=256),
}


def bc_config(env: str, overrides: dict | None = None) -> BCConfig:
    """The environment's default BC configuration, with ``overrides`` applied."""
    return BCConfig(**{**ENV_DEFAULTS.get(env, {}), **(overrides or {})})


@dataclass(frozen=True)
class BCResult:
    model: GraphConditionalMLP
    train_loss: float
    samples_per_second: float


def _targets(actions: np.ndarray, discrete: bool) -> torch.Tensor:
    # A copy: Arrow-backed arrays are read-only, and torch wants to own what it trains on.
    return torch.tensor(np.asarray(actions), dtype=torch.long if discrete else torch.float32)


def train_bc(
    states: np.ndarray,
    actions: np.ndarray,
    *,
    discrete: bool,
    n_actions: int,
    config: BCConfig,
    seed: int,
) -> BCResult:
    """Fit f([X * G, G]) to expert (state, action) pairs; return the model and train loss.

    states: [n, N] float; actions: [n] int (discrete) or [n, k] float.
    n_actions: number of discrete actions, or the action dimension k.
    """
    import time

    if len(states) == 0:
        raise ValueError("behavioural cloning needs at least one demonstration")
    x = torch.as_tensor(np.asarray(states, dtype=np.float32))  # [n, N]
    y = _targets(actions, discrete)
    n, n_vars = x.shape
    generator = torch.Generator().manual_seed(seed)
    model = imitator_for(x, n_actions, discrete=discrete, hidden=config.hidden, n_layers=config.n_layers, generator=generator)
    optimizer = torch.optim.Adam(model.parameters(), lr=config.learning_rate, weight_decay=config.weight_decay)
    ones = torch.ones(n_vars)
    batch = min(config.batch_size, n)
    start = time.perf_counter()
    model.train()
    for _ in range(config.steps):
        idx = torch.randint(0, n, (batch,), generator=generator)
        if config.graphs == "uniform":
            graph = torch.randint(0, 2, (batch, n_vars), generator=generator).float()  # [B, N]
        else:
            graph = ones
        loss = action_loss(model(x[idx], graph), y[idx], discrete)
        optimizer.zero_grad(set_to_none=True)
        loss.backward()
        optimizer.step()
    elapsed = time.perf_counter() - start
    model.eval()
    train_loss = dataset_loss(model, states, actions)
    return BCResult(model=model, train_loss=train_loss, samples_per_second=config.steps * batch / max(elapsed, 1e-9))


@torch.no_grad()
def dataset_loss(model: GraphConditionalMLP, states: np.ndarray, actions: np.ndarray, graph: np.ndarray | None = None) -> float:
    """Mean action loss of one graph's policy on a dataset (all-ones graph by default)."""
    x = torch.as_tensor(np.asarray(states, dtype=np.float32))
    g = torch.ones(model.n_vars) if graph is None else torch.as_tensor(np.asarray(graph, dtype=np.float32))
    return float(action_loss(model(x, g), _targets(actions, model.discrete), model.discrete))


@torch.no_grad()
def graph_losses(
    model: GraphConditionalMLP, states: np.ndarray, actions: np.ndarray, graphs: np.ndarray, *, label_noise: float = 0.0
) -> np.ndarray:
    """The loss of every graph's policy on a dataset, in one batched pass: [K] (``label_noise``: see ``action_loss``)."""
    x = torch.as_tensor(np.asarray(states, dtype=np.float32))  # [B, N]
    g = torch.as_tensor(np.asarray(graphs, dtype=np.float32))  # [K, N]
    out = model.forward_graphs(x, g)  # [K, B, out]
    k, b = out.shape[:2]
    y = _targets(actions, model.discrete)
    y = y.unsqueeze(0).expand(k, *y.shape).reshape(k * b, *y.shape[1:])
    per_sample = action_loss(out.reshape(k * b, -1), y, model.discrete, reduction="none", label_noise=label_noise)
    return per_sample.reshape(k, b).mean(dim=1).numpy()
