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
    trained = capsys.readouterr()
    assert f"{ENV}: dqn for 300 steps, hyperparameters: rl-baselines3-zoo hyperparams/dqn.yml CartPole-v1" in trained.out
    # 300 steps, before the zoo's learning_starts (1000): an untrained network, and the output says it is weak.
    assert f"warning: the {ENV} expert's normalized score is" in trained.err
    manifest = json.loads((experts / "manifest.json").read_text())
    assert list(manifest) == [ENV] and manifest[ENV]["env"] == ENV and manifest[ENV]["gym_id"] == "CartPole-v1"
    assert (experts / "gym_CartPole-v1" / "model.zip").is_file() and not list(experts.glob("gym:*"))
    assert verify_expert(ENV, experts)["files"] and load_expert(ENV, experts).env == ENV

    diagnose = ["diagnose", "--env", ENV, "--sizes", "40", "--seeds", "1", "--eval-episodes", "2", "--bc-steps", "10",
                "--experts", str(experts), "--out", str(out)]
    assert main(diagnose) == 0, capsys.readouterr().err
    diagnosed = capsys.readouterr()
    assert f"{ENV} expert: return" in diagnosed.out and "reference 475 (Gymnasium reward_threshold)" in diagnosed.out
    assert len([line for line in diagnosed.err.splitlines() if line.startswith(f"warning: the {ENV} expert")]) == 1
    rows = read_table("diagnosis", out / "diagnosis", env=ENV)
    assert len(rows) == 2 and set(rows.setting) == {"original", "confounded"}
    assert rows.reward.between(1, 500).all()  # CartPole: +1 a step, at most 500 steps
    assert (out / "diagnosis" / "gym_CartPole-v1").is_dir() and (out / "figures" / "fig_3_3_gym_CartPole-v1.png").is_file()
    assert main(["results", "diagnosis", "--env", ENV, "--out", str(out)]) == 0
    assert "gym:CartPole-v1  confounded" in capsys.readouterr().out


def _planted_untrained_expert(experts) -> None:
    """An untrained DQN for CartPole, registered with its checksum as a shipped expert would be."""
    from stable_baselines3 import DQN

    from causalcore.data.experts import register_expert, sha256

    folder = expert_folder(experts, ENV)
    folder.mkdir(parents=True)
    DQN("MlpPolicy", "CartPole-v1", seed=0, device="cpu").save(str(folder / "model.zip"))
    register_expert(experts, {"env": ENV, "gym_id": "CartPole-v1", "algo": "dqn", "files": {"model.zip": sha256(folder / "model.zip")}})


def test_expert_eval_warns_in_one_line_about_a_weak_expert(tmp_path, capsys):
    experts = tmp_path / "experts"
    experts.mkdir()
    _planted_untrained_expert(experts)
    assert main(["expert", "eval", "--env", ENV, "--episodes", "10", "--experts", str(experts)]) == 0
    out, err = capsys.readouterr()
    assert f"{ENV} expert: return" in out and "random policy" in out and "normalized score" in out
    warnings = [line for line in err.splitlines() if line.startswith("warning:")]
    assert len(warnings) == 1 and f"the {ENV} expert's normalized score is" in warnings[0] and "(below 0.8)" in warnings[0]


def test_expert_eval_of_the_shipped_mountaincar_expert_needs_no_warning(capsys):
    assert main(["expert", "eval", "--env", "mountaincar", "--episodes", "10"]) == 0
    out, err = capsys.readouterr()
    # A random policy never reaches the flag in 200 steps: -200, by hand.
    assert "random policy -200.0, reference -110 (Gymnasium reward_threshold)" in out and "warning" not in err


def test_expert_snapshot_writes_the_newest_checkpoint_and_refuses_what_it_cannot_hold(tmp_path, capsys):
    from stable_baselines3 import PPO

    from causalcore.data.resume_snapshot import read_snapshot

    checkpoints, experts = tmp_path / "ckpt", tmp_path / "experts"
    checkpoints.mkdir()
    base = ["expert", "snapshot", "--env", ENV, "--algo", "ppo", "--checkpoints", str(checkpoints), "--experts", str(experts)]
    assert main(base) == 2 and "no readable checkpoint" in capsys.readouterr().err
    model = PPO("MlpPolicy", "CartPole-v1", n_steps=64, batch_size=64, n_epochs=1, seed=0, device="cpu").learn(64)
    model.save(str(checkpoints / "ckpt_64_steps.zip"))
    assert main(base) == 0
    path = experts / "gym_CartPole-v1" / "resume.pt.xz"
    assert f"-> {path} (64 steps" in capsys.readouterr().out and read_snapshot(path).num_timesteps == 64
    err = capsys.readouterr().err if main(["expert", "snapshot", "--env", "mountaincar", "--checkpoints", str(checkpoints)]) == 2 else ""
    assert "not dqn" in err and len(err.strip().splitlines()) == 1
