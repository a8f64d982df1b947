"""Behavioural cloning: one minibatch loop for the vector MLP (a graph drawn per sample, eq. 4.1) and the Atari CNN.

``graphs="all-ones"`` is plain behavioural cloning; ``graphs="uniform"``
trains the graph-conditional policy of chapter 4 on every graph at once;
``graphs="bernoulli"`` trains it on graphs that keep each variable with
probability ``keep`` (near-full graphs, the all-ones graph and the true
graph of a few nuisances among many causes, drawn far more often than
under uniform halves); ``graphs="listed"`` trains it on a few named graphs
alone, drawn uniformly (``listed``: bit strings, "1" a kept variable).
Training runs in minibatches (:func:`fit_minibatches`, which variational
causal discovery's warm-up shares), seeded by a ``torch.Generator`` (never
the global seed), so the same seed and config give the same network on the
CPU, from any thread.
"""

from __future__ import annotations

import functools
import math
import re
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, replace

import numpy as np
import torch
from torch import nn

from causalcore.data.demonstrations import Demonstrations
from causalcore.envs.atari import STATE_SHAPE, imitator_states
from causalcore.envs.environments import check_setting
from causalcore.imitation.atari_cnn import AtariCNN
from causalcore.imitation.early_stopping import (
    EarlyStopping,
    ValidationSplit,
    split_rng,
    validation_split,
)
from causalcore.imitation.graph_conditional import CONDITIONINGS, GraphConditionalMLP, imitator_for
from causalcore.imitation.init import seeded_init_
from causalcore.imitation.losses import _targets, action_loss, dataset_loss

GRAPH_SAMPLING = ("all-ones", "uniform", "bernoulli", "listed")
LR_SCHEDULES = ("constant", "cosine")
PRECISIONS = ("float32", "bfloat16")
EVAL_EVERY, PATIENCE = 100, 5  # early stopping's defaults, where validation is set
FIXED_BUDGET = "fixed budget"  # the stopping rule without early stopping: every step of ``steps_for``


@dataclass(frozen=True, kw_only=True)
class BCConfig:
    """Hyperparameters of behavioural cloning (the thesis's 4-layer MLP)."""

    hidden: int = 64
    n_layers: int = 4
    learning_rate: float = 1e-3
    # "cosine": Adam's rate decays from learning_rate to 0 over the budget (``steps_for``), so that the final
    # weights are not those of a constant rate's last noisy minibatches; "constant": learning_rate throughout.
    lr_schedule: str = "constant"
    weight_decay: float = 0.0
    batch_size: int = 64
    steps: int = 2000
    epochs: float | None = None
    graphs: str = "all-ones"
    keep: float | None = None  # graphs="bernoulli": the probability that a drawn graph keeps each variable
    # graphs="listed": the graphs to train on, as bit strings over the variables ("1" kept), each drawn with equal
    # probability. On Hopper the network acts with a graph as well as BC on its inputs only where it was trained on
    # that very graph among a few (bench/hopper_shared_levers.py, the listed-* levers), so a search's candidates can be trained on alone.
    listed: tuple[str, ...] | None = None
    # The vector MLP's graph conditioning (causalcore.imitation.graph_conditional): "concat", the graph an input
    # (eq. 4.1); "film", the graph also scaling and shifting every hidden layer; "bilinear", a first-layer term in
    # (x_i g_i) g_j, so that each kept variable's weights depend on which others are kept.
    conditioning: str = "concat"
    embedding_scale: float = 1.0  # conditioning="embedding": the standard deviation of each graph's initial code
    # Polyak averaging: with ``ema`` set, the model holds the exponential moving average of its weights over the
    # optimizer steps, a <- ema * a + (1 - ema) * w after each step, a starting at the initial weights (no bias
    # correction: after n steps the initial weights weigh ema ** n). None: the last step's weights.
    ema: float | None = None
    precision: str = "float32"  # the Atari CNN's forward pass: "bfloat16" autocasts it (weights and Adam stay float32)
    # Early stopping (causalcore.imitation.early_stopping): the share of the training samples held out, by whole
    # episodes, to stop on; the validation loss every ``eval_every`` steps; stop after ``patience`` of them without
    # a new best and keep the best weights. None: train the whole budget (``steps_for``), which stays the maximum.
    validation: float | None = None
    eval_every: int = EVAL_EVERY
    patience: int = PATIENCE

    def __post_init__(self) -> None:
        for name in ("hidden", "n_layers", "batch_size", "steps", "eval_every", "patience"):
            if getattr(self, name) <= 0:
                raise ValueError(f"BCConfig.{name} must be positive, got {getattr(self, name)}")
        if self.validation is not None and not 0 < self.validation <= 0.5:
            raise ValueError(f"BCConfig.validation must be a share in (0, 0.5] of the training samples (or None: no early stopping), got {self.validation}")
        if self.validation is None and (self.eval_every, self.patience) != (EVAL_EVERY, PATIENCE):
            raise ValueError("BCConfig.eval_every and patience are early stopping's: set validation too (the share of samples to stop on)")
        if self.epochs is not None and not self.epochs > 0:
            raise ValueError(f"BCConfig.epochs must be positive (or None for a fixed number of steps), got {self.epochs}")
        if self.graphs not in GRAPH_SAMPLING:
            raise ValueError(f"BCConfig.graphs must be one of {GRAPH_SAMPLING}, got {self.graphs!r}")
        if self.graphs == "bernoulli" and not (self.keep is not None and 0 < self.keep < 1):
            raise ValueError(f"BCConfig.graphs='bernoulli' needs keep, the probability of keeping each variable, in (0, 1), got {self.keep}")
        if self.graphs != "bernoulli" and self.keep is not None:
            raise ValueError(f"BCConfig.keep is the keep probability of graphs='bernoulli', got keep={self.keep} with graphs={self.graphs!r}")
        if self.graphs == "listed":
            listed = tuple(self.listed or ())
            if not listed or any(not bits or set(bits) - {"0", "1"} for bits in listed) or len({len(b) for b in listed}) != 1:
                raise ValueError(f"BCConfig.graphs='listed' needs listed, one or more bit strings of one length ('1' a kept variable), got {self.listed!r}")
            object.__setattr__(self, "listed", listed)  # a list (a config read back from JSON) keys and compares as the tuple
        elif self.listed is not None:
            raise ValueError(f"BCConfig.listed names the graphs of graphs='listed', got listed with graphs={self.graphs!r}")
        if self.lr_schedule not in LR_SCHEDULES:
            raise ValueError(f"BCConfig.lr_schedule must be one of {LR_SCHEDULES}, got {self.lr_schedule!r}")
        if self.conditioning not in CONDITIONINGS:
            raise ValueError(f"BCConfig.conditioning must be one of {CONDITIONINGS}, got {self.conditioning!r}")
        if not self.embedding_scale > 0 or (self.embedding_scale != 1.0 and self.conditioning != "embedding"):
            raise ValueError(f"BCConfig.embedding_scale is a positive scale of conditioning='embedding''s codes, got {self.embedding_scale} with {self.conditioning!r}")
        if self.ema is not None and not 0 < self.ema < 1:
            raise ValueError(f"BCConfig.ema must be a decay in (0, 1) (or None: no weight averaging), got {self.ema}")
        if self.ema is not None and self.validation is not None:
            raise ValueError("BCConfig.ema averages the weights of a fixed budget: it cannot be combined with early stopping (validation)")
        if self.precision not in PRECISIONS:
            raise ValueError(f"BCConfig.precision must be one of {PRECISIONS}, got {self.precision!r}")

    def steps_for(self, n: int) -> int:
        """Optimizer steps on ``n`` samples: ``steps``, or with ``epochs`` set, that many passes over the data
        (``ceil(epochs * n / batch)``) but never fewer than ``steps``, so that small data sets still get a floor."""
        if self.epochs is None:
            return self.steps
        return max(self.steps, math.ceil(self.epochs * n / min(self.batch_size, n)))

    @property
    def stopping(self) -> str:
        """The stopping rule in words, as the diagnosis table stores it (``stopping_overrides`` reads it back)."""
        if self.validation is None:
            return FIXED_BUDGET
        return f"early stopping: validation {self.validation:g} of the episodes, every {self.eval_every} steps, patience {self.patience}, best weights"

    def to_dict(self) -> dict:
        """As cache keys and result hashes see it: ``epochs``, ``precision``, ``keep``, ``listed``, ``lr_schedule``,
        ``conditioning``, ``ema`` and early stopping only where set, so the configs that leave them key as before."""
        out = asdict(self)
        for name, unset in (("epochs", None), ("precision", "float32"), ("keep", None), ("listed", None), ("lr_schedule", "constant"),
                            ("conditioning", "concat"), ("embedding_scale", 1.0), ("ema", None)):
            if out[name] == unset:
                del out[name]
        if self.validation is None:
            for name in ("validation", "eval_every", "patience"):
                del out[name]
        return out


def graph_conditional(config: BCConfig) -> BCConfig:
    """The config that trains the graph-conditional policy (every graph at once): ``config``'s own graph
    distribution where it names one, else uniform graphs (eq. 4.1)."""
    return config if config.graphs != "all-ones" else replace(config, graphs="uniform")


def stopping_overrides(stopping: str) -> dict:
    """The BCConfig fields a stored ``BCConfig.stopping`` stands for (a stored table's reproduce command)."""
    if stopping == FIXED_BUDGET:
        return dict(validation=None, eval_every=EVAL_EVERY, patience=PATIENCE)
    found = re.fullmatch(r"early stopping: validation ([0-9.e-]+) of the episodes, every (\d+) steps, patience (\d+), best weights", stopping)
    if found is None:
        raise ValueError(f"not a BC stopping rule: {stopping!r}")
    return dict(validation=float(found[1]), eval_every=int(found[2]), patience=int(found[3]))


Imitator = GraphConditionalMLP | AtariCNN  # vector states: the MLP f([X * G, G]); Atari frames: the CNN


@dataclass(frozen=True)
class BCResult:
    """A cloned imitator, its loss on its own training samples, and the training throughput.

    With early stopping, the training samples are those left after the validation split, and the
    model holds the weights of ``best_step``, where the validation loss was ``validation_loss``.
    """

    model: Imitator
    train_loss: float
    samples_per_second: float
    steps: int = 0  # the budget, optimizer steps (``BCConfig.steps_for`` of the training samples): the most it may take
    epochs: float = 0.0  # the budget in passes over the training samples: steps * batch / n
    steps_trained: int = 0  # optimizer steps taken: ``steps``, or fewer where early stopping ended training
    best_step: int = 0  # the step whose weights the model holds: ``steps_trained`` without early stopping
    validation_loss: float = float("nan")  # early stopping: the best validation loss (the model's); NaN without
    validation_samples: int = 0
    validation_episodes: int = 0  # the whole episodes held out; 0: the contiguous tail of the samples (or no early stopping)
    validation_history: tuple[tuple[int, float], ...] = ()  # early stopping: every (step, validation loss)


def _held_out(split: ValidationSplit | None) -> dict:
    return {} if split is None else dict(validation_samples=len(split.validation), validation_episodes=split.episodes)


def _stopper(config: BCConfig, model: nn.Module, validation_loss: Callable[[], float], max_steps: int) -> EarlyStopping | None:
    if config.validation is None:
        return None
    return EarlyStopping(model=model, validation_loss=validation_loss, eval_every=config.eval_every, patience=config.patience, max_steps=max_steps)


def learning_rate_at(config: BCConfig, step: int, steps: int) -> float:
    """The rate of optimizer step ``step`` (0-based) of a budget of ``steps``: cosine from learning_rate to 0, or constant."""
    if config.lr_schedule == "constant":
        return config.learning_rate
    return config.learning_rate * 0.5 * (1.0 + math.cos(math.pi * step / steps))


@torch.no_grad()
def ema_update_(average: list[torch.Tensor], weights: list[torch.Tensor], decay: float) -> None:
    """Polyak averaging, in place: a <- decay * a + (1 - decay) * w for each tensor pair."""
    for a, w in zip(average, weights, strict=True):
        a.mul_(decay).add_(w.detach(), alpha=1.0 - decay)


def _fit(
    optimizer: torch.optim.Optimizer, n: int, *, steps: int, batch: int, generator: torch.Generator,
    loss: Callable[[torch.Tensor], torch.Tensor], stopper: EarlyStopping | None, config: BCConfig, model: nn.Module,
) -> tuple[float, dict]:
    """Run the loop (to its end, or until ``stopper`` stops it, then restore its best weights) at ``config``'s
    learning-rate schedule (with ``config.ema``, the model then holds its averaged weights); the seconds it took
    and the result fields that say how training ended."""
    hooks: list[Callable[[int, torch.Tensor], None]] = []
    if config.lr_schedule != "constant":  # the constant rate's loop stays as it was, step for step

        def next_rate(step: int, _loss: torch.Tensor) -> None:  # after step ``step``: the next step's rate
            for group in optimizer.param_groups:
                group["lr"] = learning_rate_at(config, step + 1, steps)

        hooks.append(next_rate)
    weights = list(model.parameters())
    average = [w.detach().clone() for w in weights] if config.ema is not None else None
    if average is not None:
        hooks.append(lambda _step, _loss: ema_update_(average, weights, config.ema))

    def on_step(step: int, step_loss: torch.Tensor) -> None:
        for hook in hooks:
            hook(step, step_loss)

    start = time.perf_counter()
    fit_minibatches(optimizer, n, steps=steps, batch_size=batch, generator=generator, loss=loss, on_step=on_step if hooks else None,
                    should_stop=None if stopper is None else stopper.after_step)
    elapsed = time.perf_counter() - start
    if average is not None:
        with torch.no_grad():
            for w, a in zip(weights, average, strict=True):
                w.copy_(a)
    if stopper is None:
        return elapsed, dict(steps_trained=steps, best_step=steps)
    stopper.restore_best()
    return elapsed, dict(steps_trained=stopper.steps_taken, best_step=stopper.best_step, validation_loss=stopper.best_loss,
                         validation_history=tuple(stopper.history))


def fit_minibatches(
    optimizer: torch.optim.Optimizer,
    n: int,
    *,
    steps: int,
    batch_size: int,
    generator: torch.Generator,
    loss: Callable[[torch.Tensor], torch.Tensor],
    on_step: Callable[[int, torch.Tensor], None] | None = None,
    should_stop: Callable[[int], bool] | None = None,
) -> torch.Tensor | None:
    """The BC loop: ``steps`` optimizer steps, each on ``batch_size`` sample indices drawn from ``generator``.

    ``loss(idx [B]) -> scalar`` is the minibatch's loss; whatever else it draws (a
    graph per sample) it draws from the same generator, after the indices.
    ``on_step(step, loss)`` sees every step (logs); ``should_stop(steps_done)``, after
    each step, ends the loop early when it returns True (early stopping). Returns the
    last step's loss.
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
        if should_stop is not None and should_stop(step + 1):
            break
    return last


def training_graphs(config: BCConfig, n: int, n_vars: int, generator: torch.Generator) -> torch.Tensor:
    """One graph per sample of a minibatch, float [n, N] (the all-ones graph [N] for plain BC), drawn from ``generator``."""
    if config.graphs == "uniform":
        return torch.randint(0, 2, (n, n_vars), generator=generator).float()
    if config.graphs == "bernoulli":
        return (torch.rand((n, n_vars), generator=generator) < config.keep).float()
    if config.graphs == "listed":
        listed = listed_graphs(config, n_vars)
        return listed[torch.randint(len(listed), (n,), generator=generator)]
    return torch.ones(n_vars)


def validation_graphs(config: BCConfig, n: int, n_vars: int, rng: np.random.Generator) -> torch.Tensor:
    """Early stopping's graphs, one per validation sample, drawn once from the split's ``rng`` (as ``training_graphs`` draws)."""
    if config.graphs == "uniform":
        return torch.as_tensor(rng.integers(0, 2, (n, n_vars)), dtype=torch.float32)
    if config.graphs == "bernoulli":
        return torch.as_tensor(rng.random((n, n_vars)) < config.keep, dtype=torch.float32)
    if config.graphs == "listed":
        return listed_graphs(config, n_vars)[torch.as_tensor(rng.integers(0, len(config.listed), n))]
    return torch.ones(n_vars)


def listed_graphs(config: BCConfig, n_vars: int) -> torch.Tensor:
    """``config.listed`` as float graphs [K, N]; a bit string of another length than the ``n_vars`` variables is refused."""
    if len(config.listed[0]) != n_vars:
        raise ValueError(f"BCConfig.listed has graphs over {len(config.listed[0])} variables, the states have {n_vars}")
    return _parsed_graphs(config.listed).clone()  # a copy: the cached table stays as parsed


@functools.lru_cache(maxsize=16)
def _parsed_graphs(listed: tuple[str, ...]) -> torch.Tensor:
    """The bit strings as float graphs [K, N], parsed once per list (training draws from them every step)."""
    return torch.tensor([[float(bit) for bit in bits] for bits in listed])


def train_bc(
    states: np.ndarray,
    actions: np.ndarray,
    *,
    discrete: bool,
    n_actions: int,
    config: BCConfig,
    seed: int,
    groups: tuple[int, ...] | None = None,
    episodes: np.ndarray | None = None,
) -> BCResult:
    """Fit f([X * G, G]) to expert (state, action) pairs; return the model and train loss.

    states: [n, D] float; actions: [n] int (discrete) or [n, k] float.
    n_actions: number of discrete actions, or the action dimension k.
    groups: the variable of each of the D dimensions (graphs are drawn over variables); default one each.
    episodes: the episode of each sample [n], for early stopping's validation split (whole episodes;
    None: the samples are one episode in time order, and the split is its tail).

    With ``config.validation``, the network is fitted (and standardized) on the samples the split leaves,
    and stops on the rest. With ``graphs="uniform"`` the validation loss is eq. 4.1's objective, the mean
    over uniform graphs (with "bernoulli", over its graphs), estimated with one graph per validation sample
    drawn once from the split's generator: every evaluation scores the same (sample, graph) pairs, so losses
    differ by the weights alone.
    """
    if len(states) == 0:
        raise ValueError("behavioural cloning needs at least one demonstration")
    x = torch.as_tensor(np.asarray(states, dtype=np.float32))  # [n, N]
    y = _targets(actions, discrete)
    split, val_graphs = None, None
    if config.validation is not None:
        rng = split_rng(seed)
        split = validation_split(episodes, len(x), config.validation, rng)
        x_val, y_val = x[split.validation], y[split.validation]
        x, y = x[split.train], y[split.train]
    n = x.shape[0]
    generator = torch.Generator().manual_seed(seed)
    model = imitator_for(x, n_actions, discrete=discrete, hidden=config.hidden, n_layers=config.n_layers, generator=generator, groups=groups,
                         conditioning=config.conditioning, embedding_scale=config.embedding_scale)
    n_vars = model.n_vars
    optimizer = torch.optim.Adam(model.parameters(), lr=config.learning_rate, weight_decay=config.weight_decay)
    batch = min(config.batch_size, n)
    if split is not None:
        val_graphs = validation_graphs(config, len(x_val), n_vars, rng)  # [V, N]

    def loss(idx: torch.Tensor) -> torch.Tensor:
        graph = training_graphs(config, len(idx), n_vars, generator)  # [B, N]
        return action_loss(model(x[idx], graph), y[idx], discrete)

    @torch.no_grad()
    def validation_loss() -> float:
        return float(action_loss(model(x_val, val_graphs), y_val, discrete))

    steps = config.steps_for(n)
    model.train()
    elapsed, stopped = _fit(optimizer, n, steps=steps, batch=batch, generator=generator, loss=loss,
                            stopper=_stopper(config, model, validation_loss, steps), config=config, model=model)
    model.eval()
    if split is not None:  # the loss on the samples it was fitted to
        states, actions = np.asarray(states)[split.train], np.asarray(actions)[split.train]
    train_loss = dataset_loss(model, states, actions)
    return BCResult(model=model, train_loss=train_loss, samples_per_second=stopped["steps_trained"] * batch / max(elapsed, 1e-9), steps=steps,
                    epochs=steps * batch / n, **_held_out(split), **stopped)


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
    convolutions on a CPU (bench/bench_atari.py measures both). With
    ``config.validation``, whole episodes (``demos.episode``) are held out to stop
    on (``causalcore.imitation.early_stopping``), their loss in float32 as the
    held-out loss is; the frames are indexed, never copied.
    """
    check_setting(setting)
    _check_frames(demos)
    if config.graphs != "all-ones":
        raise ValueError(f"image behavioural cloning is plain BC (graphs 'all-ones'), got {config.graphs!r}")
    if config.conditioning != "concat":
        raise ValueError(f"conditioning is the vector MLP's graph input; the Atari CNN has none, got {config.conditioning!r}")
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
    split = None if config.validation is None else validation_split(demos.episode, len(frames), config.validation, split_rng(seed))
    rows = None if split is None else torch.as_tensor(split.train)  # [n_train]: the samples the minibatches index
    n = len(frames) if split is None else len(split.train)
    batch = min(config.batch_size, n)
    autocast = config.precision == "bfloat16"

    def loss(idx: torch.Tensor) -> torch.Tensor:
        idx = idx if rows is None else rows[idx]
        x = imitator_states(frames[idx], prev[idx], setting, n_actions)  # [B, 2, 32, 32] uint8
        x = x.contiguous(memory_format=torch.channels_last)
        with torch.autocast("cpu", dtype=torch.bfloat16, enabled=autocast):
            logits = model(x)  # [B, A]
        return nn.functional.cross_entropy(logits.float(), target[idx])

    steps = config.steps_for(n)
    model.train()
    stopper = _stopper(config, model, lambda: atari_dataset_loss(model, demos, setting, rows=split.validation), steps)
    elapsed, stopped = _fit(optimizer, n, steps=steps, batch=batch, generator=generator, loss=loss, stopper=stopper, config=config, model=model)
    model.eval()
    model = model.to(memory_format=torch.contiguous_format)  # saved and evaluated as any other imitator
    train_loss = atari_dataset_loss(model, demos, setting, rows=None if split is None else split.train)
    return BCResult(model=model, train_loss=train_loss, samples_per_second=stopped["steps_trained"] * batch / max(elapsed, 1e-9), steps=steps,
                    epochs=steps * batch / n, **_held_out(split), **stopped)


@torch.inference_mode()
def atari_dataset_loss(
    model: AtariCNN, demos: Demonstrations, setting: str, *, rows: np.ndarray | None = None, batch_rows: int = 1024
) -> float:
    """Mean cross-entropy over a data set (or its samples ``rows``), in chunks of ``batch_rows`` (never a float copy of it)."""
    _check_frames(demos)
    total, n = 0.0, len(demos) if rows is None else len(rows)
    for lo in range(0, n, batch_rows):
        take = slice(lo, min(lo + batch_rows, n)) if rows is None else rows[lo : lo + batch_rows]
        frames = _shared_tensor(demos.obs[take])  # [b, 2, 32, 32]
        prev = torch.as_tensor(demos.prev_action[take, 0], dtype=torch.long)  # [b]
        x = imitator_states(frames, prev, setting, model.n_actions)
        target = torch.as_tensor(demos.action[take], dtype=torch.long)
        total += float(nn.functional.cross_entropy(model(x), target, reduction="sum"))
    return total / n
