"""A study's reference levels from the stored rows: over a reader of Pong's frames its own BC levels (over the objects;
the CNN on the regions' max-pooled frames), the CNN's on the area frames beside."""

import pyarrow as pa
import pytest

from causalcore.data.tables import write_rows
from causalcore.studies.stored import stored_diagnosis, study_levels, study_reader


def write_level(root, folder: str, setting: str, seed: int, reward: float, view: str = "") -> None:
    row = dict(env="pong", setting=setting, n_demos=500, seed=seed, train_loss=0.1, test_loss=0.2, reward=reward, reward_std=1.0,
               expert_reward=18.0, n_eval_episodes=2, start="standard", demonstrator="greedy", imitator_view=view)
    write_rows("diagnosis", [row], root / folder / "pong" / f"{setting}-n500-seed{seed}-{view or 'area'}.parquet",
               extra={"demonstrator": pa.string(), "imitator_view": pa.string()})


def test_levels_over_a_reader_are_its_own_bc_levels_with_the_cnns_beside(tmp_path):
    for seed, (cnn, objects, regions) in enumerate(((2.0, 10.0, 15.0), (4.0, 14.0, 17.0))):
        write_level(tmp_path, "references", "original", seed, cnn)
        write_level(tmp_path, "references", "confounded", seed, cnn - 1)
        write_level(tmp_path, "latent_references", "original", seed, objects, "pong-objects")
        write_level(tmp_path, "latent_references", "confounded", seed, objects - 6, "pong-objects")
        write_level(tmp_path, "latent_references", "original", seed, regions, "32max")
        write_level(tmp_path, "latent_references", "confounded", seed, regions - 8, "32max")
    refs = stored_diagnosis(tmp_path, folder="references")
    assert study_levels(tmp_path, refs, "pong", "greedy", 500) == {"expert": 18.0, "BC original": 3.0, "BC confounded": 2.0}
    frames = {"CNN BC original (frames)": 3.0, "CNN BC confounded (frames)": 2.0}
    over = study_levels(tmp_path, refs, "pong", "greedy", 500, representation="pong-objects of 32x32 max frames")
    assert over == pytest.approx({"expert": 18.0, "BC original": 12.0, "BC confounded": 6.0, **frames})
    regions = study_levels(tmp_path, refs, "pong", "greedy", 500, representation="pong-regions of 32x32 max frames")
    assert regions == pytest.approx({"expert": 18.0, "BC original": 16.0, "BC confounded": 8.0, **frames})
    # A regions study runs no CNN on the area frames: its levels are the max-pooled CNN's alone.
    alone = study_levels(tmp_path, refs.iloc[0:0], "pong", "greedy", 500, representation="pong-regions of 32x32 max frames")
    assert alone == pytest.approx({"expert": 18.0, "BC original": 16.0, "BC confounded": 8.0})


def test_a_rows_representation_names_its_reader():
    assert study_reader("pong-objects of 32x32 max frames") == "objects"
    assert study_reader("pong-regions of 32x32 max frames") == "regions"
    assert study_reader("vae latents of 64x64 max frames") == "" and study_reader("") == ""


def test_the_readers_labels_are_the_readers_own_kinds():
    # stored.py names them as strings (it reads tables and imports no network); the rows carry the readers' kinds.
    from causalcore.envs.frame_views import view_name
    from causalcore.representation.objects import OBJECTS_KIND
    from causalcore.representation.regions import REGIONS_KIND, VIEW
    from causalcore.studies.stored import READER_LEVELS_VIEW, READERS

    assert READERS == {"objects": OBJECTS_KIND, "regions": REGIONS_KIND}
    assert READER_LEVELS_VIEW == {"objects": OBJECTS_KIND, "regions": view_name(*VIEW)}
