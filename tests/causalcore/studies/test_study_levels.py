"""A study's reference levels from the stored rows: over Pong's objects, BC over the objects, the CNN's beside."""

import pyarrow as pa
import pytest

from causalcore.data.tables import write_rows
from causalcore.studies.stored import over_objects, stored_diagnosis, study_levels


def write_level(root, folder: str, setting: str, seed: int, reward: float) -> None:
    row = dict(env="pong", setting=setting, n_demos=500, seed=seed, train_loss=0.1, test_loss=0.2, reward=reward, reward_std=1.0,
               expert_reward=18.0, n_eval_episodes=2, start="standard", demonstrator="greedy")
    write_rows("diagnosis", [row], root / folder / "pong" / f"{setting}-n500-seed{seed}-t.parquet", extra={"demonstrator": pa.string()})


def test_levels_over_objects_are_bc_over_the_objects_with_the_cnns_beside(tmp_path):
    for seed, (cnn, objects) in enumerate(((2.0, 10.0), (4.0, 14.0))):
        write_level(tmp_path, "references", "original", seed, cnn)
        write_level(tmp_path, "references", "confounded", seed, cnn - 1)
        write_level(tmp_path, "latent_references", "original", seed, objects)
        write_level(tmp_path, "latent_references", "confounded", seed, objects - 6)
    refs = stored_diagnosis(tmp_path, folder="references")
    assert study_levels(tmp_path, refs, "pong", "greedy", 500) == {"expert": 18.0, "BC original": 3.0, "BC confounded": 2.0}
    over = study_levels(tmp_path, refs, "pong", "greedy", 500, representation="pong-objects of 32x32 max frames")
    assert over == pytest.approx({"expert": 18.0, "BC original": 12.0, "BC confounded": 6.0,
                                  "CNN BC original (frames)": 3.0, "CNN BC confounded (frames)": 2.0})
    assert over_objects("pong-objects of 32x32 max frames") and not over_objects("vae latents of 64x64 max frames") and not over_objects("")
