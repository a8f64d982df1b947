"""The latent intervention study on Pong with a VAE that sees 64x64 max-pooled frames: end to end on a tiny budget."""


import numpy as np
import pytest

from causalcore.data.atari_demos import load_view
from causalcore.data.demonstrations import load_demos
from causalcore.data.paths import experts_dir
from causalcore.data.tables import read_parquet
from causalcore.representation.vae import encode
from causalcore.representation.vae_serialize import load_vae

pytestmark = pytest.mark.slow  # Pong emulators and the expert: minutes


@pytest.mark.usefixtures("prefect_harness")
def test_a_tiny_pong_study_over_latents_of_64x64_max_frames(tmp_path, tiny_pong_study):
    from flows.intervention import intervention_flow

    tiny_pong_study(vae=dict(steps=3, batch_size=16, channels=(8, 16, 16), hidden=32))
    result = intervention_flow(env="pong", methods=["dropout"], seeds=1, n_eval_episodes=1, out=str(tmp_path), experts=str(experts_dir()),
                               latent_dim=4, vae=dict(size=64, downsample="max", decoder="broadcast"))  # fmt: skip
    assert load_vae(result["vae"]["vae_path"]).size == 64 and result["vae"]["view"] == "64max"

    demos = sorted((tmp_path / "demos" / "pong").rglob("*.parquet"))
    viewed = [p for p in demos if p.stem.endswith("-view64max")]
    assert sorted(p.name.split("-")[0] for p in viewed) == ["train", "vae"]
    for path in viewed:  # beside each state its 64x64 view, of the same games as the plain pool of that name
        plain = path.with_name(path.name.replace("-view64max", ""))
        states = load_view(path, 64, "max")
        assert states.shape[1:] == (2, 64, 64) and states.max() > 200
        if plain.exists():  # the training pool: the BC references read it, the latents the viewed one
            np.testing.assert_array_equal(load_demos(plain).obs, load_demos(path).obs)
    # the policy's demonstrations are the VAE's latent means of the 64x64 view, the digit drawn
    train = next(p for p in viewed if p.name.startswith("train"))
    latents = load_demos(next((tmp_path / "latents" / "pong").glob("*.parquet")))
    vae, pool = load_vae(result["vae"]["vae_path"]), load_demos(train)
    expected = encode(vae, load_view(train, 64, "max"), prev_action=pool.prev_action[:, 0], n_actions=6)
    np.testing.assert_allclose(latents.obs, expected, rtol=1e-5, atol=1e-6)

    probes = read_parquet(next((tmp_path / "probes" / "pong").glob("*.parquet"))).to_pandas()
    assert set(probes.resolution) == {"64x64 max"}
    rows = read_parquet(next((tmp_path / "interventions" / "pong").glob("*.parquet"))).to_pandas()
    assert set(rows.representation) == {"vae latents of 64x64 max frames"}
    assert np.isfinite(rows.reward).all()
