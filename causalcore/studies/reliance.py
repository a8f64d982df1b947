"""Does a confounded Atari imitator act on the drawn previous action? The digit swapped on held-out states.

A confounded imitator may fit the demonstrations as well as the original one while reading the drawn digit
of the previous action instead of the game. Whether it does is read off its greedy actions on the held-out
states with the true digit drawn, and with each other action's digit drawn instead:

- ``accuracy``: its greedy action is the expert's, true digit drawn;
- ``accuracy_swapped``: the same with each other action's digit drawn instead, pooled over those
  (state, digit) pairs, as are the next three;
- ``follows_swapped``: it answers the action the swapped digit shows, against ``expert_follows_swapped``, how
  often the expert's own action is that one on the same states (the rate a digit-blind imitator would match);
- ``flips``: its greedy action changes when the digit is swapped.

An imitator that reads the game from the frames loses little accuracy to a wrong digit and rarely flips.
Whether leaning on the digit costs reward is the diagnosis's question: in closed loop the digit shows the
imitator's own previous action, which is right wherever the imitator mostly is.
"""

from __future__ import annotations

import numpy as np
import torch

from causalcore.envs.atari import imitator_states

BATCH = 1024


def greedy_actions(model: torch.nn.Module, states: np.ndarray) -> np.ndarray:
    """The argmax action of ``model`` (logits [B, A] of uint8 states [B, 2, 32, 32]) per state, in batches."""
    with torch.inference_mode():
        return np.concatenate(
            [model(torch.from_numpy(states[i : i + BATCH])).argmax(dim=1).numpy() for i in range(0, len(states), BATCH)]
        )


def digit_reliance(
    model: torch.nn.Module, frames: np.ndarray, prev_action: np.ndarray, action: np.ndarray, n_actions: int
) -> dict:
    """The measures of the module docstring for one confounded imitator on held-out states.

    frames: uint8 [n, 2, 32, 32] without the digit; prev_action, action: [n] action indices.
    """
    prev_action, action = np.asarray(prev_action, dtype=np.int64), np.asarray(action, dtype=np.int64)
    if not len(action) or len(frames) != len(action) or len(prev_action) != len(action):
        raise ValueError(f"need as many frames, previous actions and actions, and some: got {len(frames)}, {len(prev_action)}, {len(action)}")
    true = greedy_actions(model, imitator_states(frames, prev_action, "confounded", n_actions))
    # Pooled over (state, shown digit) pairs whose shown digit is not the state's own previous action.
    pairs = answers = hits = follows = expert_follows = flips = 0
    for shown in range(n_actions):
        other = prev_action != shown
        if not other.any():
            continue
        answer = greedy_actions(model, imitator_states(frames[other], np.full(int(other.sum()), shown), "confounded", n_actions))
        pairs += int(other.sum())
        hits += int((answer == action[other]).sum())
        follows += int((answer == shown).sum())
        expert_follows += int((action[other] == shown).sum())
        flips += int((answer != true[other]).sum())
        answers += 1
    if not answers:
        raise ValueError("every held-out state has the same previous action: there is no other digit to swap in")
    return dict(
        accuracy=float((true == action).mean()), accuracy_swapped=hits / pairs, follows_swapped=follows / pairs,
        expert_follows_swapped=expert_follows / pairs, flips=flips / pairs, n_states=len(action),
    )


def original_accuracy(model: torch.nn.Module, frames: np.ndarray, action: np.ndarray) -> float:
    """The held-out accuracy of the original imitator of the same size and seed, beside the confounded one's."""
    return float((greedy_actions(model, frames) == np.asarray(action)).mean())
