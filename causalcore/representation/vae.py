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

Options (``VAEConfig``; the default is the network described here): 64x64
frames, a spatial-broadcast or hybrid decoder, CoordConv, a frame-difference
channel, background subtraction, a keypoint encoder (spatial soft-argmax points as
latents) with its heatmap decoder. They are screened side by side on Pong in
``bench/repr_levers.py`` (docs/representation.md).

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

from causalcore.envs.atari import FRAME_SIZE, N_FRAMES, imitator_states
from causalcore.envs.digits import draw_actions_
from causalcore.representation.keypoints import KeypointNet

MODEL_KIND = "frame-vae"
LOGVAR_LIMIT = 10.0  # log sigma^2 clamped to +-10: exp() stays finite early in training


DECODERS = ("deconv", "broadcast", "hybrid", "heatmap")
ENCODERS = ("conv", "keypoints")
KEYPOINT_LOGVAR = math.log(1e-3)  # the keypoint latents' learned log-variance starts at sigma 0.03 (half a pixel of 32)
HEATMAP_WIDTH = 0.1  # the rendered keypoints' default initial Gaussian width, on the [-1, 1] scale (1.6 pixels of 32)
DIGIT_SIZE = 32  # the digit is drawn at 32x32 scale; a 64x64 view gets it twice as large


def state_shape(size: int) -> tuple[int, int, int]:
    """The VAE's input: two frames of ``size`` pixels square."""
    return (N_FRAMES, size, size)


def _coordinates(batch: int, size: int) -> torch.Tensor:
    """x and y of every pixel, each in [-1, 1]: [batch, 2, size, size] (CoordConv; the spatial-broadcast decoder)."""
    ramp = torch.linspace(-1.0, 1.0, size)
    y, x = torch.meshgrid(ramp, ramp, indexing="ij")  # [S, S] each
    return torch.stack([x, y]).expand(batch, 2, size, size)


class BroadcastDecoder(nn.Module):
    """The spatial-broadcast decoder (Watters et al. 2019): z tiled over the image with x, y channels, then 3x3 convolutions.

    Every pixel reads the same z plus its own coordinates, so a position is
    cheapest to decode from latents that hold it as a number (shown there to
    give disentangled, near-linear position latents).
    """

    def __init__(self, latent_dim: int, size: int, channels: int, out_channels: int):
        super().__init__()
        self.size = size
        self.net = nn.Sequential(
            nn.Conv2d(latent_dim + 2, channels, 1), nn.ReLU(),  # [B, c, S, S]: per pixel, from z and its x, y
            nn.Conv2d(channels, channels, 3, padding=1), nn.ReLU(),  # [B, c, S, S]
            nn.Conv2d(channels, channels, 3, padding=1), nn.ReLU(),  # [B, c, S, S]
            nn.Conv2d(channels, out_channels, 1),  # [B, out, S, S] logits
        )  # fmt: skip

    def forward(self, z: torch.Tensor) -> torch.Tensor:
        tiled = z[:, :, None, None].expand(-1, -1, self.size, self.size)  # [B, D, S, S]
        return self.net(torch.cat([tiled, _coordinates(len(z), self.size)], dim=1))


class HeatmapDecoder(nn.Module):
    """Each frame drawn from Gaussian maps rendered at its own keypoints, beside the appearance latents
    tiled over the image and the pixel coordinates (KeyNet, Transporter): a point is cheapest to use as
    the place where its object is drawn. Widths per point and axis are learned (a paddle is tall, the ball small).
    """

    def __init__(self, size: int, keypoints: int, appearance_dim: int, channels: int, width: float = HEATMAP_WIDTH):
        super().__init__()
        self.size, self.keypoints, self.initial_width = size, keypoints, float(width)
        self.log_width = nn.Parameter(torch.full((keypoints, 2), math.log(width)))  # [K, (x, y)]
        self.net = nn.Sequential(
            nn.Conv2d(keypoints + appearance_dim + 2, channels, 1), nn.ReLU(),  # [B*2, c, S, S]
            nn.Conv2d(channels, channels, 3, padding=1), nn.ReLU(),  # [B*2, c, S, S]
            nn.Conv2d(channels, channels, 3, padding=1), nn.ReLU(),  # [B*2, c, S, S]
            nn.Conv2d(channels, 1, 1),  # [B*2, 1, S, S] logits of one frame
        )  # fmt: skip

    def heatmaps(self, points: torch.Tensor) -> torch.Tensor:
        """points [n, K, 2] (x, y in [-1, 1]) -> [n, K, S, S] Gaussians exp(-dx^2 / 2wx^2 - dy^2 / 2wy^2)."""
        ramp = torch.linspace(-1.0, 1.0, self.size)
        width = self.log_width.exp()  # [K, 2]
        gx = torch.exp(-0.5 * ((ramp - points[..., 0:1]) / width[:, 0:1]) ** 2)  # [n, K, S] over columns
        gy = torch.exp(-0.5 * ((ramp - points[..., 1:2]) / width[:, 1:2]) ** 2)  # [n, K, S] over rows
        return gy[..., :, None] * gx[..., None, :]  # [n, K, S(y), S(x)]

    def forward(self, z: torch.Tensor) -> torch.Tensor:
        b = len(z)
        points = z[:, : N_FRAMES * self.keypoints * 2].reshape(b * N_FRAMES, self.keypoints, 2)  # [B*2, K, 2]
        appearance = z[:, N_FRAMES * self.keypoints * 2 :].repeat_interleave(N_FRAMES, dim=0)  # [B*2, A], each frame's copy
        tiled = appearance[:, :, None, None].expand(-1, -1, self.size, self.size)  # [B*2, A, S, S]
        inputs = torch.cat([self.heatmaps(points), tiled, _coordinates(b * N_FRAMES, self.size)], dim=1)
        return self.net(inputs).reshape(b, N_FRAMES, self.size, self.size)  # [B, 2, S, S]


class FrameVAE(nn.Module):
    """q(z | s) = N(mu(s), diag sigma^2(s)) and p(s | z) = Bernoulli(sigmoid(decoder(z))) per pixel.

    ``size``: 32 or 64 pixels per frame (one stride-2 convolution per halving down to 4x4).
    ``frame_diff``: a third channel |frame[t] - frame[t-1]|, in the input and in what is
    reconstructed, so that moving sprites weigh in the likelihood twice.
    ``coord_conv``: x and y channels appended to the encoder's input (CoordConv).
    ``decoder``: "deconv" (the mirror image of the encoder), "broadcast" (:class:`BroadcastDecoder`),
    or "hybrid": the sum of both decoders' logits (the deconvolutions draw what sits still, the
    digit and the score; the broadcast draws what moves), or "heatmap" (:class:`HeatmapDecoder`,
    with ``encoder="keypoints"`` only).
    ``encoder``: "conv" (the convolutions to 4x4 and a hidden layer, every latent from them) or
    "keypoints": the first ``4 * keypoints`` latents are ``keypoints`` (x, y) points per frame
    (:class:`KeypointNet`, linear in an object's position by construction), their means the points and
    their log-variances learned parameters (so the KL term and the interfaces stay those of a VAE);
    the other ``latent_dim - 4 * keypoints`` latents ("appearance") come from the convolutional encoder.
    ``keypoint_motion``: the keypoint network also reads the frames' |difference| (input only).
    ``heatmap_width``: the heatmap decoder's initial Gaussian width (learned from there).
    """

    kind = MODEL_KIND

    def __init__(
        self,
        latent_dim: int = 30,
        *,
        channels: tuple[int, int, int] = (32, 64, 64),
        hidden: int = 256,
        size: int = FRAME_SIZE,
        decoder: str = "deconv",
        coord_conv: bool = False,
        frame_diff: bool = False,
        broadcast_channels: int = 32,
        background: bool = False,
        contrast: float = 1.0,
        encoder: str = "conv",
        keypoints: int = 4,
        keypoint_motion: bool = False,
        heatmap_width: float = HEATMAP_WIDTH,
    ):
        super().__init__()
        if encoder not in ENCODERS:
            raise ValueError(f"encoder must be one of {ENCODERS}, got {encoder!r}")
        self.encoder_kind, self.keypoints = encoder, int(keypoints) if encoder == "keypoints" else 0
        if encoder == "keypoints":
            if frame_diff:
                raise ValueError("the keypoint encoder reads each frame alone: frame_diff is for the convolutional encoder")
            if self.keypoints <= 0 or latent_dim <= N_FRAMES * 2 * self.keypoints:
                raise ValueError(f"the keypoint encoder needs keypoints > 0 and latent_dim above {N_FRAMES * 2} per keypoint "
                                 f"(at least one appearance latent), got keypoints={keypoints}, latent_dim={latent_dim}")  # fmt: skip
        if decoder == "heatmap" and encoder != "keypoints":
            raise ValueError('the heatmap decoder draws keypoints: it needs encoder="keypoints"')
        if latent_dim <= 0:
            raise ValueError(f"latent_dim must be positive, got {latent_dim}")
        if size not in (32, 64):
            raise ValueError(f"the VAE takes frames of 32 or 64 pixels, got {size}")
        if decoder not in DECODERS:
            raise ValueError(f"decoder must be one of {DECODERS}, got {decoder!r}")
        self.latent_dim, self.channels, self.hidden = latent_dim, tuple(channels), hidden
        self.size, self.decoder_kind, self.coord_conv, self.frame_diff = size, decoder, bool(coord_conv), bool(frame_diff)
        self.broadcast_channels, self.background = broadcast_channels, bool(background)
        if contrast != 1.0 and not self.background:
            raise ValueError("contrast scales the distance from the background grey: it needs background=True")
        self.contrast = float(contrast)
        if self.background:  # the game's background grey, set from the training frames (``set_background``)
            self.register_buffer("background_level", torch.zeros(()))
        self.out_channels = N_FRAMES + int(self.frame_diff)
        n_down = int(math.log2(size // 4))  # 32 -> 3, 64 -> 4 halvings to 4x4
        widths = [self.channels[min(i, len(self.channels) - 1)] for i in range(n_down)]
        layers: list[nn.Module] = []
        previous = self.out_channels + 2 * int(self.coord_conv)
        for width in widths:
            layers += [nn.Conv2d(previous, width, 4, stride=2, padding=1), nn.ReLU()]  # halves the side
            previous = width
        self.encoder = nn.Sequential(
            *layers,  # [B, c_last, 4, 4]
            nn.Flatten(),  # [B, 16 * c_last]
            nn.Linear(16 * widths[-1], hidden), nn.ReLU(),  # [B, hidden]
            nn.Linear(hidden, 2 * self.appearance_dim),  # [B, 2D]: mean and log-variance (D: the appearance latents)
        )  # fmt: skip
        if self.keypoints:
            self.keypoint_net = KeypointNet(size, self.keypoints, self.channels[0], keypoint_motion)
            self.keypoint_logvar = nn.Parameter(torch.full((self.n_point_latents,), KEYPOINT_LOGVAR))
        if decoder == "heatmap":
            self.heatmap = HeatmapDecoder(size, self.keypoints, self.appearance_dim, broadcast_channels, heatmap_width)
        if decoder in ("deconv", "hybrid"):
            ups: list[nn.Module] = []
            for width, below in zip(widths[::-1], widths[::-1][1:] + [self.out_channels], strict=True):
                ups += [nn.ConvTranspose2d(width, below, 4, stride=2, padding=1), nn.ReLU()]  # doubles the side
            self.decoder = nn.Sequential(
                nn.Linear(latent_dim, hidden), nn.ReLU(),  # [B, hidden]
                nn.Linear(hidden, 16 * widths[-1]), nn.ReLU(),  # [B, 16 * c_last]
                nn.Unflatten(1, (widths[-1], 4, 4)),  # [B, c_last, 4, 4]
                *ups[:-1],  # [B, out, S, S] logits (no ReLU after the last)
            )  # fmt: skip
        if decoder in ("broadcast", "hybrid"):
            self.broadcast = BroadcastDecoder(latent_dim, size, broadcast_channels, self.out_channels)

    @property
    def n_point_latents(self) -> int:
        """The keypoint latents, first in z: frame (older, newer), then point, then (x, y); 0 for the conv encoder."""
        return N_FRAMES * self.keypoints * 2

    @property
    def appearance_dim(self) -> int:
        """The latents the convolutional encoder gives (all of them for the conv encoder)."""
        return self.latent_dim - self.n_point_latents

    @property
    def state_shape(self) -> tuple[int, int, int]:
        return state_shape(self.size)

    def set_background(self, frames: np.ndarray) -> None:
        """The background grey: the most common pixel value of uint8 ``frames`` (Pong's 87)."""
        self.background_level.fill_(float(np.bincount(np.asarray(frames).reshape(-1), minlength=256).argmax()))

    def targets(self, frames: torch.Tensor) -> torch.Tensor:
        """uint8 states [B, 2, S, S] -> what the decoder reconstructs, in [0, 1]: [B, out, S, S] (the difference channel last).

        With ``background`` each pixel is its distance from the background grey, so that the
        background is 0 and a missed sprite pixel costs the Bernoulli many nats, not a fraction of one;
        ``contrast`` multiplies that distance (clipped at 1), so that a dim sprite (Pong's paddles, 60 grey
        levels from the background) weighs as much as a bright one (the ball, 149). The clip can erase
        the digit: on Pong (grey 87) white is 168 levels away and black 87, both clipped to 1 from a
        contrast of 255 / 87 = 2.93 on, so the drawn action is no longer in what the VAE sees.
        """
        x = frames.to(torch.float32) / 255.0  # [B, 2, S, S]
        if self.background:
            x = (self.contrast * (x - self.background_level / 255.0).abs()).clamp(max=1.0)
        return torch.cat([x, (x[:, 1:] - x[:, :1]).abs()], dim=1) if self.frame_diff else x

    def encode(self, frames: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """frames: uint8 [B, 2, S, S] (or floats in [0, 255]) -> (mean, log-variance), each [B, D]."""
        x = self.targets(frames)  # [B, out, S, S] in [0, 1]
        if self.coord_conv:
            x = torch.cat([x, _coordinates(len(x), self.size)], dim=1)
        mean, logvar = self.encoder(x).chunk(2, dim=-1)  # [B, D] each
        if self.keypoints:
            points = self.keypoint_net(x[:, :N_FRAMES])  # [B, 4K]
            mean = torch.cat([points, mean], dim=1)
            logvar = torch.cat([self.keypoint_logvar.expand(len(points), -1), logvar], dim=1)
        return mean, logvar.clamp(-LOGVAR_LIMIT, LOGVAR_LIMIT)

    def decode_logits(self, z: torch.Tensor) -> torch.Tensor:
        """z: [B, D] -> Bernoulli logits [B, out, S, S]; "hybrid" adds the two decoders' logits."""
        if self.decoder_kind == "deconv":
            return self.decoder(z)
        if self.decoder_kind == "broadcast":
            return self.broadcast(z)
        if self.decoder_kind == "heatmap":
            return self.heatmap(z)
        return self.decoder(z) + self.broadcast(z)

    def config(self) -> dict:
        """The keypoint encoder's keys only where it is used: a conv VAE's file is what it always was."""
        out = dict(kind=self.kind, latent_dim=self.latent_dim, channels=list(self.channels), hidden=self.hidden, size=self.size,
                   decoder=self.decoder_kind, coord_conv=self.coord_conv, frame_diff=self.frame_diff,
                   broadcast_channels=self.broadcast_channels, background=self.background, contrast=self.contrast)  # fmt: skip
        if self.keypoints:
            out |= dict(encoder=self.encoder_kind, keypoints=self.keypoints, keypoint_motion=self.keypoint_net.motion)
        return out | (dict(heatmap_width=self.heatmap.initial_width) if self.decoder_kind == "heatmap" else {})

    @classmethod
    def from_config(cls, config: dict) -> FrameVAE:
        """The keys after ``hidden`` are optional: files saved before they existed are the 32x32 deconvolution VAE."""
        return cls(config["latent_dim"], channels=tuple(config["channels"]), hidden=config["hidden"], size=config.get("size", FRAME_SIZE),
                   decoder=config.get("decoder", "deconv"), coord_conv=config.get("coord_conv", False),
                   frame_diff=config.get("frame_diff", False), broadcast_channels=config.get("broadcast_channels", 32),
                   background=config.get("background", False), contrast=config.get("contrast", 1.0),
                   encoder=config.get("encoder", "conv"), keypoints=config.get("keypoints", 4),
                   keypoint_motion=config.get("keypoint_motion", False), heatmap_width=config.get("heatmap_width", HEATMAP_WIDTH))  # fmt: skip


def draw_digit(states, prev_action, n_actions: int):
    """The confounded view of un-drawn states [B, 2, S, S]: the previous action drawn, at 32x32 scale (twice as large at 64x64)."""
    if states.shape[-1] == DIGIT_SIZE:
        return imitator_states(states, prev_action, "confounded", n_actions)
    out = states.clone() if isinstance(states, torch.Tensor) else np.array(states, copy=True)
    draw_actions_(out, prev_action, n_actions, scale=states.shape[-1] // DIGIT_SIZE)
    return out


@torch.no_grad()
def encode(
    model: FrameVAE,
    frames: np.ndarray,
    batch_size: int = 1024,
    *,
    prev_action: np.ndarray | None = None,
    n_actions: int | None = None,
) -> np.ndarray:
    """The latent means mu(s) of uint8 states [n, 2, S, S]: float32 [n, D], ``batch_size`` at a time.

    Deterministic: the means, not samples, with the model in eval mode (its
    mode is restored afterwards). ``prev_action`` draws the digit first, as in
    :func:`train_vae`.
    """
    if batch_size <= 0:
        raise ValueError(f"batch_size must be positive, got {batch_size}")
    source = _frames_tensor(frames, model.state_shape)
    prev = _prev_tensor(prev_action, n_actions, len(source))
    was_training = model.training
    model.eval()
    try:
        out = np.empty((len(source), model.latent_dim), dtype=np.float32)
        for lo in range(0, len(source), batch_size):
            x = source[lo : lo + batch_size]  # [b, 2, S, S]
            if prev is not None:
                x = draw_digit(x, prev[lo : lo + batch_size], n_actions)
            out[lo : lo + len(x)] = model.encode(x)[0].numpy()
        return out
    finally:
        model.train(was_training)


@torch.no_grad()
def decode(model: FrameVAE, latents: np.ndarray, batch_size: int = 1024) -> np.ndarray:
    """The Bernoulli means sigmoid(decoder(z)) of latents [n, D]: float32 [n, out, S, S] in [0, 1] (out: 2 frames, then the difference channel if any)."""
    if batch_size <= 0:
        raise ValueError(f"batch_size must be positive, got {batch_size}")
    z = torch.as_tensor(np.asarray(latents, dtype=np.float32))
    if z.ndim != 2 or z.shape[1] != model.latent_dim:
        raise ValueError(f"expected latents of shape [n, {model.latent_dim}], got {tuple(z.shape)}")
    was_training = model.training
    model.eval()
    try:
        parts = [torch.sigmoid(model.decode_logits(z[lo : lo + batch_size])) for lo in range(0, len(z), batch_size)]
        return torch.cat(parts).numpy() if parts else np.zeros((0, model.out_channels, model.size, model.size), np.float32)
    finally:
        model.train(was_training)


def _drawn_batches(frames, batch_size: int, prev_action, n_actions: int | None, shape: tuple[int, int, int] | None = None):
    """uint8 batches [b, 2, S, S] of the states, the digit drawn when ``prev_action`` is given."""
    source = _frames_tensor(frames, shape)
    prev = _prev_tensor(prev_action, n_actions, len(source))
    for lo in range(0, len(source), batch_size):
        x = source[lo : lo + batch_size]
        yield x if prev is None else draw_digit(x, prev[lo : lo + batch_size], n_actions)


def reconstruction_mse(
    model: FrameVAE, frames: np.ndarray, batch_size: int = 1024, *, prev_action=None, n_actions: int | None = None
) -> float:
    """Mean squared error per pixel, on the [0, 1] scale, of decode(encode(s)) against s (the two frames).

    ``prev_action`` draws the digit as in :func:`encode` (on the target too).
    """
    total = 0.0
    for x in _drawn_batches(frames, batch_size, prev_action, n_actions, model.state_shape):
        target = model.targets(x)[:, :N_FRAMES].numpy()  # [b, 2, S, S], as the decoder draws them
        recon = decode(model, encode(model, x.numpy(), batch_size))[:, :N_FRAMES]  # the frames, not the difference channel
        total += float(((recon - target) ** 2).sum(dtype=np.float64))
    return total / (len(frames) * math.prod(model.state_shape))


def pixel_variance(frames: np.ndarray, batch_size: int = 4096, *, prev_action=None, n_actions: int | None = None) -> float:
    """The mean over pixels of each pixel's variance across states, on the [0, 1] scale.

    The MSE of the best constant reconstruction (the mean image): a VAE that
    ignores its input scores exactly this, so a working one must beat it.
    ``prev_action`` draws the digit first, as for :func:`reconstruction_mse`.
    """
    total = torch.zeros(np.shape(frames)[1:], dtype=torch.float64)
    total_sq = torch.zeros(np.shape(frames)[1:], dtype=torch.float64)
    for batch in _drawn_batches(frames, batch_size, prev_action, n_actions, shape=None):
        x = batch.to(torch.float64) / 255.0  # [b, 2, S, S]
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
    """Decodings of one state's latent mean with one dimension swept: ([K, steps, out, S, S], offsets [steps]).

    Row k sets z_d = mu_d + t for t in linspace(-span, span, steps), d = dims[k]
    (all dimensions by default), every other dimension at its mean. The prior
    is N(0, 1) per dimension, so span 3 sweeps the range the decoder was trained on.
    """
    if steps < 2 or not span > 0:
        raise ValueError(f"a traversal needs steps >= 2 and a positive span, got steps={steps}, span={span}")
    state = np.asarray(state)
    if state.shape != model.state_shape:
        raise ValueError(f"expected one state of shape {list(model.state_shape)}, got {list(state.shape)}")
    dims = list(range(model.latent_dim)) if dims is None else [int(d) for d in dims]
    if any(d < 0 or d >= model.latent_dim for d in dims):
        raise ValueError(f"latent dimensions must lie in 0..{model.latent_dim - 1}, got {dims}")
    prev = None if prev_action is None else np.array([prev_action])
    mean = encode(model, state[None], prev_action=prev, n_actions=n_actions)[0]  # [D]
    offsets = np.linspace(-span, span, steps, dtype=np.float32)  # [steps]
    z = np.repeat(mean[None, None], len(dims), axis=0).repeat(steps, axis=1)  # [K, steps, D]
    for k, d in enumerate(dims):
        z[k, :, d] += offsets
    images = decode(model, z.reshape(-1, model.latent_dim))  # [K * steps, out, S, S]
    return images.reshape(len(dims), steps, *images.shape[1:]), offsets


# --- input checks ------------------------------------------------------------------------


def _frames_tensor(frames, shape: tuple[int, int, int] | None = (N_FRAMES, FRAME_SIZE, FRAME_SIZE)) -> torch.Tensor:
    """uint8 states [n, *shape] as a tensor on the same memory (no copy); ``shape`` None: any two square frames."""
    if isinstance(frames, torch.Tensor):
        frames = frames.numpy()
    frames = np.asarray(frames)
    ok = frames.ndim == 4 and frames.shape[1] == N_FRAMES and frames.shape[2] == frames.shape[3]
    if frames.dtype != np.uint8 or not ok or (shape is not None and frames.shape[1:] != tuple(shape)):
        want = "[n, 2, S, S]" if shape is None else f"[n, {', '.join(map(str, shape))}]"
        raise ValueError(f"the VAE takes uint8 states {want}, got {frames.dtype} {list(frames.shape)}")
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
