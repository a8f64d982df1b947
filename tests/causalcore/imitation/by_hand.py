"""Independent forward passes of the graph-conditional MLP, in numpy, for the imitation tests."""

import numpy as np
import torch

from causalcore.imitation.graph_conditional import GraphConditionalMLP


def numpy_forward(model: GraphConditionalMLP, x: np.ndarray, graph: np.ndarray, film: np.ndarray | None = None) -> np.ndarray:
    """f([X * G, G]) by hand: standardize, mask, concatenate the mask, ReLU layers; ``film`` [B, 2, L, H]: each hidden
    layer's ReLU output times (1 + gamma) plus beta."""
    z = (x - model.obs_mean.numpy()) / model.obs_std.numpy()
    h = np.concatenate([z * graph, np.broadcast_to(graph, z.shape)], axis=1)
    linears = [m for m in model.net if isinstance(m, torch.nn.Linear)]
    for i, layer in enumerate(linears):
        h = h @ layer.weight.detach().numpy().T + layer.bias.detach().numpy()
        if i < len(linears) - 1:
            h = np.maximum(h, 0.0)
            if film is not None:
                h = h * (1.0 + film[:, 0, i]) + film[:, 1, i]
    return h
