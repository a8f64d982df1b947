"""Keypoints: a frame's objects as (x, y) numbers, the keypoint encoder of ``FrameVAE(encoder="keypoints")``.

A feature map that peaks on an object gives, through a spatial soft-argmax, that object's position as
a number linear in it by construction (the deep spatial autoencoder's bottleneck, Finn et al. 2016;
KeyNet, Transporter). ``causalcore.representation.vae`` takes these points as its first latents.
"""

from __future__ import annotations

import torch
from torch import nn

KEYPOINT_GRID = 32  # the keypoint network's feature maps: 32x32 (a 64x64 view is halved once first)


def spatial_soft_argmax(logits: torch.Tensor) -> torch.Tensor:
    """Per channel, the expected (x, y) under the softmax over its pixels: [B, C, H, W] -> [B, C, 2], each in [-1, 1].

    The deep spatial autoencoder's bottleneck (Finn et al. 2016): a feature map that peaks on an object
    gives that object's position as a number, linear in it by construction (pixel centres at
    linspace(-1, 1), as in :func:`_coordinates`).
    """
    b, c, h, w = logits.shape
    p = torch.softmax(logits.flatten(2), dim=-1).view(b, c, h, w)  # [B, C, H, W], each channel sums to 1
    x = (p.sum(dim=2) * torch.linspace(-1.0, 1.0, w)).sum(dim=-1)  # [B, C]: the column marginal's mean
    y = (p.sum(dim=3) * torch.linspace(-1.0, 1.0, h)).sum(dim=-1)  # [B, C]: the row marginal's mean
    return torch.stack([x, y], dim=-1)


class KeypointNet(nn.Module):
    """Each frame alone -> ``keypoints`` (x, y) points: convolutions to 32x32 feature maps, one spatial soft-argmax per map.

    The same network reads both frames of a state, so point k of the older frame is where point k
    of the newer one was (the ball then, the ball now). ``motion``: each frame is read beside the state's
    |difference| (the same for both), where what sits still (walls, score, digit) is dark, so that a map
    can peak on what moves rather than on the brightest static edge.
    """

    def __init__(self, size: int, keypoints: int, channels: int, motion: bool = False):
        super().__init__()
        self.motion = bool(motion)
        inputs = 1 + int(self.motion)
        first = nn.Conv2d(inputs, channels, 4, stride=2, padding=1) if size == 2 * KEYPOINT_GRID else nn.Conv2d(inputs, channels, 3, padding=1)
        self.net = nn.Sequential(
            first, nn.ReLU(),  # [B*2, c, 32, 32]
            nn.Conv2d(channels, channels, 3, padding=1), nn.ReLU(),  # [B*2, c, 32, 32]
            nn.Conv2d(channels, channels, 3, padding=1), nn.ReLU(),  # [B*2, c, 32, 32]
            nn.Conv2d(channels, keypoints, 1),  # [B*2, K, 32, 32] logits of where each point is
        )  # fmt: skip

    def forward(self, frames: torch.Tensor) -> torch.Tensor:
        """frames [B, 2, S, S] in [0, 1] -> points [B, 2 * K * 2]: frame, then point, then (x, y)."""
        b, f, s, _ = frames.shape
        x = frames.reshape(b * f, 1, s, s)  # [B*2, 1, S, S]
        if self.motion:
            diff = (frames[:, 1:] - frames[:, :1]).abs().repeat_interleave(f, dim=0)  # [B*2, 1, S, S]
            x = torch.cat([x, diff], dim=1)
        points = spatial_soft_argmax(self.net(x))  # [B*2, K, 2]
        return points.reshape(b, -1)
