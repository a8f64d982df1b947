"""The Atari representation tasks, called as plain functions (``Task.fn``: no Prefect API needed)."""

from __future__ import annotations

import numpy as np
import pytest

from causalcore.data.demonstrations import Demonstrations, load_demos, save_demos
from causalcore.imitation.bc import BCConfig
from causalcore.imitation.serialize import load_policy
from causalcore.representation.vae_serialize import load_vae
from causalcore.representation.vae_training import VAEConfig
from tasks.graph_policy import train_graph_policy
from tasks.vae import encode_demos, fit_vae, vae_figures

pytestmark = pytest.mark.usefixtures("one_torch_thread")

TINY = VAEConfig(latent_dim=5, channels=(8, 16, 16), hidden=32, steps=10, batch_size=16)


@pytest.fixture
def frames_path(tmp_path):
    """80 Pong-shaped states (noise) and previous actions, saved as the demonstration writer would."""
    rng = np.random.default_rng(0)
    n = 80
    demos = Demonstrations(
        episode=np.zeros(n, np.int32), step=np.arange(n, dtype=np.int32),
        obs=rng.integers(0, 256, size=(n, 2, 32, 32), dtype=np.uint8), prev_action=rng.integers(0, 6, (n, 1)).astype(np.float32),
        action=rng.integers(0, 6, n), reward=np.zeros(n, np.float32),
    )
    return str(save_demos(demos, tmp_path / "frames.parquet"))


def test_vae_tasks_train_report_and_encode(tmp_path, frames_path):
    record = fit_vae.fn("pong", "confounded", frames_path, 64, config=TINY, model_path=str(tmp_path / "models" / "vae.pt"))
    assert load_vae(record["vae_path"]).latent_dim == 5 and record["latent_dim"] == 5
    assert 0 < record["recon_mse"] and 0 < record["pixel_variance"]
    report = vae_figures.fn("pong", "confounded", record, frames_path, 64, str(tmp_path / "figures"))
    assert [p.rsplit("/", 1)[-1] for p in report["figures"]] == ["vae_pong_confounded_reconstructions.png", "vae_pong_confounded_traversal.png"]
    assert len(report["information"]) == 5 and 0 <= report["digit_dim"] < 5
    latent_path = encode_demos.fn("pong", "confounded", 80, 0, frames_path, record, str(tmp_path / "latents" / "train.parquet"))
    latents = load_demos(latent_path)
    assert latents.obs.dtype == np.float32 and latents.obs.shape == (80, 5)
    policy = train_graph_policy.fn("pong", 80, 0, latent_path, bc=BCConfig(steps=5, hidden=16), model_path=str(tmp_path / "policy.pt"), latent=True)
    assert load_policy(policy["model_path"]).n_vars == 5, "over latents alone: the previous action is not appended again"
