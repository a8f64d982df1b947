"""A variational auto-encoder on Atari's 32x32 two-frame states (thesis section 4.4).

"We simply learn a Variational Auto-Encoder (VAE) to encode the unstructured
input of the Atari pixels into a latent representation ... the individual
dimensions of the latent variables given by the encoder are interpreted as 1
dimensional causal variables" (4.4; 30 or 50 of them, 4.3). Here the state is
the imitator's uint8 [2, 32, 32] (``causalcore.envs.atari``); in the confounded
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
import warnings

import numpy as np
import torch
from torch import nn

from causalcore.envs.atari import STATE_SHAPE, imitator_states

MODEL_KIND = "frame-vae"
LOGVAR_LIMIT = 10.0  # log sigma^2 clamped to +-10: exp() stays finite early in training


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
