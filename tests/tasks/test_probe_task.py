"""The probe task on a real (tiny) Pong recording and a tiny VAE, called as a plain function (``Task.fn``)."""

from __future__ import annotations

import numpy as np
import pytest

from causalcore.data.atari_demos import write_atari_demos
from causalcore.data.tables import SCHEMAS, read_table
from causalcore.representation.vae_training import VAEConfig
from tasks.probes import probe_vae
from tasks.vae import fit_vae

pytestmark = [pytest.mark.usefixtures("one_torch_thread"), pytest.mark.slow]  # a Pong emulator and a VAE: seconds

TINY = VAEConfig(latent_dim=5, channels=(8, 16, 16), hidden=32, steps=10, batch_size=16)


def test_probe_task_writes_the_table_and_its_figure(tmp_path):
    rng = np.random.default_rng(0)
    path = str(write_atari_demos("pong", lambda f: rng.integers(0, 6, len(f)), 120, seed=0, path=tmp_path / "d.parquet", max_steps=40))
    vae = fit_vae.fn("pong", "confounded", path, 120, config=TINY, model_path=str(tmp_path / "vae.pt"))
    out = tmp_path / "probes" / "pong" / "vae.parquet"
    record = probe_vae.fn("pong", "confounded", vae, config=TINY, frames_path=path, n_frames=120, out_path=str(out), figures_dir=str(tmp_path / "figures"))
    df = read_table("probes", tmp_path / "probes")
    assert list(df.columns) == SCHEMAS["probes"].names
    assert list(df[df.metric == "r2"].target) == ["ball_x", "ball_y", "player_y", "enemy_y"]
    action = df[df.target == "prev_action"]
    assert sorted(action.latent) == [-1, 0, 1, 2, 3, 4] and action.r2.between(0, 1).all()
    assert (df.representation == "vae(latents=5,beta=1,steps=10,batch_size=16,channels=[8,16,16],hidden=32)").all() and (df.resolution == "32x32").all()
    assert (df.n_train + df.n_test <= 120).all() and (df[df.target == "player_y"].n_test == 40).all()  # 3 games of 40: the last held out
    assert record["figure"].endswith("probes_pong_confounded.png") and (tmp_path / "figures" / "probes_pong_confounded.png").stat().st_size > 0
    assert record["summary"][0]["n_latents"] == 5
