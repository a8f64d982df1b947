"""Training the frame VAE (thesis 4.4): its configuration, the ELBO, and the seeded minibatch loop."""

from __future__ import annotations

import math
import time
from dataclasses import asdict, dataclass, fields

import numpy as np
import torch
from torch import nn

from causalcore.envs.frame_views import check_view
from causalcore.imitation.init import seeded_init_
from causalcore.representation.vae import (
    DECODERS,
    ENCODERS,
    FrameVAE,
    _frames_tensor,
    _prev_tensor,
    draw_digit,
    state_shape,
)


@dataclass(frozen=True, kw_only=True)
class VAEConfig:
    """Hyperparameters of the VAE; ``beta`` weighs the KL term (1 = the plain ELBO).

    The frames it sees: ``size`` 32 or 64 pixels, resized from the expert's 84x84 by
    ``downsample`` "area" (the imitator's own 32x32 frames) or "max" (max-pooling,
    ``causalcore.envs.frame_views``). The network: ``decoder`` "deconv", "broadcast"
    (spatial broadcast, ``broadcast_channels`` wide) or "hybrid" (both, logits added), ``coord_conv``
    (x, y input channels), ``frame_diff`` (a |difference| channel, input and target).
    ``beta_warmup``: the KL weight rises linearly from 0 to ``beta`` over these first steps (an
    auto-encoder first, so that small objects are found before the KL term can prune them).
    ``background``: pixels as their distance from the frames' most common grey (the background at 0),
    times ``contrast`` (clipped at 1).
    ``focus_columns`` (lo, hi), fractions of the frame's width, and ``focus_weight``: the pixels of those
    columns weigh ``focus_weight`` times in the likelihood (a sprite confined to a column, Pong's paddles).
    ``encoder``: "conv", or "keypoints" (``keypoints`` spatial soft-argmax points per frame as the first
    ``4 * keypoints`` latents, the rest appearance latents; ``causalcore.representation.vae.FrameVAE``), whose
    own decoder is "heatmap" (Gaussians drawn at the points) though any decoder reads its latents.
    ``appearance_beta`` (keypoint encoder only): the appearance latents' own KL weight, ``beta`` then weighing the
    points' (a tighter squeeze on the latents that can hold the digit, the points left free); None: ``beta`` for all.
    ``keypoint_motion``: the keypoint network reads each frame beside the frames' |difference| (its input only: what
    is reconstructed stays the two frames). ``heatmap_width``: the heatmap decoder's initial Gaussian width on the
    frame's [-1, 1] scale (learned from there; wide, a point far from its object still feels its pull).
    """

    latent_dim: int = 30
    beta: float = 1.0
    steps: int = 5000
    batch_size: int = 128
    lr: float = 1e-3
    seed: int = 0
    channels: tuple[int, int, int] = (32, 64, 64)
    hidden: int = 256
    size: int = 32
    downsample: str = "area"
    decoder: str = "deconv"
    coord_conv: bool = False
    frame_diff: bool = False
    broadcast_channels: int = 32
    beta_warmup: int = 0
    background: bool = False
    focus_columns: tuple[float, float] | None = None
    focus_weight: float = 1.0
    contrast: float = 1.0
    encoder: str = "conv"
    keypoints: int = 4
    appearance_beta: float | None = None
    keypoint_motion: bool = False
    heatmap_width: float = 0.1

    def __post_init__(self) -> None:
        for name in ("latent_dim", "steps", "batch_size", "hidden", "broadcast_channels", "keypoints"):
            if getattr(self, name) <= 0:
                raise ValueError(f"VAEConfig.{name} must be positive, got {getattr(self, name)}")
        if not (self.lr > 0 and math.isfinite(self.lr)):
            raise ValueError(f"VAEConfig.lr must be positive and finite, got {self.lr}")
        if self.beta_warmup < 0:
            raise ValueError(f"VAEConfig.beta_warmup must be non-negative, got {self.beta_warmup}")
        if not (self.beta >= 0 and math.isfinite(self.beta)):
            raise ValueError(f"VAEConfig.beta must be non-negative and finite, got {self.beta}")
        channels = tuple(int(c) for c in self.channels)
        if len(channels) != 3 or min(channels) <= 0:
            raise ValueError(f"VAEConfig.channels must be 3 positive numbers, got {self.channels}")
        object.__setattr__(self, "channels", channels)  # lists (from JSON) become a tuple
        check_view(self.size, self.downsample)
        if not (self.focus_weight > 0 and math.isfinite(self.focus_weight)):
            raise ValueError(f"VAEConfig.focus_weight must be positive and finite, got {self.focus_weight}")
        if not (self.contrast >= 1 and math.isfinite(self.contrast)) or (self.contrast != 1 and not self.background):
            raise ValueError(f"VAEConfig.contrast must be finite, at least 1, and other than 1 only with background=True, got {self.contrast}")
        if self.focus_columns is not None:
            lo, hi = (float(c) for c in self.focus_columns)
            if not 0 <= lo < hi <= 1:
                raise ValueError(f"VAEConfig.focus_columns must be fractions 0 <= lo < hi <= 1 of the width, got {self.focus_columns}")
            object.__setattr__(self, "focus_columns", (lo, hi))
        if self.decoder not in DECODERS:
            raise ValueError(f"VAEConfig.decoder must be one of {DECODERS}, got {self.decoder!r}")
        if self.encoder not in ENCODERS:
            raise ValueError(f"VAEConfig.encoder must be one of {ENCODERS}, got {self.encoder!r}")
        if self.decoder == "heatmap" and self.encoder != "keypoints":
            raise ValueError('VAEConfig.decoder "heatmap" draws keypoints: it needs encoder="keypoints"')
        if (self.keypoints != OPTIONS["keypoints"] or self.keypoint_motion) and self.encoder != "keypoints":
            raise ValueError('VAEConfig.keypoints and keypoint_motion are the keypoint encoder\'s: they need encoder="keypoints"')
        if self.appearance_beta is not None:
            if self.encoder != "keypoints":
                raise ValueError('VAEConfig.appearance_beta weighs the keypoint encoder\'s appearance latents: it needs encoder="keypoints"')
            if not (self.appearance_beta >= 0 and math.isfinite(self.appearance_beta)):
                raise ValueError(f"VAEConfig.appearance_beta must be non-negative and finite, got {self.appearance_beta}")
        if self.heatmap_width != OPTIONS["heatmap_width"] and self.decoder != "heatmap":
            raise ValueError('VAEConfig.heatmap_width is the heatmap decoder\'s: it needs decoder="heatmap"')
        if not (0 < self.heatmap_width <= 2):
            raise ValueError(f"VAEConfig.heatmap_width must lie in (0, 2] (the frame spans [-1, 1]), got {self.heatmap_width}")
        if self.encoder == "keypoints":
            if self.frame_diff:
                raise ValueError("VAEConfig: the keypoint encoder reads each frame alone; frame_diff is for encoder=\"conv\"")
            if self.latent_dim <= 4 * self.keypoints:
                raise ValueError(f"VAEConfig.latent_dim must exceed 4 * keypoints (2 frames, x and y; at least one appearance "
                                 f"latent), got latent_dim={self.latent_dim}, keypoints={self.keypoints}")  # fmt: skip

    def model(self) -> FrameVAE:
        """The untrained network this config describes (PyTorch's default initialization)."""
        return FrameVAE(self.latent_dim, channels=self.channels, hidden=self.hidden, size=self.size, decoder=self.decoder,
                        coord_conv=self.coord_conv, frame_diff=self.frame_diff, broadcast_channels=self.broadcast_channels,
                        background=self.background, contrast=self.contrast, encoder=self.encoder, keypoints=self.keypoints,
                        keypoint_motion=self.keypoint_motion, heatmap_width=self.heatmap_width)  # fmt: skip

    def to_dict(self) -> dict:
        """Plain values; the options after ``hidden`` only where they differ from their default, so a
        config written before they existed names (and hashes to) the same VAE it always did."""
        d = asdict(self)
        d["channels"] = list(self.channels)
        if self.focus_columns is not None:
            d["focus_columns"] = list(self.focus_columns)
        return {k: v for k, v in d.items() if not (k in OPTIONS and v == OPTIONS[k])}

    def latent_betas(self) -> torch.Tensor | None:
        """Each latent's KL weight, [D]: ``beta`` for the keypoint latents, ``appearance_beta`` for the rest (None: ``beta`` for all)."""
        if self.appearance_beta is None:
            return None
        points = 4 * self.keypoints
        return torch.cat([torch.full((points,), self.beta), torch.full((self.latent_dim - points,), self.appearance_beta)])

    def pixel_weights(self) -> torch.Tensor | None:
        """The likelihood's weight of each pixel column, [S] (None: every pixel weighs 1)."""
        if self.focus_columns is None or self.focus_weight == 1.0:
            return None
        lo, hi = self.focus_columns
        centres = (torch.arange(self.size) + 0.5) / self.size  # each column's centre, as a fraction of the width
        return torch.where((centres >= lo) & (centres < hi), self.focus_weight, 1.0)

    def check_study_frames(self) -> None:
        """The study's VAE encodes the demonstrations' and the rollouts' states, in its own view if it has one
        (``causalcore.envs.frame_views``), and its figures draw what it reconstructs as two frames: the options
        that change the frames themselves stay in the bench."""
        if self.frame_diff or self.background:
            raise ValueError("the intervention study's VAE reconstructs the two frames as they are: frame_diff and background "
                             "are screened with bench/repr_levers.py only (its figures show two plain frames)")  # fmt: skip


OPTIONS = dict(size=32, downsample="area", decoder="deconv", coord_conv=False, frame_diff=False, broadcast_channels=32, beta_warmup=0, background=False,
               focus_columns=None, focus_weight=1.0, contrast=1.0, encoder="conv", keypoints=4, appearance_beta=None,
               keypoint_motion=False, heatmap_width=0.1)
# The fields a settings text may set (``parse_vae_settings``): the single numbers, words and switches.
_SETTING_TYPES = {f.name: f.type.removesuffix(" | None") for f in fields(VAEConfig) if f.type in ("int", "float", "str", "bool", "float | None")}
_TRUE, _FALSE = ("true", "1", "yes"), ("false", "0", "no")


def parse_vae_settings(text: str) -> dict:
    """"size=64,downsample=max,beta=0.1" -> VAEConfig overrides, each field's value of its own type, checked
    by the config itself; ``latent_dim`` has its own flag, and tuple fields are set in the flow's ``vae=``."""
    out: dict = {}
    for item in (part.strip() for part in text.split(",") if part.strip()):
        name, sep, value = item.partition("=")
        name, value = name.strip(), value.strip()
        if not sep or not value:
            raise ValueError(f"VAE setting {item!r}: write FIELD=VALUE, e.g. size=64,downsample=max")
        if name == "latent_dim":
            raise ValueError("the number of latents is --latent-dim, not a VAE setting")
        kind = _SETTING_TYPES.get(name)
        if kind is None:
            raise ValueError(f"unknown VAE setting {name!r}; one of {', '.join(sorted(set(_SETTING_TYPES) - {'latent_dim'}))}")
        try:
            if kind == "bool":
                if value.lower() not in _TRUE + _FALSE:
                    raise ValueError
                out[name] = value.lower() in _TRUE
            else:
                out[name] = {"int": int, "float": float, "str": str}[kind](value)
        except ValueError:
            raise ValueError(f"VAE setting {name}: {value!r} is not a{'n' if kind == 'int' else ''} {kind}") from None
    VAEConfig(**out)  # the config's own checks, before any flow starts
    return out


def vae_settings_text(settings: dict) -> str:
    """The text ``parse_vae_settings`` reads back as ``settings`` (a reproducing command's --vae)."""
    return ",".join(f"{k}={str(v).lower() if isinstance(v, bool) else v}" for k, v in settings.items())


def elbo_terms(
    model: FrameVAE,
    frames: torch.Tensor,
    generator: torch.Generator | None,
    column_weights: torch.Tensor | None = None,
    latent_weights: torch.Tensor | None = None,
) -> tuple[torch.Tensor, torch.Tensor]:
    """Per-sample reconstruction nats -log p(s | z), z ~ q(z | s), and KL(q(z | s) || N(0, I)): [B], [B].

    ``generator`` draws the reparameterization noise; None uses the mean (no noise).
    ``column_weights`` [S] weighs each pixel column's nats (``VAEConfig.pixel_weights``).
    ``latent_weights`` [D]: the KL is the sum of each latent's KL times its weight (``VAEConfig.latent_betas``).
    """
    mean, logvar = model.encode(frames)  # [B, D] each
    if generator is None:
        z = mean
    else:
        z = mean + torch.exp(0.5 * logvar) * torch.randn(mean.shape, generator=generator)  # [B, D]
    target = model.targets(frames)  # [B, out, S, S] in [0, 1]
    bce = nn.functional.binary_cross_entropy_with_logits(model.decode_logits(z), target, reduction="none")  # [B, out, S, S]
    if column_weights is not None:
        bce = bce * column_weights  # broadcast over the last (x) axis
    recon = bce.flatten(1).sum(dim=1)  # [B]
    kl_each = 0.5 * (mean.pow(2) + logvar.exp() - 1.0 - logvar)  # [B, D]
    kl = (kl_each if latent_weights is None else kl_each * latent_weights).sum(dim=1)  # [B]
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
    sample_weights: np.ndarray | None = None,
) -> VAEResult:
    """Fit the VAE to uint8 states [n, 2, S, S] (S = ``config.size``) by minibatch Adam on the beta-ELBO.

    With ``prev_action`` [n] (and the game's ``n_actions``) each minibatch
    shows the confounded state, the previous action drawn as a digit
    (``causalcore.envs.atari.imitator_states``); the array itself is never changed
    or copied whole. Minibatches, the initialization and the noise come from
    ``torch.Generator(config.seed)``; the global RNG is left as it was.
    ``sample_weights`` [n] (non-negative, not all zero): minibatches draw state i with probability
    proportional to its weight (with replacement) instead of uniformly.
    """
    source = _frames_tensor(frames, state_shape(config.size))  # [n, 2, S, S] uint8, no copy
    prev = _prev_tensor(prev_action, n_actions, len(source))
    generator = torch.Generator().manual_seed(config.seed)
    with torch.random.fork_rng(devices=[]):  # the layers' default init would advance the global RNG
        model = config.model()
    seeded_init_(model, generator)
    if config.background:
        model.set_background(frames[: min(len(frames), 1000)])
    optimizer = torch.optim.Adam(model.parameters(), lr=config.lr)
    n = len(source)
    batch = min(config.batch_size, n)
    draw_probs = _draw_probabilities(sample_weights, n)
    column_weights = config.pixel_weights()
    latent_betas = config.latent_betas()  # None: one beta for every latent
    losses = np.zeros(config.steps)
    model.train()
    start = time.perf_counter()
    for step in range(config.steps):
        idx = draw_batch(n, batch, draw_probs, generator)  # [B]
        x = source[idx]  # [B, 2, S, S] uint8 (a gathered copy of B states only)
        if prev is not None:
            x = draw_digit(x, prev[idx], n_actions)
        recon, kl = elbo_terms(model, x, generator, column_weights, latent_betas)  # [B], [B] (kl already weighed by latent_betas)
        if latent_betas is None:
            beta = config.beta * min(1.0, (step + 1) / config.beta_warmup) if config.beta_warmup else config.beta
            loss = (recon + beta * kl).mean()
        else:
            warm = min(1.0, (step + 1) / config.beta_warmup) if config.beta_warmup else 1.0
            loss = (recon + warm * kl).mean()
        optimizer.zero_grad(set_to_none=True)
        loss.backward()
        optimizer.step()
        losses[step] = loss.item()
    elapsed = time.perf_counter() - start
    model.eval()
    return VAEResult(model=model, config=config, losses=losses, samples_per_second=config.steps * batch / max(elapsed, 1e-9))


def draw_batch(n: int, batch: int, probs: torch.Tensor | None, generator: torch.Generator) -> torch.Tensor:
    """Minibatch indices [batch]: uniform over the ``n`` states, or by ``probs`` [n] with replacement."""
    if probs is None:
        return torch.randint(0, n, (batch,), generator=generator)
    return torch.multinomial(probs, batch, replacement=True, generator=generator)


def _draw_probabilities(sample_weights: np.ndarray | None, n: int) -> torch.Tensor | None:
    if sample_weights is None:
        return None
    w = np.asarray(sample_weights, dtype=np.float64).reshape(-1)
    if len(w) != n or not np.isfinite(w).all() or (w < 0).any() or w.sum() <= 0:
        raise ValueError(f"sample_weights must be {n} finite non-negative numbers, not all zero")
    return torch.from_numpy(w / w.sum())
