"""The imitation losses: one action's loss, and a policy's mean loss on a data set.

Discrete actions: cross-entropy of the softmax policy (optionally under label
noise); continuous actions: squared error averaged over the action dimensions.
"""

from __future__ import annotations

import math

import numpy as np
import torch
from torch import nn

from causalcore.imitation.graph_conditional import GraphConditionalMLP


def action_loss(
    output: torch.Tensor, target: torch.Tensor, discrete: bool, reduction: str = "mean", label_noise: float = 0.0
) -> torch.Tensor:
    """Cross-entropy (discrete) or squared error averaged over action dims (continuous).

    ``label_noise`` eps (discrete actions only): the negative log-likelihood of labels
    that follow the policy with probability 1 - eps and are uniform otherwise,
    -log((1 - eps) pi(a) + eps / K). One label then costs at most log(K / eps): when
    graphs are scored on states far from the demonstrations, a network that is
    confidently wrong on a few of them would otherwise outweigh many right answers.
    """
    if label_noise:
        if not discrete:
            raise ValueError("label_noise is a model of discrete labels; continuous actions take none")
        if not 0.0 < label_noise < 1.0:
            raise ValueError(f"label_noise must be in [0, 1), got {label_noise}")
        log_p = torch.log_softmax(output, dim=-1).gather(-1, target.unsqueeze(-1)).squeeze(-1)
        floor = torch.full_like(log_p, math.log(label_noise / output.shape[-1]))
        per_sample = -torch.logaddexp(log_p + math.log1p(-label_noise), floor)
        return per_sample.mean() if reduction == "mean" else per_sample
    if discrete:
        return nn.functional.cross_entropy(output, target, reduction=reduction)
    per_sample = ((output - target) ** 2).mean(dim=-1)
    return per_sample.mean() if reduction == "mean" else per_sample


def _targets(actions: np.ndarray, discrete: bool) -> torch.Tensor:
    # A copy: Arrow-backed arrays are read-only, and torch wants to own what it trains on.
    return torch.tensor(np.asarray(actions), dtype=torch.long if discrete else torch.float32)


@torch.no_grad()
def dataset_loss(model: GraphConditionalMLP, states: np.ndarray, actions: np.ndarray, graph: np.ndarray | None = None) -> float:
    """Mean action loss of one graph's policy on a dataset (all-ones graph by default)."""
    x = torch.as_tensor(np.asarray(states, dtype=np.float32))
    g = torch.ones(model.n_vars) if graph is None else torch.as_tensor(np.asarray(graph, dtype=np.float32))
    return float(action_loss(model(x, g), _targets(actions, model.discrete), model.discrete))
