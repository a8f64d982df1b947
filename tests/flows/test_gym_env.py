"""Any Gymnasium environment, end to end on a tiny budget: train an expert, verify it, diagnose.

gym:CartPole-v1 is used nowhere else in the project. The expert's folder has
a filesystem-safe name; the manifest is keyed by the name the user typed.
"""

import json

from causalcore.data.experts import expert_folder, load_expert, verify_expert
from causalcore.data.tables import read_table
from flows.cli import main

ENV = "gym:CartPole-v1"


def test_expert_folders_are_filesystem_safe(tmp_path):
    assert expert_folder(tmp_path, ENV) == tmp_path / "gym_CartPole-v1"
    assert expert_folder(tmp_path, "gym:ALE/Pong-v5").name == "gym_ALE_Pong-v5"
    assert expert_folder(tmp_path, "mountaincar").name == "mountaincar"


def test_train_an_expert_and_diagnose_a_gymnasium_environment(prefect_harness, tmp_path, capsys):
    experts, out = tmp_path / "experts", tmp_path / "results"
    train = ["expert", "train", "--env", ENV, "--algo", "dqn", "--steps", "300", "--experts", str(experts), "--checkpoints", str(tmp_path / "ckpt")]
    assert main(train) == 0, capsys.readouterr().err
    manifest = json.loads((experts / "manifest.json").read_text())
    assert list(manifest) == [ENV] and manifest[ENV]["env"] == ENV and manifest[ENV]["gym_id"] == "CartPole-v1"
    assert (experts / "gym_CartPole-v1" / "model.zip").is_file() and not list(experts.glob("gym:*"))
    assert verify_expert(ENV, experts)["files"] and load_expert(ENV, experts).env == ENV

    diagnose = ["diagnose", "--env", ENV, "--sizes", "40", "--seeds", "1", "--eval-episodes", "2", "--bc-steps", "10",
                "--experts", str(experts), "--out", str(out)]
    assert main(diagnose) == 0, capsys.readouterr().err
    rows = read_table("diagnosis", out / "diagnosis", env=ENV)
    assert len(rows) == 2 and set(rows.setting) == {"original", "confounded"}
    assert rows.reward.between(1, 500).all()  # CartPole: +1 a step, at most 500 steps
    assert (out / "diagnosis" / "gym_CartPole-v1").is_dir() and (out / "figures" / "fig_3_3_gym_CartPole-v1.png").is_file()
    assert main(["results", "diagnosis", "--env", ENV, "--out", str(out)]) == 0
    assert "gym:CartPole-v1  confounded" in capsys.readouterr().out
