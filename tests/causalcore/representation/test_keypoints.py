"""The keypoint (spatial soft-argmax) encoder: expected coordinates by hand, latents laid out as points then appearance."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from causalcore.representation.keypoints import spatial_soft_argmax
from causalcore.representation.vae import FrameVAE, HeatmapDecoder, encode
from causalcore.representation.vae_training import VAEConfig, train_vae

pytestmark = pytest.mark.usefixtures("one_torch_thread")


def test_a_planted_bright_pixel_is_its_own_pixel_centre():
    """Logit 60 at row 3, column 2 of a 5x7 map (zero elsewhere): all the mass is there, and the pixel
    centres lie at linspace(-1, 1), so x = -1 + 2 * 2/6 = -1/3 and y = -1 + 2 * 3/4 = 1/2."""
    logits = torch.zeros(1, 1, 5, 7)
    logits[0, 0, 3, 2] = 60.0
    assert spatial_soft_argmax(logits)[0, 0].tolist() == pytest.approx([-1 / 3, 0.5], abs=1e-6)


def test_the_expected_coordinate_weighs_every_pixel_by_its_softmax_mass():
    """2x2 map, logit log 3 at (row 0, column 1), 0 elsewhere: masses 3/6 there and 1/6 at each other pixel.
    Column 1 (x = +1) holds 4/6, column 0 (x = -1) 2/6: x = 1/3; row 0 (y = -1) holds 4/6: y = -1/3."""
    logits = torch.zeros(2, 3, 2, 2)  # batch and channels: every map computed on its own
    logits[1, 2, 0, 1] = math.log(3.0)
    out = spatial_soft_argmax(logits)
    assert out[1, 2].tolist() == pytest.approx([1 / 3, -1 / 3], abs=1e-6)
    assert out[0, 0].tolist() == pytest.approx([0.0, 0.0], abs=1e-6)  # a flat map: the centre


def test_a_gaussian_blob_is_found_at_its_centre_and_moves_linearly_with_it():
    """A Gaussian bump (sigma 1.5 pixels) centred on pixel (row 10, column 20) of a 32x32 map, as logits 8 * bump:
    symmetric about that pixel and far from the borders, so its expected coordinate is that pixel's centre
    (-1 + 2 * 20/31, -1 + 2 * 10/31); shifted by 5 columns, x moves by exactly 10/31."""
    rows, cols = torch.meshgrid(torch.arange(32.0), torch.arange(32.0), indexing="ij")

    def blob(r, c):
        return 8 * torch.exp(-((rows - r) ** 2 + (cols - c) ** 2) / (2 * 1.5**2))

    here, there = spatial_soft_argmax(torch.stack([blob(10, 20), blob(10, 25)])[:, None])[:, 0]  # [2] each
    # the flat background still holds some mass, pulling towards the map's centre: compute it by hand
    mass = torch.softmax(blob(10, 20).flatten(), 0).view(32, 32)
    ramp = torch.linspace(-1, 1, 32)
    assert here.tolist() == pytest.approx([float((mass.sum(0) * ramp).sum()), float((mass.sum(1) * ramp).sum())], abs=1e-5)
    peaked = spatial_soft_argmax(100 * torch.stack([blob(10, 20), blob(10, 25)])[:, None] / 8)[:, 0]  # background mass ~ 0
    assert peaked[0].tolist() == pytest.approx([-1 + 40 / 31, -1 + 20 / 31], abs=1e-5)
    assert float(peaked[1, 0] - peaked[0, 0]) == pytest.approx(10 / 31, abs=1e-5)
    assert float(there[1] - here[1]) == pytest.approx(0.0, abs=1e-6)  # a shift in x leaves y as it was


def test_a_rendered_heatmap_peaks_at_its_point():
    decoder = HeatmapDecoder(size=32, keypoints=2, appearance_dim=1, channels=4)
    points = torch.tensor([[[-1 + 2 * 5 / 31, -1 + 2 * 9 / 31], [1.0, -1.0]]])  # [1, K=2, (x, y)]: column 5 row 9, the top-right corner
    maps = decoder.heatmaps(points)[0].detach()  # [2, 32, 32]
    assert divmod(int(maps[0].argmax()), 32) == (9, 5) and float(maps[0].max()) == pytest.approx(1.0)
    assert divmod(int(maps[1].argmax()), 32) == (0, 31)


def test_the_keypoint_latents_come_first_and_their_variance_is_learned():
    """latent_dim 11 with 2 points: 2 frames x 2 points x (x, y) = 8 point latents in [-1, 1], then 3 appearance latents."""
    model = FrameVAE(11, channels=(8, 8, 8), hidden=16, decoder="heatmap", encoder="keypoints", keypoints=2, broadcast_channels=4)
    frames = torch.from_numpy(np.random.default_rng(0).integers(0, 256, (5, 2, 32, 32), dtype=np.uint8))
    with torch.no_grad():
        mean, logvar = model.encode(frames)
    assert mean.shape == logvar.shape == (5, 11) and model.n_point_latents == 8 and model.appearance_dim == 3
    assert float(mean[:, :8].abs().max()) <= 1.0
    assert torch.equal(logvar[:, :8], model.keypoint_logvar.expand(5, -1))
    assert model.decode_logits(mean).shape == (5, 2, 32, 32)
    again = FrameVAE.from_config(model.config())
    assert (again.encoder_kind, again.keypoints, again.decoder_kind) == ("keypoints", 2, "heatmap")


def test_the_keypoint_options_leave_a_conv_vae_as_it_was():
    """Defaults serialize as before (no new keys: the caches keyed by the config keep their names)."""
    assert "encoder" not in VAEConfig().to_dict() and "keypoints" not in VAEConfig().to_dict()
    assert "encoder" not in VAEConfig().model().config()
    assert VAEConfig(encoder="keypoints", decoder="heatmap", latent_dim=20).to_dict()["encoder"] == "keypoints"


@pytest.mark.parametrize("settings, match", [
    (dict(decoder="heatmap"), "needs encoder"),
    (dict(keypoints=6), "need encoder"),
    (dict(keypoint_motion=True), "need encoder"),
    (dict(encoder="keypoints", latent_dim=16), "must exceed"),
    (dict(encoder="keypoints", frame_diff=True), "frame_diff"),
    (dict(encoder="pixels"), "encoder must be one of"),
    (dict(encoder="keypoints", heatmap_width=0.3), "needs decoder"),
    (dict(encoder="keypoints", decoder="heatmap", heatmap_width=0.0), "heatmap_width must lie"),
])  # fmt: skip
def test_bad_keypoint_settings_are_one_line_errors(settings, match):
    with pytest.raises(ValueError, match=match):
        VAEConfig(**settings)


def test_a_keypoint_vae_trains_reproducibly():
    frames = np.random.default_rng(1).integers(0, 256, (64, 2, 32, 32), dtype=np.uint8)
    cfg = VAEConfig(latent_dim=9, channels=(8, 8, 8), hidden=16, broadcast_channels=4, batch_size=16, steps=3, encoder="keypoints",
                    keypoints=2, decoder="heatmap", beta=0.1)  # fmt: skip
    a, b = train_vae(frames, cfg), train_vae(frames, cfg)
    assert np.array_equal(a.losses, b.losses) and np.isfinite(a.losses).all()
    assert np.array_equal(encode(a.model, frames), encode(b.model, frames))


def test_appearance_beta_weighs_each_latents_kl_by_hand():
    """latent_betas: beta for the 4K point latents, appearance_beta for the rest; the KL term is the weighted
    sum of the per-latent Gaussian KLs 0.5 (mu^2 + sigma^2 - 1 - log sigma^2), computed here from encode()."""
    from causalcore.representation.vae_training import elbo_terms

    cfg = VAEConfig(latent_dim=7, channels=(8, 8, 8), hidden=16, broadcast_channels=4, encoder="keypoints", keypoints=1,
                    decoder="heatmap", beta=0.1, appearance_beta=2.0)  # fmt: skip
    assert cfg.latent_betas().tolist() == pytest.approx([0.1] * 4 + [2.0] * 3)
    model = cfg.model()
    frames = torch.from_numpy(np.random.default_rng(2).integers(0, 256, (3, 2, 32, 32), dtype=np.uint8))
    with torch.no_grad():
        mean, logvar = model.encode(frames)
        each = 0.5 * (mean**2 + logvar.exp() - 1 - logvar)  # [3, 7]
        _, kl = elbo_terms(model, frames, None, None, cfg.latent_betas())
    assert kl.tolist() == pytest.approx((0.1 * each[:, :4].sum(1) + 2.0 * each[:, 4:].sum(1)).tolist(), rel=1e-5)
    with pytest.raises(ValueError, match="needs encoder"):
        VAEConfig(appearance_beta=1.0)
    assert VAEConfig().latent_betas() is None and "appearance_beta" not in VAEConfig().to_dict()


def test_a_64x64_view_is_halved_once_before_its_points():
    model = FrameVAE(20, channels=(8, 8, 8), hidden=16, size=64, decoder="heatmap", encoder="keypoints", keypoints=4, broadcast_channels=4)
    frames = torch.zeros(2, 2, 64, 64, dtype=torch.uint8)
    with torch.no_grad():
        mean, _ = model.encode(frames)
        maps = model.keypoint_net.net(torch.zeros(4, 1, 64, 64))
        logits = model.decode_logits(mean)
    assert mean.shape == (2, 20) and maps.shape == (4, 4, 32, 32) and logits.shape == (2, 2, 64, 64)
