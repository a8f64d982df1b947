"""Seeded initialization: PyTorch's default init of every layer, drawn from a ``torch.Generator``.

The global seed is shared by every thread of a Prefect run; a generator passed
in keeps each network's weights a function of its own seed alone.
"""

from __future__ import annotations

import math

import torch
from torch import nn


def seeded_init_(module: nn.Module, generator: torch.Generator) -> None:
    """Re-initialize the (transposed) convolutions and linear layers of ``module`` as PyTorch does, from ``generator``."""
    for layer in module.modules():
        if isinstance(layer, nn.Conv2d | nn.ConvTranspose2d | nn.Linear):
            nn.init.kaiming_uniform_(layer.weight, a=math.sqrt(5), generator=generator)
            if layer.bias is None:  # a layer without a bias (the graph-conditional MLP's bilinear term)
                continue
            fan_in, _ = nn.init._calculate_fan_in_and_fan_out(layer.weight)
            bound = 1 / math.sqrt(fan_in)
            nn.init.uniform_(layer.bias, -bound, bound, generator=generator)
