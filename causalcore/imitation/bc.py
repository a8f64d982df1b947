"""Behavioural cloning: one minibatch loop for the vector MLP (a graph drawn per sample, eq. 4.1) and the Atari CNN.

``graphs="all-ones"`` is plain behavioural cloning; ``graphs="uniform"``
trains the graph-conditional policy of chapter 4 on every graph at once.
Training runs in minibatches (:func:`fit_minibatches`, which variational
causal discovery's warm-up shares), seeded by a ``torch.Generator`` (never
the global seed), so the same seed and config give the same network on the
CPU, from any thread.
"""

from __future__ import annotations

import math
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
PRECISIONS = ("float32", "bfloat16")


@dataclass(frozen=True, kw_only=True)
class BCConfig:
    """Hyperparameters of behavioural cloning (the thesis's 4-layer MLP)."""

    hidden: int = 64
    n_layers: int = 4
    learning_rate: float = 1e-3
    weight_decay: float = 0.0
    batch_size: int = 64
    steps: int = 2000
    epochs: float | None = None
    graphs: str = "all-ones"
    precision: str = "float32"  # the Atari CNN's forward pass: "bfloat16" autocasts it (weights and Adam stay float32)

    def __post_init__(self) -> None:
        for name in ("hidden", "n_layers", "batch_size", "steps"):
            if getattr(self, name) <= 0:
                raise ValueError(f"BCConfig.{name} must be positive, got {getattr(self, name)}")
        if self.epochs is not None and not self.epochs > 0:
            raise ValueError(f"BCConfig.epochs must be positive (or None for a fixed number of steps), got {self.epochs}")
        if self.graphs not in GRAPH_SAMPLING:
            raise ValueError(f"BCConfig.graphs must be one of {GRAPH_SAMPLING}, got {self.graphs!r}")
        if self.precision not in PRECISIONS:
            raise ValueError(f"BCConfig.precision must be one of {PRECISIONS}, got {self.precision!r}")

    def steps_for(self, n: int) -> int:
        """Optimizer steps on ``n`` samples: ``steps``, or with ``epochs`` set, that many passes over the data
        (``ceil(epochs * n / batch)``) but never fewer than ``steps``, so that small data sets still get a floor."""
        if self.epochs is None:
            return self.steps
        return max(self.steps, math.ceil(self.epochs * n / min(self.batch_size, n)))

    def to_dict(self) -> dict:
        """As cache keys and result hashes see it: ``epochs`` and ``precision`` only where set, so the configs
        that leave them key as before."""
        out = asdict(self)
        for name, unset in (("epochs", None), ("precision", "float32")):
            if out[name] == unset:
                del out[name]
        return out


Imitator = GraphConditionalMLP | AtariCNN  # vector states: the MLP f([X * G, G]); Atari frames: the CNN


@dataclass(frozen=True)
class BCResult:
    """A cloned imitator, its loss on its own training samples, and the training throughput."""

    model: Imitator
    train_loss: float
    samples_per_second: float
    steps: int = 0  # optimizer steps taken (``BCConfig.steps_for``)
    epochs: float = 0.0  # passes over the training samples: steps * batch / n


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
    groups: tuple[int, ...] | None = None,
) -> BCResult:
    """Fit f([X * G, G]) to expert (state, action) pairs; return the model and train loss.

    states: [n, D] float; actions: [n] int (discrete) or [n, k] float.
    n_actions: number of discrete actions, or the action dimension k.
    groups: the variable of each of the D dimensions (graphs are drawn over variables); default one each.
    """
    if len(states) == 0:
        raise ValueError("behavioural cloning needs at least one demonstration")
    x = torch.as_tensor(np.asarray(states, dtype=np.float32))  # [n, N]
    y = _targets(actions, discrete)
    n = x.shape[0]
    generator = torch.Generator().manual_seed(seed)
    model = imitator_for(x, n_actions, discrete=discrete, hidden=config.hidden, n_layers=config.n_layers, generator=generator, groups=groups)
    n_vars = model.n_vars
    optimizer = torch.optim.Adam(model.parameters(), lr=config.learning_rate, weight_decay=config.weight_decay)
    ones = torch.ones(n_vars)
    batch = min(config.batch_size, n)

    def loss(idx: torch.Tensor) -> torch.Tensor:
        graph = torch.randint(0, 2, (len(idx), n_vars), generator=generator).float() if config.graphs == "uniform" else ones  # [B, N]
        return action_loss(model(x[idx], graph), y[idx], discrete)

    steps = config.steps_for(n)
    start = time.perf_counter()
    model.train()
    fit_minibatches(optimizer, n, steps=steps, batch_size=batch, generator=generator, loss=loss)
    elapsed = time.perf_counter() - start
    model.eval()
    train_loss = dataset_loss(model, states, actions)
    return BCResult(model=model, train_loss=train_loss, samples_per_second=steps * batch / max(elapsed, 1e-9), steps=steps, epochs=steps * batch / n)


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
    ``config``'s steps (with ``epochs``: ``BCConfig.steps_for``), batch_size,
    learning_rate, weight_decay and precision apply (``hidden`` and ``n_layers``
    describe the vector MLP); minibatches and the initialization come from
    ``torch.Generator(seed)``. The network and its inputs are channels-last and,
    with precision "bfloat16", the forward pass is autocast: oneDNN's fastest
    convolutions on a CPU (bench/bench_atari.py measures both).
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
    model = model.to(memory_format=torch.channels_last)
    optimizer = torch.optim.Adam(model.parameters(), lr=config.learning_rate, weight_decay=config.weight_decay)
    n = len(frames)
    batch = min(config.batch_size, n)
    autocast = config.precision == "bfloat16"

    def loss(idx: torch.Tensor) -> torch.Tensor:
        x = imitator_states(frames[idx], prev[idx], setting, n_actions)  # [B, 2, 32, 32] uint8
        x = x.contiguous(memory_format=torch.channels_last)
        with torch.autocast("cpu", dtype=torch.bfloat16, enabled=autocast):
            logits = model(x)  # [B, A]
        return nn.functional.cross_entropy(logits.float(), target[idx])

    steps = config.steps_for(n)
    model.train()
    start = time.perf_counter()
    fit_minibatches(optimizer, n, steps=steps, batch_size=batch, generator=generator, loss=loss)
    elapsed = time.perf_counter() - start
    model.eval()
    model = model.to(memory_format=torch.contiguous_format)  # saved and evaluated as any other imitator
    train_loss = atari_dataset_loss(model, demos, setting)
    return BCResult(model=model, train_loss=train_loss, samples_per_second=steps * batch / max(elapsed, 1e-9), steps=steps, epochs=steps * batch / n)


@torch.inference_mode()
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
