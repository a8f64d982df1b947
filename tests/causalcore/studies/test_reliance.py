"""Digit reliance against hand-worked values: an imitator that reads only the digit, and one that reads only the frames."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from causalcore.envs.digits import patch_shape, read_action
from causalcore.studies.reliance import digit_reliance, original_accuracy

N_ACTIONS = 3
PREV, ACTION = np.array([0, 1, 2, 0]), np.array([0, 1, 1, 2])
ANSWER_PIXEL = (31, 31)  # far from the digit's corner: where the frames below carry the expert's action


def frames() -> np.ndarray:
    out = np.full((len(ACTION), 2, 32, 32), 90, dtype=np.uint8)
    out[:, :, ANSWER_PIXEL[0], ANSWER_PIXEL[1]] = 100 + 50 * ACTION[:, None]
    return out


class DigitReader(torch.nn.Module):
    """Answers the action its input's digit shows (template matching), whatever the frames hold."""

    def forward(self, states: torch.Tensor) -> torch.Tensor:
        read = [read_action(s[0].numpy(), N_ACTIONS) for s in states]
        return torch.nn.functional.one_hot(torch.tensor(read), N_ACTIONS).float()


class FrameReader(torch.nn.Module):
    """Answers the action the frames encode away from the digit's corner."""

    def forward(self, states: torch.Tensor) -> torch.Tensor:
        action = (states[:, 0, ANSWER_PIXEL[0], ANSWER_PIXEL[1]].long() - 100) // 50
        return torch.nn.functional.one_hot(action, N_ACTIONS).float()


def test_the_answer_pixel_lies_outside_the_digit():
    rows, cols = patch_shape(N_ACTIONS)
    assert ANSWER_PIXEL[0] >= rows or ANSWER_PIXEL[1] >= cols


def test_an_imitator_that_reads_only_the_digit_follows_every_swap():
    # True digit: right where the action repeats (2 of 4). Swapped, over the 8 (state, other digit) pairs:
    # shown 0 on states 1, 2 (actions 1, 1): no hit; shown 1 on states 0, 2, 3 (actions 0, 1, 2): one; shown 2: one.
    got = digit_reliance(DigitReader(), frames(), PREV, ACTION, N_ACTIONS)
    assert got == pytest.approx(dict(accuracy=0.5, accuracy_swapped=2 / 8, follows_swapped=1.0, expert_follows_swapped=2 / 8, flips=1.0, n_states=4))


def test_an_imitator_that_reads_the_frames_ignores_the_digit():
    got = digit_reliance(FrameReader(), frames(), PREV, ACTION, N_ACTIONS)
    assert got == pytest.approx(dict(accuracy=1.0, accuracy_swapped=1.0, follows_swapped=2 / 8, expert_follows_swapped=2 / 8, flips=0.0, n_states=4))
    assert original_accuracy(FrameReader(), frames(), ACTION) == 1.0


def test_states_without_another_digit_to_swap_in_or_unpaired_are_refused():
    with pytest.raises(ValueError, match="as many frames, previous actions and actions"):
        digit_reliance(FrameReader(), frames(), PREV[:3], ACTION, N_ACTIONS)
    one = np.zeros(4, dtype=np.int64)
    with pytest.raises(ValueError, match="no other digit"):
        digit_reliance(FrameReader(), frames(), one, ACTION, 1)
