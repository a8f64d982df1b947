"""Scoring causal graphs on labelled states: the loss of every graph's policy, in batched passes.

The one graph-scoring function of the searches: Algorithm 1 takes the argmin
over graphs of the mean loss on the expert's labels (``expert_query``),
Algorithm 2 regresses it on the graphs, and both read it from here.
"""

from __future__ import annotations

import numpy as np
import torch

from causalcore.imitation.graph_conditional import GraphConditionalMLP
from causalcore.imitation.losses import action_loss
from causalcore.search.graphs import as_graphs


@torch.no_grad()
def _losses(model: GraphConditionalMLP, states, actions, graphs, max_rows: int, label_noise: float) -> torch.Tensor:
    """l(pi_G(s), a) for every graph and labelled state: [K, Q], graphs taken ``max_rows // Q`` at a time."""
    x = torch.as_tensor(np.asarray(states, dtype=np.float32))  # [Q, N]
    g = torch.as_tensor(as_graphs(graphs, model.n_vars).astype(np.float32))  # [K, N]
    q = len(x)
    if model.discrete:
        y = torch.as_tensor(np.asarray(actions).reshape(-1), dtype=torch.long)  # [Q]
    else:
        y = torch.as_tensor(np.asarray(actions, dtype=np.float32).reshape(q, -1))  # [Q, k]
    per_chunk = max(1, max_rows // q)
    parts = []
    for i in range(0, len(g), per_chunk):
        out = model.forward_graphs(x, g[i : i + per_chunk])  # [k_chunk, Q, out]
        kc = out.shape[0]
        yy = y.unsqueeze(0).expand(kc, *y.shape).reshape(kc * q, *y.shape[1:])  # [k_chunk*Q, ...]
        loss = action_loss(out.reshape(kc * q, -1), yy, model.discrete, reduction="none", label_noise=label_noise)  # [k_chunk*Q]
        parts.append(loss.reshape(kc, q))
    return torch.cat(parts, dim=0)  # [K, Q]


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
