"""Behavioural cloning: one minibatch loop for the vector MLP (a graph drawn per sample, eq. 4.1) and the Atari CNN.

``graphs="all-ones"`` is plain behavioural cloning; ``graphs="uniform"``
trains the graph-conditional policy of chapter 4 on every graph at once.
Training runs in minibatches (:func:`fit_minibatches`, which variational
causal discovery's warm-up shares), seeded by a ``torch.Generator`` (never
the global seed), so the same seed and config give the same network on the
CPU, from any thread.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import asdict, dataclass

import numpy as np
import torch
from torch import nn

from causalcore.data.demonstrations import Demonstrations
from causalcore.envs.atari import STATE_SHAPE, imitator_states
from causalcore.envs.environments import check_setting
from causalcore.imitation.atari_cnn import AtariCNN
from causalcore.imitation.graph_conditional import GraphConditionalMLP, imitator_for
from causalcore.imitation.init import seeded_init_
from causalcore.imitation.losses import _targets, action_loss, dataset_loss

GRAPH_SAMPLING = ("all-ones", "uniform")


@dataclass(frozen=True, kw_only=True)
class BCConfig:
    """Hyperparameters of behavioural cloning (the thesis's 4-layer MLP)."""

    hidden: int = 64
    n_layers: int = 4
    learning_rate: float = 1e-3
    weight_decay: float = 0.0
    batch_size: int = 64
    steps: int = 2000
    graphs: str = "all-ones"

    def __post_init__(self) -> None:
        for name in ("hidden", "n_layers", "batch_size", "steps"):
            if getattr(self, name) <= 0:
                raise ValueError(f"BCConfig.{name} must be positive, got {getattr(self, name)}")
        if self.graphs not in GRAPH_SAMPLING:
            raise ValueError(f"BCConfig.graphs must be one of {GRAPH_SAMPLING}, got {self.graphs!r}")

    def to_dict(self) -> dict:
        return asdict(self)


Imitator = GraphConditionalMLP | AtariCNN  # vector states: the MLP f([X * G, G]); Atari frames: the CNN


@dataclass(frozen=True)
class BCResult:
    """A cloned imitator, its loss on its own training samples, and the training throughput."""

    model: Imitator
    train_loss: float
    samples_per_second: float


def fit_minibatches(
    optimizer: torch.optim.Optimizer,
    n: int,
    *,
    steps: int,
    batch_size: int,
    generator: torch.Generator,
    loss: Callable[[torch.Tensor], torch.Tensor],
    on_step: Callable[[int, torch.Tensor], None] | None = None,
) -> torch.Tensor | None:
    """The BC loop: ``steps`` optimizer steps, each on ``batch_size`` sample indices drawn from ``generator``.

    ``loss(idx [B]) -> scalar`` is the minibatch's loss; whatever else it draws (a
    graph per sample) it draws from the same generator, after the indices.
    ``on_step(step, loss)`` sees every step (logs). Returns the last step's loss.
    """
    last = None
    for step in range(steps):
        idx = torch.randint(0, n, (batch_size,), generator=generator)  # [B]
        last = loss(idx)
        optimizer.zero_grad(set_to_none=True)
        last.backward()
        optimizer.step()
        if on_step is not None:
            on_step(step, last)
    return last


def train_bc(
    states: np.ndarray,
    actions: np.ndarray,
    *,
    discrete: bool,
    n_actions: int,
    config: BCConfig,
    seed: int,
) -> BCResult:
    """Fit f([X * G, G]) to expert (state, action) pairs; return the model and train loss.

    states: [n, N] float; actions: [n] int (discrete) or [n, k] float.
    n_actions: number of discrete actions, or the action dimension k.
    """
    if len(states) == 0:
        raise ValueError("behavioural cloning needs at least one demonstration")
    x = torch.as_tensor(np.asarray(states, dtype=np.float32))  # [n, N]
    y = _targets(actions, discrete)
    n, n_vars = x.shape
    generator = torch.Generator().manual_seed(seed)
    model = imitator_for(x, n_actions, discrete=discrete, hidden=config.hidden, n_layers=config.n_layers, generator=generator)
    optimizer = torch.optim.Adam(model.parameters(), lr=config.learning_rate, weight_decay=config.weight_decay)
    ones = torch.ones(n_vars)
    batch = min(config.batch_size, n)

    def loss(idx: torch.Tensor) -> torch.Tensor:
        graph = torch.randint(0, 2, (len(idx), n_vars), generator=generator).float() if config.graphs == "uniform" else ones  # [B, N]
        return action_loss(model(x[idx], graph), y[idx], discrete)

    start = time.perf_counter()
    model.train()
    fit_minibatches(optimizer, n, steps=config.steps, batch_size=batch, generator=generator, loss=loss)
    elapsed = time.perf_counter() - start
    model.eval()
    train_loss = dataset_loss(model, states, actions)
    return BCResult(model=model, train_loss=train_loss, samples_per_second=config.steps * batch / max(elapsed, 1e-9))


def _check_frames(demos: Demonstrations) -> None:
    if demos.obs.dtype != np.uint8 or demos.obs.shape[1:] != STATE_SHAPE:
        raise ValueError(
            f"Atari demonstrations hold uint8 frames [n, 2, 32, 32], got {demos.obs.dtype} {demos.obs.shape}; "
            "regenerate them with causalcore.data.atari_demos.write_atari_demos"
        )
    if not demos.discrete:
        raise ValueError("Atari demonstrations have discrete actions")


def _shared_tensor(array: np.ndarray) -> torch.Tensor:
    """A tensor on the array's memory (no copy). Arrow-backed arrays are read-only; they are only read here."""
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)  # "The given NumPy array is not writable"
        return torch.from_numpy(np.ascontiguousarray(array))


def train_atari_bc(
    demos: Demonstrations, setting: str, *, n_actions: int, config: BCConfig, seed: int
) -> BCResult:
    """Behavioural cloning of the CNN on one setting's states (cross-entropy, Adam).

    The frames stay one uint8 array (shared with torch, no float copy of the
    data set: 800,000 samples are 1.6 GB); each minibatch is gathered, drawn
    with the previous action if confounded, and scaled to [0, 1] on its own.
    ``config``'s steps, batch_size, learning_rate and weight_decay apply
    (``hidden`` and ``n_layers`` describe the vector MLP); minibatches and the
    initialization come from ``torch.Generator(seed)``.
    """
    check_setting(setting)
    _check_frames(demos)
    if config.graphs != "all-ones":
        raise ValueError(f"image behavioural cloning is plain BC (graphs 'all-ones'), got {config.graphs!r}")
    if len(demos) == 0:
        raise ValueError("behavioural cloning needs at least one demonstration")
    frames = _shared_tensor(demos.obs)  # [n, 2, 32, 32] uint8, no copy
    prev = torch.as_tensor(demos.prev_action[:, 0], dtype=torch.long)  # [n]
    target = torch.as_tensor(demos.action, dtype=torch.long)  # [n]
    generator = torch.Generator().manual_seed(seed)
    with torch.random.fork_rng(devices=[]):  # the layers' default init would advance the global RNG
        model = AtariCNN(n_actions)
    seeded_init_(model, generator)
    optimizer = torch.optim.Adam(model.parameters(), lr=config.learning_rate, weight_decay=config.weight_decay)
    n = len(frames)
    batch = min(config.batch_size, n)

    def loss(idx: torch.Tensor) -> torch.Tensor:
        x = imitator_states(frames[idx], prev[idx], setting, n_actions)  # [B, 2, 32, 32] uint8
        return nn.functional.cross_entropy(model(x), target[idx])

    model.train()
    start = time.perf_counter()
    fit_minibatches(optimizer, n, steps=config.steps, batch_size=batch, generator=generator, loss=loss)
    elapsed = time.perf_counter() - start
    model.eval()
    train_loss = atari_dataset_loss(model, demos, setting)
    return BCResult(model=model, train_loss=train_loss, samples_per_second=config.steps * batch / max(elapsed, 1e-9))


@torch.no_grad()
def atari_dataset_loss(model: AtariCNN, demos: Demonstrations, setting: str, *, batch_rows: int = 1024) -> float:
    """Mean cross-entropy over a data set, in chunks of ``batch_rows`` (never a float copy of it)."""
    _check_frames(demos)
    total = 0.0
    for lo in range(0, len(demos), batch_rows):
        hi = min(lo + batch_rows, len(demos))
        frames = _shared_tensor(demos.obs[lo:hi])  # [b, 2, 32, 32]
        prev = torch.as_tensor(demos.prev_action[lo:hi, 0], dtype=torch.long)  # [b]
        x = imitator_states(frames, prev, setting, model.n_actions)
        target = torch.as_tensor(demos.action[lo:hi], dtype=torch.long)
        total += float(nn.functional.cross_entropy(model(x), target, reduction="sum"))
    return total / len(demos)
