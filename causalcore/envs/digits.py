"""The previous action drawn as a digit onto 32x32 frames (thesis Fig 3.2).

In the ``confounded`` Atari setting "the white digit indicates the past action
taken in the simulator" (Fig 3.2): the nuisance of chapter 3, the analogue of
the brake light. Here it is a 3x5-pixel white number (255) on a black (0)
patch in the top-left corner, drawn at the imitator's own resolution, after
the frames were downsampled to 32x32: no interpolation touches it, so every
pixel of it is exact and it reads back without error (``read_action``).

The patch is one black column wider and one row taller than the number, so
the number stands out whatever the game draws next to it. Games with at most
10 actions get one digit (a 4x6 patch, 2% of the frame); games with up to 100
actions (the full Atari set has 18) get two digits, right-aligned ("7" is
drawn as " 7"), with a one-column gap (an 8x6 patch).

Drawing works on numpy arrays and torch tensors alike, for one frame
([32, 32]), a state ([2, 32, 32]) or a batch ([B, 2, 32, 32]): the patch is
written onto every frame of a state.
"""

from __future__ import annotations

import numpy as np
import torch

# Rows of the 3x5 font, "1" = white pixel.
FONT_3X5: dict[str, tuple[str, ...]] = {
    "0": ("111", "101", "101", "101", "111"),
    "1": ("010", "110", "010", "010", "111"),
    "2": ("111", "001", "111", "100", "111"),
    "3": ("111", "001", "111", "001", "111"),
    "4": ("101", "101", "111", "001", "001"),
    "5": ("111", "100", "111", "001", "111"),
    "6": ("111", "100", "111", "101", "111"),
    "7": ("111", "001", "001", "001", "001"),
    "8": ("111", "101", "111", "101", "111"),
    "9": ("111", "101", "111", "001", "111"),
    " ": ("000", "000", "000", "000", "000"),
}
GLYPH_H, GLYPH_W = 5, 3
WHITE, BLACK = 255, 0
MAX_ACTIONS = 100


def n_digits(n_actions: int) -> int:
    """Digits needed to write every action 0..n_actions-1."""
    if not 1 <= n_actions <= MAX_ACTIONS:
        raise ValueError(f"digits are drawn for 1 to {MAX_ACTIONS} actions, got {n_actions}")
    return 1 if n_actions <= 10 else 2


def patch_shape(n_actions: int) -> tuple[int, int]:
    """(rows, columns) of the patch in the top-left corner: the number plus a black margin."""
    d = n_digits(n_actions)
    return GLYPH_H + 1, d * (GLYPH_W + 1)


def patches(n_actions: int) -> np.ndarray:
    """Every action's patch: uint8 [n_actions, rows, cols] of 255 (number) and 0 (background)."""
    d = n_digits(n_actions)
    rows, cols = patch_shape(n_actions)
    out = np.zeros((n_actions, rows, cols), dtype=np.uint8)
    for action in range(n_actions):
        text = str(action).rjust(d)
        for k, char in enumerate(text):
            glyph = np.array([[c == "1" for c in row] for row in FONT_3X5[char]], dtype=bool)  # [5, 3]
            c0 = k * (GLYPH_W + 1)
            out[action, :GLYPH_H, c0 : c0 + GLYPH_W][glyph] = WHITE
    return out


_TORCH_PATCHES: dict[int, torch.Tensor] = {}


def _torch_patches(n_actions: int) -> torch.Tensor:
    if n_actions not in _TORCH_PATCHES:
        _TORCH_PATCHES[n_actions] = torch.from_numpy(patches(n_actions))
    return _TORCH_PATCHES[n_actions]


def draw_actions(frames, actions, n_actions: int):
    """Frames with each action drawn in the corner, as a new array (the input is left as is).

    frames: uint8 [..., H, W] numpy array or tensor, batch dimension first when
    ``actions`` is a batch: [B, F, H, W] with actions [B], or [F, H, W] / [H, W]
    with one action. Returns the same type and shape.
    """
    out = frames.clone() if isinstance(frames, torch.Tensor) else np.array(frames, copy=True)
    draw_actions_(out, actions, n_actions)
    return out


def draw_actions_(frames, actions, n_actions: int, *, scale: int = 1) -> None:
    """``draw_actions`` in place; ``scale`` k draws each pixel of the patch as a k x k block (frames k times 32 wide)."""
    if scale < 1:
        raise ValueError(f"scale must be a positive integer, got {scale}")
    rows, cols = (scale * side for side in patch_shape(n_actions))
    if frames.shape[-2] < rows or frames.shape[-1] < cols:
        raise ValueError(f"frames of shape {tuple(frames.shape)} are too small for a {rows}x{cols} digit patch")
    if isinstance(frames, torch.Tensor):
        index = torch.as_tensor(actions, dtype=torch.long)
        table = _torch_patches(n_actions)
        _check_range(int(index.min()), int(index.max()), n_actions)
        patch = table[index].repeat_interleave(scale, dim=-1).repeat_interleave(scale, dim=-2)  # [B, rows, cols] or [rows, cols]
    else:
        index = np.asarray(actions, dtype=np.int64)
        _check_range(int(index.min()), int(index.max()), n_actions)
        patch = patches(n_actions)[index].repeat(scale, axis=-1).repeat(scale, axis=-2)  # [B, rows, cols] or [rows, cols]
    if index.ndim == 1:
        # [B, rows, cols] -> [B, 1, ..., 1, rows, cols]: one patch per state, on all its frames.
        patch = patch.reshape(patch.shape[0], *([1] * (frames.ndim - 3)), rows, cols)
    elif index.ndim != 0:
        raise ValueError(f"actions must be a scalar or a 1-D batch, got shape {tuple(index.shape)}")
    frames[..., :rows, :cols] = patch


def _check_range(low: int, high: int, n_actions: int) -> None:
    if low < 0 or high >= n_actions:
        raise ValueError(f"actions must lie in 0..{n_actions - 1}, got values in {low}..{high}")


def read_action(frame: np.ndarray, n_actions: int) -> int | None:
    """Template matching: the action whose patch the frame's corner shows exactly, else None.

    frame: uint8 [H, W] (one frame of a state).
    """
    rows, cols = patch_shape(n_actions)
    corner = np.asarray(frame)[:rows, :cols]
    table = patches(n_actions)  # [A, rows, cols]
    mismatches = (table != corner[None]).reshape(n_actions, -1).sum(axis=1)  # [A]
    best = int(np.argmin(mismatches))
    return best if mismatches[best] == 0 else None
