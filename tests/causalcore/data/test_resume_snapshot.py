"""Resumable expert training: SB3 checkpoints, and the committed snapshot that survives a new machine.

CartPole PPO on the RL zoo's settings: 8 environments x 32 steps = 256 steps a
rollout, one minibatch of 256 and 20 epochs, so Adam takes 20 steps a rollout.
SB3's CheckpointCallback saves while the rollout that reaches N steps is
collected, before the update on it: ``ckpt_N_steps.zip`` holds N steps and
20 * (N / 256 - 1) Adam steps, and a resumed run collects that rollout anew.
"""

import copy
import shutil
from dataclasses import replace

import pytest
import torch
from stable_baselines3.common.callbacks import BaseCallback, CheckpointCallback

from causalcore.data.expert_configs import ATARI_PPO, expert_config
from causalcore.data.experts import (
    make_training_env,
    new_model,
    resume_or_start,
    take_snapshot,
    train_expert,
)
from causalcore.data.resume_snapshot import (
    SnapshotError,
    read_snapshot,
    snapshot_of,
    write_snapshot,
)
from causalcore.envs.environments import get_spec

pytestmark = pytest.mark.usefixtures("one_torch_thread")

ENV = "gym:CartPole-v1"
ROLLOUT, ADAM_STEPS_PER_ROLLOUT = 256, 20


def adam_state(model) -> dict:
    """Per parameter: Adam's step counter and both moment tensors."""
    return model.policy.optimizer.state_dict()["state"]


class RecordAt(BaseCallback):
    """A deep copy of the live training state at ``at`` steps, the moment the checkpoint is written."""

    def __init__(self, at: int):
        super().__init__()
        self.at, self.state = at, None

    def _on_step(self) -> bool:
        if self.num_timesteps == self.at:
            self.state = dict(
                num_timesteps=self.num_timesteps,
                policy=copy.deepcopy(self.model.policy.state_dict()),
                optimizer=copy.deepcopy(self.model.policy.optimizer.state_dict()),
            )
        return True


def assert_same_training_state(model, state: dict) -> None:
    assert model.num_timesteps == state["num_timesteps"]
    ours = model.policy.state_dict()
    assert ours.keys() == state["policy"].keys()
    for name, tensor in state["policy"].items():
        assert torch.equal(ours[name], tensor), name
    got, want = model.policy.optimizer.state_dict(), state["optimizer"]
    assert got["param_groups"] == want["param_groups"]  # learning rate, betas, eps, parameter order
    assert got["state"].keys() == want["state"].keys() and len(want["state"]) == len(want["param_groups"][0]["params"]) > 0
    for k, moments in want["state"].items():
        assert torch.equal(torch.as_tensor(got["state"][k]["step"]), torch.as_tensor(moments["step"]))
        assert torch.equal(got["state"][k]["exp_avg"], moments["exp_avg"])
        assert torch.equal(got["state"][k]["exp_avg_sq"], moments["exp_avg_sq"])


def adam_steps(model) -> int:
    steps = {int(torch.as_tensor(s["step"])) for s in adam_state(model).values()}
    assert len(steps) == 1, steps
    return steps.pop()


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    """Two rollouts of CartPole PPO, checkpointed by SB3's CheckpointCallback every rollout (as `ccil expert train` does).

    Returns the spec, the configuration (a budget of three rollouts), the live state at the second checkpoint, the folder.
    """
    folder = tmp_path_factory.mktemp("ckpt")
    spec, config = get_spec(ENV), expert_config(ENV, "ppo", steps=3 * ROLLOUT)
    model = new_model(spec, config, make_training_env(spec, config, seed=0), seed=0, device="cpu")
    record = RecordAt(2 * ROLLOUT)
    model.learn(2 * ROLLOUT, callback=[CheckpointCallback(save_freq=ROLLOUT // config.n_envs, save_path=str(folder), name_prefix="ckpt"), record])
    assert (folder / f"ckpt_{2 * ROLLOUT}_steps.zip").is_file() and adam_steps(model) == 2 * ADAM_STEPS_PER_ROLLOUT
    # By hand: at the second checkpoint one update had been made (20 Adam steps).
    assert {int(torch.as_tensor(s["step"])) for s in record.state["optimizer"]["state"].values()} == {ADAM_STEPS_PER_ROLLOUT}
    return spec, config, record.state, folder


def _resume(spec, config, checkpoint_dir, snapshot):
    return resume_or_start(spec, config, make_training_env(spec, config, seed=0), checkpoint_dir, snapshot, seed=0, device="cpu")


def _go_on(model, config):
    """Train on to the configured steps as train_expert does, and return the model."""
    model.learn(config.steps - model.num_timesteps, reset_num_timesteps=model.num_timesteps == 0)
    return model


def test_training_resumes_from_a_checkpoint_to_the_same_step_count_and_optimizer_state(trained, tmp_path):
    spec, config, live, folder = trained
    resumed, _, origin = _resume(spec, config, folder, tmp_path / "no_snapshot.pt.xz")
    assert origin.startswith("resuming from checkpoint") and f"ckpt_{2 * ROLLOUT}_steps.zip" in origin
    assert_same_training_state(resumed, live)
    # It goes on from there to the budget: one more rollout, 20 more Adam steps (a fresh optimizer would count 20).
    _go_on(resumed, config)
    assert resumed.num_timesteps == 3 * ROLLOUT and adam_steps(resumed) == 2 * ADAM_STEPS_PER_ROLLOUT


def test_snapshot_round_trips(trained, tmp_path):
    spec, config, live, folder = trained
    model = _resume(spec, config, folder, tmp_path / "none.pt.xz")[0]
    path = tmp_path / "experts" / "gym_CartPole-v1" / "resume.pt.xz"
    write_snapshot(snapshot_of(model, ENV, "ppo", source="ckpt_512_steps.zip"), path)
    back = read_snapshot(path)
    assert (back.env, back.algo, back.num_timesteps, back.source) == (ENV, "ppo", 2 * ROLLOUT, "ckpt_512_steps.zip")
    assert_same_training_state(_as_model(back), live)
    # Replaced, not added: a second write leaves one file and no temporary ones.
    write_snapshot(snapshot_of(model, ENV, "ppo"), path)
    assert [p.name for p in path.parent.iterdir()] == ["resume.pt.xz"]


def _as_model(snapshot):
    """A stand-in with the attributes assert_same_training_state reads, from a snapshot's dictionaries."""
    from types import SimpleNamespace

    policy = SimpleNamespace(state_dict=lambda: snapshot.policy, optimizer=SimpleNamespace(state_dict=lambda: snapshot.optimizer))
    return SimpleNamespace(num_timesteps=snapshot.num_timesteps, policy=policy)


def test_a_new_machine_resumes_from_the_committed_snapshot(trained, tmp_path):
    spec, config, live, folder = trained
    snapshot = tmp_path / "resume.pt.xz"
    folder = shutil.copytree(folder, tmp_path / "ckpt")
    (folder / "ckpt_999999_steps.zip").write_bytes(b"cut short while written")  # the newest, unreadable: skipped
    assert take_snapshot(ENV, folder, snapshot, "ppo").source == f"ckpt_{2 * ROLLOUT}_steps.zip"
    empty = tmp_path / "checkpoints"  # a new machine: no local checkpoints
    empty.mkdir()
    resumed, _, origin = _resume(spec, config, empty, snapshot)
    assert origin.startswith("resuming from snapshot")
    assert_same_training_state(resumed, live)
    _go_on(resumed, config)
    assert resumed.num_timesteps == 3 * ROLLOUT and adam_steps(resumed) == 2 * ADAM_STEPS_PER_ROLLOUT


def test_the_newest_of_checkpoints_and_snapshot_wins(trained, tmp_path, capsys):
    spec, config, live, folder = trained
    model = _resume(spec, config, folder, tmp_path / "none.pt.xz")[0]
    older = tmp_path / "older.pt.xz"
    write_snapshot(replace(snapshot_of(model, ENV, "ppo"), num_timesteps=2 * ROLLOUT - 8), older)
    assert _resume(spec, config, folder, older)[2].startswith("resuming from checkpoint")
    newer = tmp_path / "newer.pt.xz"
    write_snapshot(replace(snapshot_of(model, ENV, "ppo"), num_timesteps=2 * ROLLOUT + 8), newer)
    resumed, _, origin = _resume(spec, config, folder, newer)
    assert origin.startswith("resuming from snapshot") and resumed.num_timesteps == 2 * ROLLOUT + 8
    # train_expert itself (on a copy of the checkpoints): from the local checkpoint on to the budget, saved and scored.
    copy_dir = shutil.copytree(folder, tmp_path / "ckpt")
    entry = train_expert(ENV, tmp_path / "expert", algo="ppo", steps=3 * ROLLOUT, checkpoint_dir=copy_dir, checkpoint_every=ROLLOUT,
                         snapshot=older, device="cpu")
    assert f"resuming from checkpoint {copy_dir / f'ckpt_{2 * ROLLOUT}_steps.zip'}" in capsys.readouterr().out
    assert entry["steps"] == 3 * ROLLOUT and (copy_dir / f"ckpt_{3 * ROLLOUT}_steps.zip").is_file()
    assert entry["hyperparams_source"] == "rl-baselines3-zoo hyperparams/ppo.yml CartPole-v1" and "random_return_mean" in entry


def test_snapshots_of_another_run_or_of_dqn_are_refused(trained, tmp_path):
    spec, config, live, folder = trained
    model = _resume(spec, config, folder, tmp_path / "none.pt.xz")[0]
    other = tmp_path / "other.pt.xz"
    write_snapshot(replace(snapshot_of(model, "gym:Acrobot-v1", "ppo"), num_timesteps=10 * ROLLOUT), other)
    with pytest.raises(SnapshotError, match="of gym:Acrobot-v1 .ppo., not gym:CartPole-v1"):
        _resume(spec, config, folder, other)
    with pytest.raises(SnapshotError, match="not dqn"):
        take_snapshot(ENV, folder, tmp_path / "x.pt.xz", "dqn")
    garbage = tmp_path / "garbage.pt.xz"
    garbage.write_bytes(b"not xz")
    with pytest.raises(SnapshotError, match="unreadable resume snapshot"):
        read_snapshot(garbage)


@pytest.mark.slow  # PPO on Atari frames, trained and resumed: tens of seconds
def test_an_atari_cnn_policy_resumes_from_its_checkpoint_and_from_a_snapshot(tmp_path):
    """The Atari shape, as `ccil expert train --env enduro` writes it: PPO CnnPolicy on 84x84x4 frames, SB3 checkpoints."""
    spec = get_spec("enduro")
    config = replace(ATARI_PPO, n_envs=1, steps=48, hyperparams={**ATARI_PPO.hyperparams, "n_steps": 16, "batch_size": 16, "n_epochs": 1})
    model = new_model(spec, config, make_training_env(spec, config, seed=0), seed=0, device="cpu")
    folder, record = tmp_path / "ckpt", RecordAt(32)
    model.learn(32, callback=[CheckpointCallback(save_freq=16, save_path=str(folder), name_prefix="ckpt"), record])
    assert {int(torch.as_tensor(s["step"])) for s in record.state["optimizer"]["state"].values()} == {1}  # one update before 32
    resumed, _, origin = _resume(spec, config, folder, tmp_path / "none.pt.xz")
    assert origin.startswith("resuming from checkpoint") and "ckpt_32_steps.zip" in origin
    assert_same_training_state(resumed, record.state)
    path = tmp_path / "experts" / "enduro" / "resume.pt.xz"
    assert take_snapshot("enduro", folder, path).num_timesteps == 32
    fresh, _, origin = _resume(spec, config, tmp_path / "none", path)
    assert origin.startswith("resuming from snapshot") and fresh.num_timesteps == 32
    assert_same_training_state(fresh, record.state)
    _go_on(fresh, config)
    assert fresh.num_timesteps == 48 and adam_steps(fresh) == 2
