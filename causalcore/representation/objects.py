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

The causal variables are the game's objects, each a group of numbers (one
graph bit masks a whole object, as ``causalcore.data.variables`` groups a
user's dimensions): the ball, the player's paddle, the enemy's paddle, the
score, and the digit. Per frame of a state (previous, then current): the
ball's x, y, whether one is drawn (between points there is none, and its
numbers are then 0), its brightest pixel and the number of pooled cells it
lights (where it sits inside its cells: max-pooling keeps the brightest of
its anti-aliased pixels); each paddle's y, top and bottom row (a paddle
half under a wall has its centroid off its middle). Coordinates are in
[-1, 1] over the 32-pixel frame. The score is, per side, the summed brightness
of the current frame's score digits: three rows of 32x32 are too coarse to read
them as numbers, but the expert's actions depend on the score
(docs/representation.md). Not the band's pixels themselves: the policy
standardizes each input by its spread in the demonstrations, so a pixel that no
demonstrated score lights (an enemy's second digit) is a huge input when a
game reaches that score. The digit is (a + 1) / n_actions for a drawn
action a, 0 where none is drawn (the original setting), so the previous
action is one number, and the true graph keeps every object and drops the digit.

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

SCORE_ROWS = (0, 3)  # the score band, above the top wall
# The enemy's score (left) and the player's (right); the digit's patch is the corner left of them (rows 0-5, columns 0-3).
SCORE_COLUMNS = {"enemy": (4, 16), "player": (16, 32)}
BRIGHTEST = 255 - BACKGROUND

FRAME_VARIABLES = (
    "ball_x", "ball_y", "ball_present", "ball_peak", "ball_cells",
    "player_y", "player_top", "player_bottom",
    "enemy_y", "enemy_top", "enemy_bottom",
)  # fmt: skip
N_FRAMES = 2
OBJECTS = ("ball", "player", "enemy", "score", "digit")  # the causal variables, each a group of the numbers


def variable_names() -> tuple[str, ...]:
    """The reader's numbers in order: each frame's objects (``prev_`` for the state's first frame), each side's
    score (``score_enemy``, ``score_player``), then ``digit``."""
    per_frame = tuple(f"prev_{v}" for v in FRAME_VARIABLES) + FRAME_VARIABLES
    return per_frame + tuple(f"score_{side}" for side in SCORE_COLUMNS) + ("digit",)


def object_of(name: str) -> str:
    """The object (causal variable) a number belongs to: "prev_ball_x" -> "ball"."""
    return name.removeprefix("prev_").split("_")[0]


def object_groups() -> tuple[int, ...]:
    """For each number of ``variable_names``, the index of its object in ``OBJECTS`` (the policy's ``groups``)."""
    return tuple(OBJECTS.index(object_of(name)) for name in variable_names())


def _coordinate(pixels: torch.Tensor) -> torch.Tensor:
    """A pixel index in [0, SIZE - 1] as a coordinate in [-1, 1]."""
    return pixels / ((SIZE - 1) / 2) - 1


def read_frame_objects(frames: torch.Tensor) -> torch.Tensor:
    """frames: uint8 [B, 32, 32] max-pooled Pong frames -> float32 [B, 11] (``FRAME_VARIABLES``)."""
    top, bottom = FIELD_ROWS
    field = (frames[:, top:bottom].float() - BACKGROUND).clamp(min=0)  # [B, R, 32] brightness above the grey
    rows = torch.arange(top, bottom, dtype=torch.float32)  # [R]
    cols = torch.arange(SIZE, dtype=torch.float32)  # [32]

    def paddle(band: tuple[int, int]) -> list[torch.Tensor]:
        pixels = field[:, :, band[0] : band[1]]
        w = torch.where(pixels <= BALL_IN_PADDLE_LEVEL - BACKGROUND, pixels, torch.zeros_like(pixels)).sum(dim=2)  # [B, R]: not the ball
        total = w.sum(dim=1)
        drawn = w > 0
        y = (w * rows).sum(dim=1) / total.clamp(min=1e-6)
        first = torch.where(drawn, rows, torch.full_like(rows, float(bottom))).amin(dim=1)
        last = torch.where(drawn, rows, torch.full_like(rows, float(top - 1))).amax(dim=1)
        some = total > 0
        return [torch.where(some, _coordinate(v), torch.zeros_like(v)) for v in (y, first, last)]  # none drawn: the centre

    ball = field.clone()
    for lo, hi in (PLAYER_COLUMNS, ENEMY_COLUMNS):  # in a paddle's columns only what is brighter than a paddle
        band = ball[:, :, lo:hi]
        ball[:, :, lo:hi] = torch.where(band > BALL_IN_PADDLE_LEVEL - BACKGROUND, band, torch.zeros_like(band))
    weight = ball.sum(dim=(1, 2))  # [B]
    present = weight > BALL_MIN_WEIGHT
    x = (ball.sum(dim=1) * cols).sum(dim=1) / weight.clamp(min=1e-6)
    y = (ball.sum(dim=2) * rows).sum(dim=1) / weight.clamp(min=1e-6)
    peak = ball.amax(dim=(1, 2)) / BRIGHTEST
    cells = (ball > 0).sum(dim=(1, 2)).float() / 4  # about 1 where the ball's pixels fall in 2-4 cells
    zero = torch.zeros_like(x)
    return torch.stack([
        torch.where(present, _coordinate(x), zero),
        torch.where(present, _coordinate(y), zero),
        present.float(),
        torch.where(present, peak, zero),
        torch.where(present, cells, zero),
        *paddle(PLAYER_COLUMNS),
        *paddle(ENEMY_COLUMNS),
    ], dim=1)  # fmt: skip


def read_score(frames: torch.Tensor) -> torch.Tensor:
    """frames: uint8 [B, 32, 32] -> float32 [B, 2]: per side (enemy, player), the summed brightness above the grey
    of its score band, in units of a full-brightness pixel."""
    band = (frames[:, SCORE_ROWS[0] : SCORE_ROWS[1]].float() - BACKGROUND).clamp(min=0) / BRIGHTEST  # [B, 3, 32]
    return torch.stack([band[:, :, lo:hi].sum(dim=(1, 2)) for lo, hi in SCORE_COLUMNS.values()], dim=1)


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


class PongReader(torch.nn.Module):
    """A weightless reader of Pong's 32x32 max-pooled states (the objects here, the regions in
    ``causalcore.representation.regions``): its file is its ``kind`` and the game's number of actions."""

    kind = ""
    size = SIZE
    state_shape = (N_FRAMES, SIZE, SIZE)

    def config(self) -> dict:
        return {"kind": self.kind, "n_actions": self.n_actions}

    @classmethod
    def from_config(cls, config: dict) -> PongReader:
        if config.get("kind") != cls.kind:
            raise ValueError(f"not a {cls.kind} reader's config (kind {config.get('kind')!r})")
        return cls(int(config["n_actions"]))


class PongObjects(PongReader):
    """The reader as a representation: uint8 states [B, 2, 32, 32] (max-pooled, digit drawn or not) -> [B, 25] numbers.

    ``encode`` returns (numbers, zeros) like the VAE's (mean, log-variance), so the
    library's encoders and latent policies take it in the VAE's place; ``groups`` says which
    object (causal variable, one graph bit) each number belongs to. It has no weights.
    """

    kind = OBJECTS_KIND

    def __init__(self, n_actions: int):
        super().__init__()
        if patch_shape(n_actions)[1] > SCORE_COLUMNS["enemy"][0]:  # patch_shape checks the range
            raise ValueError(f"the digit of {n_actions} actions is wider than the corner left of Pong's score band")
        self.n_actions = n_actions
        self.latent_dim = len(variable_names())
        self.groups = object_groups()
        self.objects = OBJECTS

    @torch.no_grad()
    def encode(self, frames: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        if tuple(frames.shape[1:]) != self.state_shape:
            raise ValueError(f"the Pong object reader takes states {list(self.state_shape)}, got {list(frames.shape[1:])}")
        frames = torch.as_tensor(frames)
        objects = [read_frame_objects(frames[:, k]) for k in range(N_FRAMES)]  # 2 x [B, 11]
        z = torch.cat([*objects, read_score(frames[:, -1]), read_digit(frames[:, -1], self.n_actions)[:, None]], dim=1)
        return z, torch.zeros_like(z)

    def true_graph(self) -> np.ndarray:
        """The expert's graph over the objects (``true_object_graph``): known here, unlike over a VAE's latents."""
        return true_object_graph()


def object_suspects(text: str) -> tuple[int, ...] | None:
    """``--suspect`` over the objects: None for "all", the digit for "previous-action", else objects by name or
    0-based index, comma-separated ("score,digit" or "3,4")."""
    from causalcore.search.suspects import SUSPECT_CHOICES, SuspectSubsets

    text = str(text).strip()
    if text == "all":
        return None
    if text == "previous-action":
        return (OBJECTS.index("digit"),)
    indices = []
    for part in filter(None, (p.strip() for p in text.split(","))):
        if part in OBJECTS:
            indices.append(OBJECTS.index(part))
            continue
        try:
            indices.append(int(part))
        except ValueError:
            raise ValueError(f"--suspect over Pong's objects is {' or '.join(SUSPECT_CHOICES)} or objects by name or index "
                             f"({', '.join(f'{i} {name}' for i, name in enumerate(OBJECTS))}), got {part!r}") from None
    return SuspectSubsets(len(OBJECTS), indices).suspects  # checks range and count


def true_object_graph() -> np.ndarray:
    """The graph over ``OBJECTS`` that keeps every object and drops the digit: [5] of 0/1."""
    return np.array([name != "digit" for name in OBJECTS], dtype=np.float32)
