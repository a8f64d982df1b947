"""Early stopping of behavioural cloning on a validation split carved from the training samples' own episodes.

The diagnosis reports a held-out loss on a separate pool of expert episodes;
stopping on that pool would bias the loss it reports, so the imitator stops on
part of its own training data instead, held out from the gradient steps.

The split is by whole episodes: consecutive states of one episode are near
copies of each other, so a validation state whose neighbours were trained on
would measure memorization, not generalization. Episodes are drawn in a seeded
order and kept while the validation samples stay within the asked share; where
no episode is that short (one long Atari game can hold a whole small data set),
the validation samples are the contiguous tail of the samples in time order,
which touch the training samples at one cut only.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
import torch
from torch import nn

SPLIT_STREAM = 0x5641  # with the BC seed: the generator of the split (and of uniform BC's validation graphs)


@dataclass(frozen=True)
class ValidationSplit:
    """Sample indices for the gradient steps (``train``) and for the stopping rule (``validation``), each in time order."""

    train: np.ndarray  # [n_train] int64
    validation: np.ndarray  # [n_val] int64
    episodes: int  # the whole episodes held out; 0: the contiguous tail of the samples (no episode fitted the share)

    @property
    def whole_episodes(self) -> bool:
        return self.episodes > 0


def split_rng(seed: int) -> np.random.Generator:
    """The split's own generator: the minibatches' ``torch.Generator(seed)`` draws exactly as without a split."""
    return np.random.default_rng([seed, SPLIT_STREAM])


def validation_split(episodes: np.ndarray | None, n: int, fraction: float, rng: np.random.Generator) -> ValidationSplit:
    """Hold out whole episodes holding at most ``fraction`` of the ``n`` samples (at least one sample), never all of them.

    ``episodes``: the episode of each sample [n] (None: the samples are one episode in time order).
    Episodes are tried in ``rng``'s order and kept while the held-out total stays within
    ``fraction * n``; if none fits, the last ``max(1, floor(fraction * n))`` samples are held out.
    """
    if n < 2:
        raise ValueError(f"early stopping needs at least 2 samples to hold some out, got {n}")
    budget = max(1, int(fraction * n))
    episode = np.zeros(n, dtype=np.int64) if episodes is None else np.asarray(episodes)
    if episode.shape != (n,):
        raise ValueError(f"expected one episode index per sample ({n}), got shape {episode.shape}")
    ids, counts = np.unique(episode, return_counts=True)
    held, total = [], 0
    if len(ids) > 1:
        for i in rng.permutation(len(ids)):
            if total + counts[i] <= budget and len(held) < len(ids) - 1:
                held.append(ids[i])
                total += counts[i]
    if held:
        mask = np.isin(episode, held)
        return ValidationSplit(train=np.flatnonzero(~mask), validation=np.flatnonzero(mask), episodes=len(held))
    cut = n - budget
    return ValidationSplit(train=np.arange(cut), validation=np.arange(cut, n), episodes=0)


@dataclass
class EarlyStopping:
    """Tracks the validation loss every ``eval_every`` steps; keeps the best weights; stops after ``patience`` losses
    without a new best (strictly lower), or at ``max_steps``. ``history``: every (step, validation loss) seen."""

    model: nn.Module
    validation_loss: Callable[[], float]  # the model's loss on the validation samples (in eval mode, no gradients)
    eval_every: int
    patience: int
    max_steps: int
    best_loss: float = float("inf")
    best_step: int = 0
    steps_taken: int = 0
    history: list[tuple[int, float]] = field(default_factory=list)
    _best_state: dict[str, torch.Tensor] | None = None
    _since_best: int = 0

    def after_step(self, steps_done: int) -> bool:
        """Called after each optimizer step with the number of steps done so far; True: stop training."""
        self.steps_taken = steps_done
        if steps_done % self.eval_every and steps_done != self.max_steps:
            return False
        self.model.eval()
        loss = float(self.validation_loss())
        self.model.train()
        self.history.append((steps_done, loss))
        if loss < self.best_loss:
            self.best_loss, self.best_step, self._since_best = loss, steps_done, 0
            self._best_state = {k: v.detach().clone() for k, v in self.model.state_dict().items()}
            return False
        self._since_best += 1
        return self._since_best >= self.patience

    def restore_best(self) -> None:
        """Load the weights of the best validation loss seen (no-op before the first evaluation)."""
        if self._best_state is not None:
            self.model.load_state_dict(self._best_state)
