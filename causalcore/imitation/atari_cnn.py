"""The image imitator of chapter 3: a CNN on 32x32 two-frame states, and its batched greedy policy."""

from __future__ import annotations

import numpy as np
import torch
from torch import nn

from causalcore.envs.atari import N_FRAMES, imitator_states
from causalcore.envs.atari_rollout import AtariObs
from causalcore.envs.environments import check_setting
from causalcore.envs.frame_views import IMITATOR_VIEW, check_view


def conv_features(channels: tuple[int, ...]) -> list[nn.Module]:
    """The imitator's four convolutions on [B, 2, 32, 32] frames scaled to [0, 1], flattened to [B, 16 * c4]
    (``AtariCNN``; the graph-conditional CNN over regions, ``causalcore.imitation.region_cnn``, shares them)."""
    c1, c2, c3, c4 = channels
    return [
        nn.Conv2d(N_FRAMES, c1, 3, stride=1, padding=1), nn.ReLU(),  # [B, c1, 32, 32]
        nn.Conv2d(c1, c2, 3, stride=2, padding=1), nn.ReLU(),  # [B, c2, 16, 16]
        nn.Conv2d(c2, c3, 3, stride=2, padding=1), nn.ReLU(),  # [B, c3, 8, 8]
        nn.Conv2d(c3, c4, 3, stride=2, padding=1), nn.ReLU(),  # [B, c4, 4, 4]
        nn.Flatten(),  # [B, 16 * c4]
    ]  # fmt: skip


class AtariCNN(nn.Module):
    """The thesis's "6 layer convolutional neural network" on [2, 32, 32] frames.

    Four 3x3 convolutions (the first at full resolution, so the 3x5 digit's
    single pixels reach the network; then three of stride 2: 32 -> 16 -> 8 -> 4)
    and two linear layers, ReLU between; logits over the game's actions,
    trained with cross-entropy. Input uint8 pixels are scaled to [0, 1].
    """

    kind = "atari-cnn"

    def __init__(self, n_actions: int, *, channels: tuple[int, ...] = (16, 32, 32, 64), hidden: int = 256):
        super().__init__()
        if n_actions <= 1:
            raise ValueError(f"an Atari imitator needs at least 2 actions, got {n_actions}")
        if len(channels) != 4:
            raise ValueError(f"channels must name 4 convolutions, got {channels}")
        self.n_actions, self.channels, self.hidden = n_actions, tuple(channels), hidden
        self.discrete = True
        self.net = nn.Sequential(
            *conv_features(channels),  # [B, 16 * c4]
            nn.Linear(16 * channels[-1], hidden), nn.ReLU(),  # [B, hidden]
            nn.Linear(hidden, n_actions),  # [B, A]
        )  # fmt: skip

    def forward(self, frames: torch.Tensor) -> torch.Tensor:
        """frames: [B, 2, 32, 32] uint8 (or floats in [0, 255]) -> logits [B, A]."""
        x = frames.to(torch.float32) / 255.0  # [B, 2, 32, 32]
        return self.net(x)

    def config(self) -> dict:
        return dict(kind=self.kind, n_actions=self.n_actions, channels=list(self.channels), hidden=self.hidden)

    @classmethod
    def from_config(cls, config: dict) -> AtariCNN:
        return cls(config["n_actions"], channels=tuple(config["channels"]), hidden=config["hidden"])


class ImitatorPolicy:
    """The batched, greedy act function of an imitator on its own 32x32 two-frame state.

    Confounded: the digit drawn is the imitator's *own* previous action (what
    the emulator ran), not the expert's: where their choices part, the
    imitator meets states the demonstrations never showed (ch. 3). ``view``: the
    frames it reads, its own 32x32 area frames or ``AtariObs.view`` (the run must
    carry that view, ``causalcore.envs.frame_views``).
    """

    def __init__(self, model: AtariCNN, setting: str, view: tuple[int, str] = IMITATOR_VIEW):
        check_view(*view)
        self.model, self.setting, self.own_frames = model, check_setting(setting), tuple(view) == IMITATOR_VIEW

    @torch.inference_mode()
    def __call__(self, obs: AtariObs) -> np.ndarray:
        frames = obs.frames if self.own_frames else obs.view  # [B, 2, 32, 32]
        x = imitator_states(torch.from_numpy(frames), torch.from_numpy(obs.prev_action), self.setting, self.model.n_actions)
        return self.model(x).argmax(dim=-1).numpy()  # [B]
