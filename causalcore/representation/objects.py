"""Pong's objects read off its frames: causal variables that are the game's objects, without a VAE (thesis 4.4).

The VAE's latents blur Pong's ball and paddles and spread the drawn digit over
every latent (docs/representation.md), so no search over them can win. This
reader is the other kind of representation, hand-built from the game's
layout as OCAtari's "vision" extraction is: on the max-pooled 32x32 frames
(``causalcore.envs.frame_views``: the ball keeps its full brightness) each
object is the brightness-weighted centroid of the pixels that differ from
Pong's background grey within the object's own region, and the digit of the
previous action is read back from the corner patch it is drawn in
(``causalcore.envs.digits``). Nothing is learned; the constants below were
measured on the shipped expert's frames (30,000 states of seed 0's pool).

Variables, per frame of a state (previous, then current): ball x, ball y,
ball present (0/1; between points there is no ball, and its coordinates are
then 0), player paddle y, enemy paddle y; then one variable for the digit.
Coordinates are in [-1, 1] over the 32-pixel frame. The digit is
(a + 1) / n_actions for a drawn action a, 0 where none is drawn (the original
setting), so the previous action is one variable, and the true graph keeps
the ten object variables and drops the digit.

The reader is a ``torch.nn.Module`` with the VAE's encoding interface
(``state_shape``, ``latent_dim``, ``size``, ``encode``), so
``causalcore.representation.vae.encode`` and the latent policy run over it unchanged.
"""

from __future__ import annotations

import numpy as np
import torch

from causalcore.envs.digits import patch_shape, patches

OBJECTS_KIND = "pong-objects"
VIEW = (32, "max")  # the frames the reader reads: 84x84 max-pooled to 32x32
SIZE = VIEW[0]

BACKGROUND = 87  # Pong's field grey in the 84x84 grayscale frames (the commonest pixel value)
FIELD_ROWS = (6, 29)  # rows between the score band with the top wall (0-5) and the bottom wall (29-31)
PLAYER_COLUMNS = (27, 29)  # the player's paddle (right), including its anti-aliased left edge
ENEMY_COLUMNS = (2, 5)  # the enemy's paddle (left)
# A paddle is 147-148 grey, up to 163 where max-pooling meets its anti-aliased edge; in a paddle's columns only
# pixels brighter than this are the ball (a ball pixel the paddle's columns dim below it is lost for that step).
BALL_IN_PADDLE_LEVEL = 200
BALL_MIN_WEIGHT = 20.0  # the least summed brightness above the background that is a ball (a sprite edge is less)

FRAME_VARIABLES = ("ball_x", "ball_y", "ball_present", "player_y", "enemy_y")
N_FRAMES = 2


def variable_names() -> tuple[str, ...]:
    """The reader's variables in order: each frame's objects (``prev_`` for the state's first frame), then ``digit``."""
    return tuple(f"prev_{v}" for v in FRAME_VARIABLES) + FRAME_VARIABLES + ("digit",)


def _coordinate(pixels: torch.Tensor) -> torch.Tensor:
    """A pixel index in [0, SIZE - 1] as a coordinate in [-1, 1]."""
    return pixels / ((SIZE - 1) / 2) - 1


def read_frame_objects(frames: torch.Tensor) -> torch.Tensor:
    """frames: uint8 [B, 32, 32] max-pooled Pong frames -> float32 [B, 5] (``FRAME_VARIABLES``)."""
    top, bottom = FIELD_ROWS
    field = (frames[:, top:bottom].float() - BACKGROUND).clamp(min=0)  # [B, R, 32] brightness above the grey
    rows = torch.arange(top, bottom, dtype=torch.float32)  # [R]
    cols = torch.arange(SIZE, dtype=torch.float32)  # [32]

    def paddle_y(band: tuple[int, int]) -> torch.Tensor:
        pixels = field[:, :, band[0] : band[1]]
        w = torch.where(pixels <= BALL_IN_PADDLE_LEVEL - BACKGROUND, pixels, torch.zeros_like(pixels)).sum(dim=2)  # [B, R]: not the ball
        total = w.sum(dim=1)
        y = (w * rows).sum(dim=1) / total.clamp(min=1e-6)
        return torch.where(total > 0, _coordinate(y), torch.zeros_like(y))  # no paddle drawn: the centre

    ball = field.clone()
    for lo, hi in (PLAYER_COLUMNS, ENEMY_COLUMNS):  # in a paddle's columns only what is brighter than a paddle
        band = ball[:, :, lo:hi]
        ball[:, :, lo:hi] = torch.where(band > BALL_IN_PADDLE_LEVEL - BACKGROUND, band, torch.zeros_like(band))
    weight = ball.sum(dim=(1, 2))  # [B]
    present = weight > BALL_MIN_WEIGHT
    x = (ball.sum(dim=1) * cols).sum(dim=1) / weight.clamp(min=1e-6)
    y = (ball.sum(dim=2) * rows).sum(dim=1) / weight.clamp(min=1e-6)
    zero = torch.zeros_like(x)
    return torch.stack([
        torch.where(present, _coordinate(x), zero),
        torch.where(present, _coordinate(y), zero),
        present.float(),
        paddle_y(PLAYER_COLUMNS),
        paddle_y(ENEMY_COLUMNS),
    ], dim=1)  # fmt: skip


def read_digit(frames: torch.Tensor, n_actions: int) -> torch.Tensor:
    """frames: uint8 [B, H, W] -> float32 [B]: (a + 1) / n_actions where the corner shows action a's patch exactly, else 0."""
    # digits.read_action's exact match, batched (it reads one frame); moving this there would re-key every Atari cache.
    rows, cols = patch_shape(n_actions)
    corner = frames[:, :rows, :cols]  # [B, rows, cols]
    table = torch.from_numpy(patches(n_actions))  # [A, rows, cols]
    exact = (corner[:, None] == table[None]).flatten(2).all(dim=2)  # [B, A]
    drawn = exact.any(dim=1)
    action = exact.float().argmax(dim=1)
    return torch.where(drawn, (action + 1).float() / n_actions, torch.zeros(len(frames)))


class PongObjects(torch.nn.Module):
    """The reader as a representation: uint8 states [B, 2, 32, 32] (max-pooled, digit drawn or not) -> [B, 11] variables.

    ``encode`` returns (variables, zeros) like the VAE's (mean, log-variance), so the
    library's encoders and latent policies take it in the VAE's place. It has no weights.
    """

    kind = OBJECTS_KIND
    size = SIZE
    state_shape = (N_FRAMES, SIZE, SIZE)

    def __init__(self, n_actions: int):
        super().__init__()
        patch_shape(n_actions)  # checks the range
        self.n_actions = n_actions
        self.latent_dim = len(variable_names())

    @torch.no_grad()
    def encode(self, frames: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        if tuple(frames.shape[1:]) != self.state_shape:
            raise ValueError(f"the Pong object reader takes states {list(self.state_shape)}, got {list(frames.shape[1:])}")
        frames = torch.as_tensor(frames)
        objects = [read_frame_objects(frames[:, k]) for k in range(N_FRAMES)]  # 2 x [B, 5]
        z = torch.cat([*objects, read_digit(frames[:, -1], self.n_actions)[:, None]], dim=1)
        return z, torch.zeros_like(z)

    def config(self) -> dict:
        return {"kind": OBJECTS_KIND, "n_actions": self.n_actions}

    @classmethod
    def from_config(cls, config: dict) -> PongObjects:
        if config.get("kind") != OBJECTS_KIND:
            raise ValueError(f"not an object reader's config (kind {config.get('kind')!r})")
        return cls(int(config["n_actions"]))


def true_object_graph() -> np.ndarray:
    """The graph that keeps every object variable and drops the digit: [11] of 0/1."""
    return np.array([name != "digit" for name in variable_names()], dtype=np.float32)
