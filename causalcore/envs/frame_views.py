"""The frames a VAE may see: the expert's 84x84 frames resized to 32 or 64 pixels, by area averaging or max-pooling.

The imitator sees 32x32 frames resized with ``cv2.INTER_AREA`` (area
averaging, ``causalcore.envs.atari.downsample``). Averaging dims Pong's ball
(2x4 pixels of the 160x210 screen, about one 84x84 pixel) to a quarter of its
contrast at 32x32; max-pooling keeps each small bright sprite at its full
brightness in the pixel it falls in. ``frame_view`` makes either, at 32 or
64 pixels, from the 84x84 frames; ``pair_states`` pairs them into states
(frame[t-1], frame[t]) as the imitator's are. The demonstrations and the
rollouts can carry a view beside the imitator's frames (``view_name`` names
it in their files), so a VAE may see more than the imitator does.
"""

from __future__ import annotations

import cv2
import numpy as np
import torch

from causalcore.envs.atari import EXPERT_SIZE

VIEW_SIZES = (32, 64)
DOWNSAMPLES = ("area", "max")


IMITATOR_VIEW = (32, "area")  # the imitator's own frames (causalcore.envs.atari.downsample)


def view_name(size: int, downsample: str) -> str | None:
    """The name of a view in file names and tables ("64max"); None for the imitator's own frames."""
    check_view(size, downsample)
    return None if (size, downsample) == IMITATOR_VIEW else f"{size}{downsample}"


def parse_view(name: str) -> tuple[int, str]:
    """``view_name``'s inverse: "64max" -> (64, "max")."""
    for size in VIEW_SIZES:
        for down in DOWNSAMPLES:
            if name == f"{size}{down}":
                return size, down
    raise ValueError(f"unknown frame view {name!r}; expected a size in {VIEW_SIZES} and a downsampling in {DOWNSAMPLES}, as '64max'")


def named_view(name: str) -> tuple[int, str]:
    """The view a row or file names (``view_name``), "" for the imitator's own frames: "" -> (32, "area")."""
    return parse_view(name) if name else IMITATOR_VIEW


def frames_label(view: tuple[int, str]) -> str:
    """A view in words for tables: (64, "max") -> "64x64 max"."""
    size, downsample = view
    check_view(size, downsample)
    return f"{size}x{size} {downsample}"


def check_view(size: int, downsample: str) -> None:
    if size not in VIEW_SIZES:
        raise ValueError(
            f"a frame view is {' or '.join(map(str, VIEW_SIZES))} pixels square, got {size}"
        )
    if downsample not in DOWNSAMPLES:
        raise ValueError(f"downsample must be one of {DOWNSAMPLES}, got {downsample!r}")


def frame_view(frames: np.ndarray, size: int, downsample: str) -> np.ndarray:
    """uint8 frames [n, 84, 84] -> [n, size, size]: ``area`` as cv2.INTER_AREA, ``max`` the maximum over each output pixel's cells.

    ``max`` is torch's adaptive max-pooling: output pixel i covers input rows
    floor(84 i / size) to ceil(84 (i + 1) / size) (3 or 4 rows at size 32).
    """
    check_view(size, downsample)
    frames = np.asarray(frames)
    if (
        frames.dtype != np.uint8
        or frames.ndim != 3
        or frames.shape[1:] != (EXPERT_SIZE, EXPERT_SIZE)
    ):
        raise ValueError(
            f"expected uint8 frames [n, {EXPERT_SIZE}, {EXPERT_SIZE}], got {frames.dtype} {list(frames.shape)}"
        )
    if downsample == "area":
        return (
            np.stack([cv2.resize(f, (size, size), interpolation=cv2.INTER_AREA) for f in frames])
            if len(frames)
            else np.zeros((0, size, size), np.uint8)
        )
    x = torch.from_numpy(np.ascontiguousarray(frames))[:, None].to(torch.float32)  # [n, 1, 84, 84]
    return (
        torch.nn.functional.adaptive_max_pool2d(x, size)[:, 0].to(torch.uint8).numpy()
    )  # [n, size, size]


def pair_states(frames: np.ndarray, step: np.ndarray) -> np.ndarray:
    """States (frame[t-1], frame[t]) from consecutive frames [n, S, S]: [n, 2, S, S]; where ``step`` is 0 (a game's first state) the frame twice."""
    frames, step = np.asarray(frames), np.asarray(step).reshape(-1)
    if len(frames) != len(step):
        raise ValueError(f"got {len(step)} steps for {len(frames)} frames")
    prev = np.concatenate([frames[:1], frames[:-1]], axis=0)
    first = step == 0
    prev[first] = frames[first]
    return np.stack([prev, frames], axis=1)
