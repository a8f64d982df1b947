"""The VAE on 32x32 two-frame states (thesis 4.4): it reconstructs, encodes deterministically, saves, and is seeded."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from causalcore.representation.vae import (
    decode,
    encode,
    latent_traversal,
    pixel_variance,
    reconstruction_mse,
)
from causalcore.representation.vae_serialize import load_vae, save_vae
from causalcore.representation.vae_training import VAEConfig, train_vae

# Small enough for one busy CPU core in a few seconds; the defaults are (32, 64, 64) and 256.
TINY = dict(latent_dim=8, channels=(16, 32, 32), hidden=128, batch_size=32, lr=1e-3)


pytestmark = pytest.mark.usefixtures("one_torch_thread")


def moving_squares(n: int, seed: int, size: int = 8) -> np.ndarray:
    """uint8 [n, 2, 32, 32]: a white square on black, moved by a random velocity from the first frame to the second."""
    rng = np.random.default_rng(seed)
    out = np.zeros((n, 2, 32, 32), np.uint8)
    pos = rng.integers(4, 32 - size - 4, size=(n, 2))
    vel = rng.integers(-3, 4, size=(n, 2))
    for i, ((r, c), (dr, dc)) in enumerate(zip(pos, vel, strict=True)):
        out[i, 0, r - dr : r - dr + size, c - dc : c - dc + size] = 255
        out[i, 1, r : r + size, c : c + size] = 255
    return out


@pytest.fixture(scope="module")
def squares() -> np.ndarray:
    return moving_squares(256, seed=0)


@pytest.fixture(scope="module")
def trained(squares):
    return train_vae(squares, VAEConfig(steps=300, seed=0, **TINY))


def test_reconstruction_beats_half_the_pixel_variance(squares, trained):
    """The mean image scores MSE = the per-pixel variance; the VAE must halve it, on held-out squares too."""
    variance = pixel_variance(squares)
    mean_image = squares.astype(np.float64).mean(0) / 255.0  # what a VAE that ignores its input outputs
    assert np.isclose(np.mean((squares / 255.0 - mean_image) ** 2), variance), "the bound a broken VAE meets exactly"
    assert reconstruction_mse(trained.model, squares) < 0.5 * variance
    held_out = moving_squares(128, seed=1)
    assert reconstruction_mse(trained.model, held_out) < 0.5 * pixel_variance(held_out)
    assert trained.losses[-30:].mean() < trained.losses[:30].mean()
    assert trained.samples_per_second > 0


def test_encoding_is_deterministic_and_batched(squares, trained):
    model = trained.model
    model.train()  # encode switches to eval itself and restores the mode
    a, b = encode(model, squares), encode(model, squares)
    assert model.training
    assert a.dtype == np.float32 and a.shape == (256, 8)
    np.testing.assert_array_equal(a, b)
    np.testing.assert_allclose(encode(model, squares, batch_size=7), a, rtol=1e-5, atol=1e-6)
    images = decode(model, a[:5])
    assert images.shape == (5, 2, 32, 32) and 0.0 <= images.min() and images.max() <= 1.0
    model.eval()


def test_previous_action_is_drawn_per_batch_without_touching_the_frames(squares, trained):
    frames = squares.copy()
    prev = np.arange(len(frames)) % 6
    drawn = encode(trained.model, frames, prev_action=prev, n_actions=6)
    np.testing.assert_array_equal(frames, squares)  # the array is never drawn on
    assert not np.allclose(drawn, encode(trained.model, frames)), "the digit changes the encoding"
    # The baseline is measured on what the VAE reconstructs: the drawn states (the digit's pixels vary too).
    assert pixel_variance(frames, prev_action=prev, n_actions=6) > pixel_variance(frames)
    assert np.isfinite(reconstruction_mse(trained.model, frames, prev_action=prev, n_actions=6))
    with pytest.raises(ValueError, match="needs the game's n_actions"):
        encode(trained.model, frames, prev_action=prev)
    with pytest.raises(ValueError, match="got 3 previous actions for 256 states"):
        encode(trained.model, frames, prev_action=prev[:3], n_actions=6)


def test_same_seed_same_network_and_the_global_rng_untouched(squares):
    before = torch.random.get_rng_state()
    one = train_vae(squares[:64], VAEConfig(steps=3, seed=5, **TINY))
    two = train_vae(squares[:64], VAEConfig(steps=3, seed=5, **TINY))
    other = train_vae(squares[:64], VAEConfig(steps=3, seed=6, **TINY))
    assert torch.equal(before, torch.random.get_rng_state())
    for a, b in zip(one.model.state_dict().values(), two.model.state_dict().values(), strict=True):
        assert torch.equal(a, b)
    np.testing.assert_array_equal(one.losses, two.losses)
    assert not np.array_equal(one.losses, other.losses)


def test_save_load_round_trip_and_bad_files(tmp_path, squares, trained):
    path = save_vae(trained.model, tmp_path / "vae.pt", meta={"config": trained.config.to_dict()})
    assert [p.name for p in tmp_path.iterdir()] == ["vae.pt"], "no temporary file left behind"
    loaded = load_vae(path)
    assert not loaded.training and loaded.config() == trained.model.config()
    np.testing.assert_array_equal(encode(loaded, squares[:32]), encode(trained.model, squares[:32]))
    cut = tmp_path / "cut.pt"
    cut.write_bytes(path.read_bytes()[: path.stat().st_size // 2])
    with pytest.raises(ValueError, match="not a readable VAE file"):
        load_vae(cut)
    foreign = tmp_path / "foreign.pt"
    torch.save({"config": {"kind": "atari-cnn"}, "state_dict": {}}, foreign)
    with pytest.raises(ValueError, match="not a VAE file"):
        load_vae(foreign)
    with pytest.raises(FileNotFoundError, match="no such VAE file"):
        load_vae(tmp_path / "none.pt")


def test_traversal_sweeps_one_dimension_per_row(squares, trained):
    grid, offsets = latent_traversal(trained.model, squares[0], steps=5, dims=[0, 3])
    assert grid.shape == (2, 5, 2, 32, 32) and list(offsets) == [-3.0, -1.5, 0.0, 1.5, 3.0]
    # The middle column is the state's own decoding.
    np.testing.assert_allclose(grid[0, 2], decode(trained.model, encode(trained.model, squares[:1]))[0], atol=1e-6)
    with pytest.raises(ValueError, match=r"latent dimensions must lie in 0\.\.7"):
        latent_traversal(trained.model, squares[0], dims=[8])


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(latent_dim=0), "latent_dim must be positive"),
        (dict(steps=-1), "steps must be positive"),
        (dict(lr=0.0), "lr must be positive"),
        (dict(beta=-1.0), "beta must be non-negative"),
        (dict(channels=(8, 8)), "channels must be 3 positive numbers"),
        (dict(size=48), "32 or 64 pixels"),
        (dict(downsample="nearest"), "downsample must be one of"),
        (dict(decoder="mlp"), "decoder must be one of"),
        (dict(broadcast_channels=0), "broadcast_channels must be positive"),
    ],
)
def test_bad_configs_and_inputs_get_one_line_errors(kwargs, match):
    with pytest.raises(ValueError, match=match):
        VAEConfig(**kwargs)
    assert VAEConfig(channels=[8, 8, 8]).channels == (8, 8, 8)  # JSON lists are accepted


def test_bad_frames_are_refused():
    with pytest.raises(ValueError, match=r"uint8 states \[n, 2, 32, 32\]"):
        train_vae(np.zeros((4, 2, 32, 32), np.float32), VAEConfig(steps=1, **TINY))
    with pytest.raises(ValueError, match=r"uint8 states \[n, 2, 32, 32\]"):
        train_vae(np.zeros((4, 32, 32), np.uint8), VAEConfig(steps=1, **TINY))
    with pytest.raises(ValueError, match="at least one state"):
        train_vae(np.zeros((0, 2, 32, 32), np.uint8), VAEConfig(steps=1, **TINY))


def test_figures_show_reconstructions_and_traversals(tmp_path, squares, trained):
    import pandas as pd

    from causalcore.plots.figures import save_figure
    from causalcore.plots.vae import reconstruction_figure, traversal_figure

    decoded = decode(trained.model, encode(trained.model, squares[:4]))
    recon = save_figure(reconstruction_figure(squares[:4], decoded, title="squares"), tmp_path / "recon.png")
    grid, offsets = latent_traversal(trained.model, squares[0], steps=5)
    info = pd.DataFrame({"dim": range(8), "mi": np.linspace(0, 1, 8)})
    trav = save_figure(traversal_figure(grid, offsets, information=info, title="squares"), tmp_path / "traversal.png")
    for path in (recon, trav):
        assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    with pytest.raises(ValueError, match="one shape"):
        reconstruction_figure(squares[:4], decoded[:3])
    with pytest.raises(ValueError, match="one offset per step"):
        traversal_figure(grid, offsets[:2])


# --- the options: resolution, decoder, CoordConv, the frame-difference channel -----------------------


def test_the_default_network_is_the_32x32_deconvolution_vae_and_old_files_load():
    """Files saved before the options existed hold no key for them: they are the default network."""
    from causalcore.representation.vae import FrameVAE

    model = VAEConfig().model()
    shapes = [tuple(p.shape) for p in model.parameters()]
    assert shapes[0] == (32, 2, 4, 4) and shapes[-2] == (32, 2, 4, 4)  # 2 frames in, 2 frames out (transposed: [in, out, k, k])
    assert sum(p.numel() for p in model.parameters()) == 747_838
    old = dict(kind="frame-vae", latent_dim=30, channels=[32, 64, 64], hidden=256)
    assert FrameVAE.from_config(old).config() == model.config()


@pytest.mark.parametrize(
    "options",
    [
        dict(size=64),
        dict(decoder="broadcast", broadcast_channels=8),
        dict(decoder="hybrid", broadcast_channels=8),
        dict(coord_conv=True, frame_diff=True),
        dict(background=True, beta_warmup=2),
        dict(size=64, decoder="broadcast", broadcast_channels=8, coord_conv=True, frame_diff=True),
    ],
)
def test_every_option_trains_encodes_decodes_and_round_trips(tmp_path, options):
    config = VAEConfig(steps=2, **TINY, **options)
    size, out = config.size, 3 if config.frame_diff else 2
    states = np.random.default_rng(0).integers(0, 256, (8, 2, size, size)).astype(np.uint8)
    result = train_vae(states, config, prev_action=np.arange(8) % 6, n_actions=6)
    z = encode(result.model, states)
    assert z.shape == (8, 8) and decode(result.model, z).shape == (8, out, size, size)
    loaded = load_vae(save_vae(result.model, tmp_path / "vae.pt"))
    np.testing.assert_array_equal(encode(loaded, states), z)
    with pytest.raises(ValueError, match=rf"uint8 states \[n, 2, {size}, {size}\]"):
        encode(result.model, np.zeros((1, 2, 96 - size, 96 - size), np.uint8))


def test_the_difference_channel_is_the_absolute_change_between_the_frames():
    model = VAEConfig(frame_diff=True, **TINY).model()
    states = torch.tensor([[[[10, 200]], [[60, 0]]]], dtype=torch.uint8).expand(1, 2, 1, 2)  # [1, 2, 1, 2]
    targets = model.targets(states)
    np.testing.assert_allclose(targets[0, 2].numpy(), [[50 / 255, 200 / 255]], rtol=1e-6)
    np.testing.assert_allclose(targets[0, :2].numpy(), states[0].numpy() / 255, rtol=1e-6)


def test_the_digit_on_a_64x64_state_is_the_32x32_digit_twice_as_large():
    from causalcore.envs.digits import patch_shape
    from causalcore.representation.vae import draw_digit

    blank32, blank64 = np.full((1, 2, 32, 32), 87, np.uint8), np.full((1, 2, 64, 64), 87, np.uint8)
    small, big = draw_digit(blank32, np.array([4]), 6), draw_digit(blank64, np.array([4]), 6)
    np.testing.assert_array_equal(big, np.kron(small, np.ones((1, 1, 2, 2), np.uint8)))
    rows, cols = patch_shape(6)
    assert (big[..., 2 * rows :, :] == 87).all() and (big[..., :, 2 * cols :] == 87).all()


def test_a_default_config_names_the_same_vae_as_before_the_options_existed():
    """The study hashes the config into its VAE's file name: a default config must not move it."""
    before = dict(latent_dim=30, beta=1.0, steps=5000, batch_size=128, lr=1e-3, seed=0, channels=[32, 64, 64], hidden=256)
    assert VAEConfig().to_dict() == before and VAEConfig(**before) == VAEConfig()
    chosen = VAEConfig(downsample="max", decoder="broadcast").to_dict()
    assert chosen == {**before, "downsample": "max", "decoder": "broadcast"} and VAEConfig(**chosen).decoder == "broadcast"


def test_the_study_takes_any_stored_view_but_refuses_options_that_change_the_frames():
    for options in (dict(decoder="hybrid", coord_conv=True, beta_warmup=10), dict(downsample="max"), dict(size=64, downsample="max")):
        VAEConfig(**options).check_study_frames()  # network options, and the views its demonstrations can store
    for target in (dict(frame_diff=True), dict(background=True)):
        with pytest.raises(ValueError, match="reconstructs the two frames as they are"):
            VAEConfig(**target).check_study_frames()


def test_beta_warms_up_linearly_from_zero():
    """With beta_warmup w the loss at step t weighs the KL by beta * (t + 1) / w: recomputed here from the same draws."""
    from causalcore.representation.vae_training import elbo_terms

    states = moving_squares(32, seed=1)
    config = VAEConfig(steps=3, beta=0.5, beta_warmup=4, **{**TINY, "batch_size": 32})
    warm = train_vae(states, config)
    # replay: the same generator draws (batch indices, init, noise) in the same order, the loss recomputed by hand
    generator = torch.Generator().manual_seed(config.seed)
    with torch.random.fork_rng(devices=[]):
        model = config.model()
    from causalcore.imitation.init import seeded_init_

    seeded_init_(model, generator)
    optimizer = torch.optim.Adam(model.parameters(), lr=config.lr)
    for step in range(3):
        idx = torch.randint(0, 32, (32,), generator=generator)
        recon, kl = elbo_terms(model, torch.from_numpy(states)[idx], generator)
        loss = (recon + 0.5 * (step + 1) / 4 * kl).mean()
        assert loss.item() == pytest.approx(warm.losses[step], rel=1e-5)
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()


def test_background_subtraction_puts_the_commonest_grey_at_zero_and_is_saved():
    states = np.full((4, 2, 32, 32), 87, np.uint8)
    states[:, 1, 3, 3], states[:, 0, 0, 0] = 236, 20
    model = train_vae(states, VAEConfig(steps=1, background=True, **TINY)).model
    assert float(model.background_level) == 87.0
    target = model.targets(torch.from_numpy(states[:1]))[0]
    assert target[1, 3, 3].item() == pytest.approx(149 / 255) and target[0, 0, 0].item() == pytest.approx(67 / 255)
    assert target[1, 10, 10].item() == 0.0
    assert "background_level" in model.state_dict() and "background_level" not in VAEConfig(**TINY).model().state_dict()


def test_the_focus_columns_weigh_their_pixels_nats_and_only_theirs():
    """focus_columns (0.86, 0.91) at 32 pixels: column 28 alone (centre 28.5 / 32 = 0.891; 27 at 0.859, 29 at 0.922)."""
    from causalcore.representation.vae_training import elbo_terms

    config = VAEConfig(focus_columns=(0.86, 0.91), focus_weight=5.0, **{**TINY, "latent_dim": 3})
    weights = config.pixel_weights()
    assert weights.tolist() == [5.0 if c == 28 else 1.0 for c in range(32)]
    assert VAEConfig(focus_columns=(0.86, 0.91)).pixel_weights() is None  # weight 1: the plain likelihood
    assert VAEConfig(focus_columns=(0.86, 0.91)).to_dict()["focus_columns"] == [0.86, 0.91]
    model = config.model()
    frames = torch.from_numpy(moving_squares(4, seed=2))
    plain, _ = elbo_terms(model, frames, None)
    weighted, _ = elbo_terms(model, frames, None, weights)
    mean, _ = model.encode(frames)
    bce = torch.nn.functional.binary_cross_entropy_with_logits(model.decode_logits(mean), model.targets(frames), reduction="none")
    np.testing.assert_allclose(weighted.detach(), (plain + 4.0 * bce[..., 28].sum(dim=(1, 2))).detach(), rtol=1e-5)
    for bad in (dict(focus_columns=(0.5, 0.4)), dict(focus_columns=(0.2, 1.2)), dict(focus_weight=0.0)):
        with pytest.raises(ValueError, match="focus"):
            VAEConfig(**bad)


def test_sample_weights_draw_the_states_in_proportion():
    from causalcore.representation.vae_training import _draw_probabilities, draw_batch

    probs = _draw_probabilities(np.array([0.0, 1.0, 3.0, 0.0]), 4)
    drawn = draw_batch(4, 40_000, probs, torch.Generator().manual_seed(0))
    counts = np.bincount(drawn.numpy(), minlength=4)
    assert counts[0] == counts[3] == 0 and abs(counts[2] / counts[1] - 3.0) < 0.1
    for bad in (np.zeros(4), np.array([1.0, -1.0, 1.0, 1.0]), np.ones(3)):
        with pytest.raises(ValueError, match="sample_weights"):
            _draw_probabilities(bad, 4)


def test_contrast_scales_the_distance_from_the_background_and_clips_at_one(tmp_path):
    states = np.full((4, 2, 32, 32), 87, np.uint8)
    states[:, 1, 3, 3], states[:, 1, 5, 5] = 236, 147  # Pong's ball and paddle greys
    model = train_vae(states, VAEConfig(steps=1, background=True, contrast=4.0, **TINY)).model
    target = model.targets(torch.from_numpy(states[:1]))[0]
    assert target[1, 5, 5].item() == pytest.approx(4 * 60 / 255) and target[1, 3, 3].item() == 1.0 and target[1, 10, 10].item() == 0.0
    save_vae(model, tmp_path / "c.pt")
    assert load_vae(tmp_path / "c.pt").contrast == 4.0
    with pytest.raises(ValueError, match="contrast"):
        VAEConfig(contrast=4.0)  # without background there is no distance to scale
    assert "contrast" not in VAEConfig(background=True).to_dict()
