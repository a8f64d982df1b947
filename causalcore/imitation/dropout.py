"""The dropout baseline (Bansal et al. 2018; thesis chapter 5).

A policy trained with random input masks (the graph-conditional f([X * G, G])
on uniformly drawn graphs, eq. 4.1) that acts with every variable a cause: the
all-ones graph. It spends no budget; whether the masks alone remove the
copycat shortcut is what its row measures.
"""

from __future__ import annotations

import numpy as np

from causalcore.imitation.graph_conditional import GraphConditionalMLP, GraphPolicy


def dropout_graph(n_vars: int) -> np.ndarray:
    """The graph dropout acts with: every variable a cause, int8 [N]."""
    if n_vars <= 0:
        raise ValueError(f"the number of state variables must be positive, got {n_vars}")
    return np.ones(n_vars, dtype=np.int8)


def dropout_policy(model: GraphConditionalMLP) -> GraphPolicy:
    """The batched act function of the dropout baseline."""
    return GraphPolicy(model, dropout_graph(model.n_vars))
