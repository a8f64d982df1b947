"""Scoring causal graphs on labelled states: the loss of every graph's policy, in batched passes.

The one graph-scoring function (``graph_sample_losses``): Algorithm 1 takes the
argmin over graphs of the mean loss on the expert's labels (``expert_query``),
Algorithm 2 regresses it on the graphs, and variational discovery's exact
estimator (eq. 4.2) trains through it; all of them read it from here.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import torch

from causalcore.imitation.graph_conditional import GraphConditionalMLP
from causalcore.imitation.losses import action_loss
from causalcore.search.graphs import as_graphs


def graph_sample_losses(
    model: GraphConditionalMLP,
    x: torch.Tensor,
    y: torch.Tensor,
    graphs: torch.Tensor,
    loss: Callable[[torch.Tensor, torch.Tensor], torch.Tensor],
    max_rows: int = 1 << 18,
) -> torch.Tensor:
    """``loss(pi_G(s), a)`` for every graph and labelled state: [K, Q], graphs taken ``max_rows // Q`` at a time.

    The one place a graph's policy is scored on labelled states: the searches call it without
    gradients (``graph_losses``), variational discovery's exact estimator trains through it with
    its Gaussian likelihood. ``x`` [Q, N], ``y`` [Q] or [Q, k], ``graphs`` [K, N]; ``loss`` maps
    [R, out] outputs and [R, ...] targets to [R] per-sample losses.
    """
    q = len(x)
    per_chunk = max(1, max_rows // q)
    parts = []
    for i in range(0, len(graphs), per_chunk):
        out = model.forward_graphs(x, graphs[i : i + per_chunk])  # [k_chunk, Q, out]
        kc = out.shape[0]
        yy = y.unsqueeze(0).expand(kc, *y.shape).reshape(kc * q, *y.shape[1:])  # [k_chunk*Q, ...]
        parts.append(loss(out.reshape(kc * q, -1), yy).reshape(kc, q))
    return torch.cat(parts, dim=0)  # [K, Q]


@torch.no_grad()
def _losses(model: GraphConditionalMLP, states, actions, graphs, max_rows: int, label_noise: float) -> torch.Tensor:
    """``action_loss`` of every graph's policy on labelled states given as arrays: [K, Q]."""
    x = torch.as_tensor(np.asarray(states, dtype=np.float32))  # [Q, N]
    g = torch.as_tensor(as_graphs(graphs, model.n_vars).astype(np.float32))  # [K, N]
    if model.discrete:
        y = torch.as_tensor(np.asarray(actions).reshape(-1), dtype=torch.long)  # [Q]
    else:
        y = torch.as_tensor(np.asarray(actions, dtype=np.float32).reshape(len(x), -1))  # [Q, k]

    def loss(out: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
        return action_loss(out, target, model.discrete, reduction="none", label_noise=label_noise)

    return graph_sample_losses(model, x, y, g, loss, max_rows)


def per_sample_graph_losses(
    model: GraphConditionalMLP, states, actions, graphs, *, max_rows: int = 1 << 18, label_noise: float = 0.0
) -> np.ndarray:
    """l(pi_G(s), a) for every graph and labelled state: [K, Q] (``label_noise``: see ``losses.action_loss``)."""
    return _losses(model, states, actions, graphs, max_rows, label_noise).numpy()


def graph_losses(
    model: GraphConditionalMLP, states, actions, graphs, *, max_rows: int = 1 << 18, label_noise: float = 0.0
) -> np.ndarray:
    """The mean loss of every graph's policy on a labelled data set: [K]."""
    return _losses(model, states, actions, graphs, max_rows, label_noise).mean(dim=1).numpy()
