"""A variational auto-encoder on Atari's 32x32 two-frame states (thesis section 4.4).

"We simply learn a Variational Auto-Encoder (VAE) to encode the unstructured
input of the Atari pixels into a latent representation ... the individual
dimensions of the latent variables given by the encoder are interpreted as 1
dimensional causal variables" (4.4; 30 or 50 of them, 4.3). Here the state is
the imitator's uint8 [2, 32, 32] (``causalcore.atari``); in the confounded
setting the previous action is drawn onto it first, so the nuisance lives
*inside* the latents, wherever the VAE put it.

Likelihood: Bernoulli on pixels scaled to [0, 1] (binary cross-entropy with
logits, summed over the 2048 pixels). Why not a Gaussian: with a fixed unit
variance on [0, 1] pixels a pixel's error costs at most 0.5 nats, so the KL
term wins and small objects blur away; the digit (24 white pixels of 1024)
and Pong's ball are exactly the small objects that matter here. Under the
Bernoulli a missed white pixel on black costs many nats. The frames are
close to two-valued (dark background, bright sprites), where the Bernoulli
is also the better model.

The network is DCGAN-shaped: three 4x4 stride-2 convolutions (32 -> 16 -> 8
-> 4), a hidden layer, and the mirror image with transposed convolutions.
Training draws minibatches from the uint8 array itself (each batch is
converted to float on its own; 800,000 states would be 6.5 GB as float32),
seeded by a ``torch.Generator`` (initialization, batches, noise), so the same
frames and config give the same network on the CPU.
"""

from __future__ import annotations

import math
import os
import tempfile
import time
import warnings
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import torch
from torch import nn

from causalcore.atari import STATE_SHAPE, imitator_states

MODEL_KIND = "frame-vae"
LOGVAR_LIMIT = 10.0  # log sigma^2 clamped to +-10: exp() stays finite early in training


@dataclass(frozen=True, kw_only=True)
class VAEConfig:
    """Hyperparameters of the VAE; ``beta`` weighs the KL term (1 = the plain ELBO)."""

    latent_dim: int = 30
    beta: float = 1.0
    steps: int = 5000
    batch_size: int = 128
    lr: float = 1e-3
    seed: int = 0
    channels: tuple[int, int, int] = (32, 64, 64)
    hidden: int = 256

    def __post_init__(self) -> None:
        for name in ("latent_dim", "steps", "batch_size", "hidden"):
            if getattr(self, name) <= 0:
                raise ValueError(f"VAEConfig.{name} must be positive, got {getattr(self, name)}")
        if not (self.lr > 0 and math.isfinite(self.lr)):
            raise ValueError(f"VAEConfig.lr must be positive and finite, got {self.lr}")
        if not (self.beta >= 0 and math.isfinite(self.beta)):
            raise ValueError(f"VAEConfig.beta must be non-negative and finite, got {self.beta}")
        channels = tuple(int(c) for c in self.channels)
        if len(channels) != 3 or min(channels) <= 0:
            raise ValueError(f"VAEConfig.channels must be 3 positive numbers, got {self.channels}")
        object.__setattr__(self, "channels", channels)  # lists (from JSON) become a tuple

    def to_dict(self) -> dict:
        d = asdict(self)
        d["channels"] = list(self.channels)
        return d


class FrameVAE(nn.Module):
    """q(z | s) = N(mu(s), diag sigma^2(s)) and p(s | z) = Bernoulli(sigmoid(decoder(z))) per pixel."""

    kind = MODEL_KIND

    def __init__(self, latent_dim: int = 30, *, channels: tuple[int, int, int] = (32, 64, 64), hidden: int = 256):
        super().__init__()
        if latent_dim <= 0:
            raise ValueError(f"latent_dim must be positive, got {latent_dim}")
        self.latent_dim, self.channels, self.hidden = latent_dim, tuple(channels), hidden
        c1, c2, c3 = self.channels
        frames = STATE_SHAPE[0]
        self.encoder = nn.Sequential(
            nn.Conv2d(frames, c1, 4, stride=2, padding=1), nn.ReLU(),  # [B, c1, 16, 16]
            nn.Conv2d(c1, c2, 4, stride=2, padding=1), nn.ReLU(),  # [B, c2, 8, 8]
            nn.Conv2d(c2, c3, 4, stride=2, padding=1), nn.ReLU(),  # [B, c3, 4, 4]
            nn.Flatten(),  # [B, 16 * c3]
            nn.Linear(16 * c3, hidden), nn.ReLU(),  # [B, hidden]
            nn.Linear(hidden, 2 * latent_dim),  # [B, 2D]: mean and log-variance
        )  # fmt: skip
        self.decoder = nn.Sequential(
            nn.Linear(latent_dim, hidden), nn.ReLU(),  # [B, hidden]
            nn.Linear(hidden, 16 * c3), nn.ReLU(),  # [B, 16 * c3]
            nn.Unflatten(1, (c3, 4, 4)),  # [B, c3, 4, 4]
            nn.ConvTranspose2d(c3, c2, 4, stride=2, padding=1), nn.ReLU(),  # [B, c2, 8, 8]
            nn.ConvTranspose2d(c2, c1, 4, stride=2, padding=1), nn.ReLU(),  # [B, c1, 16, 16]
            nn.ConvTranspose2d(c1, frames, 4, stride=2, padding=1),  # [B, 2, 32, 32] logits
        )  # fmt: skip

    def encode(self, frames: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """frames: uint8 [B, 2, 32, 32] (or floats in [0, 255]) -> (mean, log-variance), each [B, D]."""
        x = frames.to(torch.float32) / 255.0  # [B, 2, 32, 32] in [0, 1]
        mean, logvar = self.encoder(x).chunk(2, dim=-1)  # [B, D] each
        return mean, logvar.clamp(-LOGVAR_LIMIT, LOGVAR_LIMIT)

    def decode_logits(self, z: torch.Tensor) -> torch.Tensor:
        """z: [B, D] -> Bernoulli logits [B, 2, 32, 32]."""
        return self.decoder(z)

    def config(self) -> dict:
        return dict(kind=self.kind, latent_dim=self.latent_dim, channels=list(self.channels), hidden=self.hidden)

    @classmethod
    def from_config(cls, config: dict) -> FrameVAE:
        return cls(config["latent_dim"], channels=tuple(config["channels"]), hidden=config["hidden"])


def elbo_terms(model: FrameVAE, frames: torch.Tensor, generator: torch.Generator | None) -> tuple[torch.Tensor, torch.Tensor]:
    """Per-sample reconstruction nats -log p(s | z), z ~ q(z | s), and KL(q(z | s) || N(0, I)): [B], [B].

    ``generator`` draws the reparameterization noise; None uses the mean (no noise).
    """
    mean, logvar = model.encode(frames)  # [B, D] each
    if generator is None:
        z = mean
    else:
        z = mean + torch.exp(0.5 * logvar) * torch.randn(mean.shape, generator=generator)  # [B, D]
    target = frames.to(torch.float32) / 255.0  # [B, 2, 32, 32]
    bce = nn.functional.binary_cross_entropy_with_logits(model.decode_logits(z), target, reduction="none")
    recon = bce.flatten(1).sum(dim=1)  # [B]
    kl = 0.5 * (mean.pow(2) + logvar.exp() - 1.0 - logvar).sum(dim=1)  # [B]
    return recon, kl


@dataclass(frozen=True)
class VAEResult:
    model: FrameVAE
    config: VAEConfig
    losses: np.ndarray  # [steps] minibatch negative ELBO (beta-weighted), nats per state
    samples_per_second: float

    @property
    def final_loss(self) -> float:
        """The mean minibatch loss over the last tenth of training (one batch is noisy)."""
        tail = max(1, len(self.losses) // 10)
        return float(self.losses[-tail:].mean())


def train_vae(
    frames: np.ndarray,
    config: VAEConfig,
    *,
    prev_action: np.ndarray | None = None,
    n_actions: int | None = None,
) -> VAEResult:
    """Fit the VAE to uint8 states [n, 2, 32, 32] by minibatch Adam on the beta-ELBO.

    With ``prev_action`` [n] (and the game's ``n_actions``) each minibatch
    shows the confounded state, the previous action drawn as a digit
    (``causalcore.atari.imitator_states``); the array itself is never changed
    or copied whole. Minibatches, the initialization and the noise come from
    ``torch.Generator(config.seed)``; the global RNG is left as it was.
    """
    source = _frames_tensor(frames)  # [n, 2, 32, 32] uint8, no copy
    prev = _prev_tensor(prev_action, n_actions, len(source))
    generator = torch.Generator().manual_seed(config.seed)
    with torch.random.fork_rng(devices=[]):  # the layers' default init would advance the global RNG
        model = FrameVAE(config.latent_dim, channels=config.channels, hidden=config.hidden)
    seeded_init_(model, generator)
    optimizer = torch.optim.Adam(model.parameters(), lr=config.lr)
    n = len(source)
    batch = min(config.batch_size, n)
    losses = np.zeros(config.steps)
    model.train()
    start = time.perf_counter()
    for step in range(config.steps):
        idx = torch.randint(0, n, (batch,), generator=generator)  # [B]
        x = source[idx]  # [B, 2, 32, 32] uint8 (a gathered copy of B states only)
        if prev is not None:
            x = imitator_states(x, prev[idx], "confounded", n_actions)
        recon, kl = elbo_terms(model, x, generator)  # [B], [B]
        loss = (recon + config.beta * kl).mean()
        optimizer.zero_grad(set_to_none=True)
        loss.backward()
        optimizer.step()
        losses[step] = loss.item()
    elapsed = time.perf_counter() - start
    model.eval()
    return VAEResult(model=model, config=config, losses=losses, samples_per_second=config.steps * batch / max(elapsed, 1e-9))


@torch.no_grad()
def encode(
    model: FrameVAE,
    frames: np.ndarray,
    batch_size: int = 1024,
    *,
    prev_action: np.ndarray | None = None,
    n_actions: int | None = None,
) -> np.ndarray:
    """The latent means mu(s) of uint8 states [n, 2, 32, 32]: float32 [n, D], ``batch_size`` at a time.

    Deterministic: the means, not samples, with the model in eval mode (its
    mode is restored afterwards). ``prev_action`` draws the digit first, as in
    :func:`train_vae`.
    """
    if batch_size <= 0:
        raise ValueError(f"batch_size must be positive, got {batch_size}")
    source = _frames_tensor(frames)
    prev = _prev_tensor(prev_action, n_actions, len(source))
    was_training = model.training
    model.eval()
    try:
        out = np.empty((len(source), model.latent_dim), dtype=np.float32)
        for lo in range(0, len(source), batch_size):
            x = source[lo : lo + batch_size]  # [b, 2, 32, 32]
            if prev is not None:
                x = imitator_states(x, prev[lo : lo + batch_size], "confounded", n_actions)
            out[lo : lo + len(x)] = model.encode(x)[0].numpy()
        return out
    finally:
        model.train(was_training)


@torch.no_grad()
def decode(model: FrameVAE, latents: np.ndarray, batch_size: int = 1024) -> np.ndarray:
    """The Bernoulli means sigmoid(decoder(z)) of latents [n, D]: float32 [n, 2, 32, 32] in [0, 1]."""
    if batch_size <= 0:
        raise ValueError(f"batch_size must be positive, got {batch_size}")
    z = torch.as_tensor(np.asarray(latents, dtype=np.float32))
    if z.ndim != 2 or z.shape[1] != model.latent_dim:
        raise ValueError(f"expected latents of shape [n, {model.latent_dim}], got {tuple(z.shape)}")
    was_training = model.training
    model.eval()
    try:
        parts = [torch.sigmoid(model.decode_logits(z[lo : lo + batch_size])) for lo in range(0, len(z), batch_size)]
        return torch.cat(parts).numpy() if parts else np.zeros((0, *STATE_SHAPE), np.float32)
    finally:
        model.train(was_training)


def _drawn_batches(frames, batch_size: int, prev_action, n_actions: int | None):
    """uint8 batches [b, 2, 32, 32] of the states, the digit drawn when ``prev_action`` is given."""
    source = _frames_tensor(frames)
    prev = _prev_tensor(prev_action, n_actions, len(source))
    for lo in range(0, len(source), batch_size):
        x = source[lo : lo + batch_size]
        yield x if prev is None else imitator_states(x, prev[lo : lo + batch_size], "confounded", n_actions)


def reconstruction_mse(
    model: FrameVAE, frames: np.ndarray, batch_size: int = 1024, *, prev_action=None, n_actions: int | None = None
) -> float:
    """Mean squared error per pixel, on the [0, 1] scale, of decode(encode(s)) against s.

    ``prev_action`` draws the digit as in :func:`encode` (on the target too).
    """
    total = 0.0
    for x in _drawn_batches(frames, batch_size, prev_action, n_actions):
        target = x.numpy().astype(np.float32) / 255.0  # [b, 2, 32, 32]
        recon = decode(model, encode(model, x.numpy(), batch_size))
        total += float(((recon - target) ** 2).sum(dtype=np.float64))
    return total / (len(frames) * math.prod(STATE_SHAPE))


def pixel_variance(frames: np.ndarray, batch_size: int = 4096, *, prev_action=None, n_actions: int | None = None) -> float:
    """The mean over pixels of each pixel's variance across states, on the [0, 1] scale.

    The MSE of the best constant reconstruction (the mean image): a VAE that
    ignores its input scores exactly this, so a working one must beat it.
    ``prev_action`` draws the digit first, as for :func:`reconstruction_mse`.
    """
    total = torch.zeros(STATE_SHAPE, dtype=torch.float64)
    total_sq = torch.zeros(STATE_SHAPE, dtype=torch.float64)
    for batch in _drawn_batches(frames, batch_size, prev_action, n_actions):
        x = batch.to(torch.float64) / 255.0  # [b, 2, 32, 32]
        total += x.sum(0)
        total_sq += (x * x).sum(0)
    mean = total / len(frames)
    return float((total_sq / len(frames) - mean * mean).clamp_min(0).mean())


@torch.no_grad()
def latent_traversal(
    model: FrameVAE,
    state: np.ndarray,
    *,
    span: float = 3.0,
    steps: int = 7,
    dims: list[int] | None = None,
    prev_action: int | None = None,
    n_actions: int | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Decodings of one state's latent mean with one dimension swept: ([K, steps, 2, 32, 32], offsets [steps]).

    Row k sets z_d = mu_d + t for t in linspace(-span, span, steps), d = dims[k]
    (all dimensions by default), every other dimension at its mean. The prior
    is N(0, 1) per dimension, so span 3 sweeps the range the decoder was trained on.
    """
    if steps < 2 or not span > 0:
        raise ValueError(f"a traversal needs steps >= 2 and a positive span, got steps={steps}, span={span}")
    state = np.asarray(state)
    if state.shape != STATE_SHAPE:
        raise ValueError(f"expected one state of shape {list(STATE_SHAPE)}, got {list(state.shape)}")
    dims = list(range(model.latent_dim)) if dims is None else [int(d) for d in dims]
    if any(d < 0 or d >= model.latent_dim for d in dims):
        raise ValueError(f"latent dimensions must lie in 0..{model.latent_dim - 1}, got {dims}")
    prev = None if prev_action is None else np.array([prev_action])
    mean = encode(model, state[None], prev_action=prev, n_actions=n_actions)[0]  # [D]
    offsets = np.linspace(-span, span, steps, dtype=np.float32)  # [steps]
    z = np.repeat(mean[None, None], len(dims), axis=0).repeat(steps, axis=1)  # [K, steps, D]
    for k, d in enumerate(dims):
        z[k, :, d] += offsets
    images = decode(model, z.reshape(-1, model.latent_dim))  # [K * steps, 2, 32, 32]
    return images.reshape(len(dims), steps, *STATE_SHAPE), offsets


# --- initialization and files -----------------------------------------------------------


def seeded_init_(module: nn.Module, generator: torch.Generator) -> None:
    """PyTorch's default init of (transposed) convolutions and linear layers, drawn from ``generator``."""
    for layer in module.modules():
        if isinstance(layer, nn.Conv2d | nn.ConvTranspose2d | nn.Linear):
            nn.init.kaiming_uniform_(layer.weight, a=math.sqrt(5), generator=generator)
            fan_in, _ = nn.init._calculate_fan_in_and_fan_out(layer.weight)
            bound = 1 / math.sqrt(fan_in)
            nn.init.uniform_(layer.bias, -bound, bound, generator=generator)


def save_vae(model: FrameVAE, path: str | Path, *, meta: dict | None = None) -> Path:
    """Save atomically (a temporary file, then a rename): readers see a whole file or none.

    ``meta``: plain values kept beside the weights (e.g. the training config).
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    os.close(fd)
    try:
        torch.save({"config": model.config(), "state_dict": model.state_dict(), "meta": meta or {}}, tmp)
        os.chmod(tmp, 0o644)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


def load_vae(path: str | Path) -> FrameVAE:
    """Load a saved VAE in eval mode; a truncated or foreign file is a one-line ValueError."""
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"{path}: no such VAE file")
    try:
        # weights_only: a VAE file holds tensors and plain values, never code.
        blob = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as exc:  # truncated zip, foreign pickle, ...
        first = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise ValueError(f"{path}: not a readable VAE file ({first}); delete it and rerun to retrain") from None
    if not isinstance(blob, dict) or blob.get("config", {}).get("kind") != MODEL_KIND:
        raise ValueError(f"{path}: not a VAE file (expected kind {MODEL_KIND!r}); was it saved with causalcore.vae.save_vae?")
    model = FrameVAE.from_config(blob["config"])
    model.load_state_dict(blob["state_dict"])
    model.eval()
    return model


# --- input checks ------------------------------------------------------------------------


def _frames_tensor(frames) -> torch.Tensor:
    """uint8 states [n, 2, 32, 32] as a tensor on the same memory (no copy)."""
    if isinstance(frames, torch.Tensor):
        frames = frames.numpy()
    frames = np.asarray(frames)
    if frames.dtype != np.uint8 or frames.shape[1:] != STATE_SHAPE:
        raise ValueError(f"the VAE takes uint8 states [n, 2, 32, 32], got {frames.dtype} {list(frames.shape)}")
    if len(frames) == 0:
        raise ValueError("the VAE needs at least one state")
    with warnings.catch_warnings():  # Arrow-backed arrays are read-only; they are only read here
        warnings.simplefilter("ignore", UserWarning)
        return torch.from_numpy(np.ascontiguousarray(frames))


def _prev_tensor(prev_action, n_actions: int | None, n: int) -> torch.Tensor | None:
    if prev_action is None:
        return None
    if n_actions is None:
        raise ValueError("drawing the previous action needs the game's n_actions")
    prev = torch.as_tensor(np.asarray(prev_action).reshape(-1).astype(np.int64))
    if len(prev) != n:
        raise ValueError(f"got {len(prev)} previous actions for {n} states")
    return prev
