"""Imitator files: a graph-conditional MLP, an Atari CNN or Pong's region network as its config and state dict, written atomically.

Loaded with ``weights_only=True``: a policy file holds tensors and plain values, never code.
"""

from __future__ import annotations

import torch

from causalcore.data.atomic import atomic_path
from causalcore.imitation.atari_cnn import AtariCNN
from causalcore.imitation.bc import Imitator
from causalcore.imitation.graph_conditional import GraphConditionalMLP
from causalcore.imitation.region_cnn import RegionGraphCNN


def save_policy(model: Imitator, path) -> None:
    """Save atomically (a temporary file, then a rename): a reader, or a concurrent sweep, sees a whole file or none."""
    with atomic_path(path) as tmp:
        torch.save({"config": model.config(), "state_dict": model.state_dict()}, tmp)


def load_policy(path) -> Imitator:
    """The imitator saved at ``path``: the CNN or the region network where its config's ``kind`` names one, else the MLP."""
    blob = torch.load(path, map_location="cpu", weights_only=True)
    kind = blob["config"].get("kind")
    if kind in (AtariCNN.kind, RegionGraphCNN.kind):
        model = (AtariCNN if kind == AtariCNN.kind else RegionGraphCNN).from_config(blob["config"])
    else:
        model = GraphConditionalMLP(**blob["config"])
    model.load_state_dict(blob["state_dict"])
    model.eval()
    return model
