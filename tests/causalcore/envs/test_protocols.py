"""Environment protocols (control step, horizon): they reach the environment, the expert and R_random, and name their files."""

import gymnasium as gym
import numpy as np
import pytest

from causalcore.envs.environments import EnvSpec, get_spec, make_env
from causalcore.envs.rollout import random_policy, run_episodes


@pytest.mark.parametrize("name, frame_skip, horizon", [("hopper-fs4", 4, 1000), ("hopper-fs1", 1, 2000)])
def test_a_made_environment_steps_its_protocols_control_step_and_horizon(name, frame_skip, horizon):
    for setting in ("original", "confounded"):
        env = make_env(name, setting)
        try:
            env.reset(seed=0)
            base = env.unwrapped
            before = float(base.data.time)
            env.step(np.zeros(3, dtype=np.float32))
            # One control step advances the simulation by frame_skip MuJoCo steps of the model's own timestep.
            assert float(base.data.time) - before == pytest.approx(frame_skip * base.model.opt.timestep)
            assert env.spec.max_episode_steps == horizon
        finally:
            env.close()


def test_a_spec_that_changes_the_environment_must_name_its_protocol():
    with pytest.raises(ValueError, match="name the protocol"):
        EnvSpec(name="x", gym_id="Hopper-v5", state="vector", expert_algo="trpo", make_kwargs={"frame_skip": 1})
    assert get_spec("hopper-fs1").protocol == "fs1-h2000" and get_spec("hopper").protocol in ("", "fs1-h2000")


def test_hopper_is_its_default_protocol_with_that_protocols_study_defaults():
    from causalcore.studies.defaults import env_defaults

    default = {"": "hopper-fs4", "fs1-h2000": "hopper-fs1"}[get_spec("hopper").protocol]
    assert get_spec("hopper").make_kwargs == get_spec(default).make_kwargs and env_defaults("hopper") == env_defaults(default)
    assert env_defaults("hopper-fs1").demonstrator == "greedy" and env_defaults("hopper-fs4").demonstrator == "sampled"
    assert get_spec("hopper").expert_name == get_spec("hopper-fs4").expert_name == get_spec("hopper-fs1").expert_name == "hopper"


def test_random_return_is_measured_under_the_protocol():
    from causalcore.data.expert_score import random_policy_return

    space = make_env("hopper").action_space
    raw = lambda: gym.make("Hopper-v5", frame_skip=1, max_episode_steps=2000)  # noqa: E731  independent of the registry
    expected = run_episodes(raw, random_policy(space, 5), 3, seed=5).mean_return
    assert random_policy_return("hopper-fs1", 3, seed=5) == pytest.approx(expected)
    fs4 = run_episodes(lambda: gym.make("Hopper-v5", frame_skip=4, max_episode_steps=1000), random_policy(space, 5), 3, seed=5).mean_return
    assert expected != pytest.approx(fs4)


def test_no_reference_level_of_the_registered_environment_for_another_protocol():
    from causalcore.data.expert_score import reference_return, score_expert

    assert reference_return("hopper-fs1") is None  # Gymnasium's 3,800 is for 1,000 steps at frame skip 4
    assert "under protocol fs1-h2000" in score_expert("hopper-fs1", 6000.0, 10.0).report()


@pytest.mark.slow
def test_the_expert_acts_and_is_evaluated_under_the_protocol():
    from causalcore.data.experts import evaluate_expert, load_expert, read_manifest, verify_expert
    from causalcore.data.paths import experts_dir

    if "hopper" not in read_manifest(experts_dir()):
        pytest.skip("no Hopper expert in experts/manifest.json")
    assert verify_expert("hopper-fs1", experts_dir()) == verify_expert("hopper", experts_dir())  # one expert, every protocol
    expert = load_expert("hopper-fs1", experts_dir())
    raw = lambda: gym.make("Hopper-v5", frame_skip=1, max_episode_steps=2000)  # noqa: E731
    expected = run_episodes(raw, expert.act, 1, seed=3)
    got = evaluate_expert(expert, n_episodes=1, seed=3)
    # The expert hops to the horizon: 2,000 control steps, cut there (the protocol's horizon, not Gymnasium's 1,000).
    assert got.returns[0] == pytest.approx(expected.returns[0]) and got.lengths[0] == expected.lengths[0] == 2000


def test_a_protocol_trains_no_expert_of_its_own(tmp_path):
    from causalcore.data.experts import ExpertError, train_expert

    with pytest.raises(ExpertError, match="protocol of hopper"):
        train_expert("hopper-fs1", tmp_path / "experts")
    assert not (tmp_path / "experts").exists()


def test_experts_train_in_the_environment_as_registered():
    """One expert serves every protocol of its task: it trains (and the manifest scores it) without the protocol's arguments."""
    from causalcore.data.expert_configs import expert_config
    from causalcore.data.experts import make_training_env

    venv = make_training_env(get_spec("hopper-fs1"), expert_config("hopper"), seed=0)
    try:
        inner = venv.venv if hasattr(venv, "venv") else venv  # under VecNormalize where the config normalizes
        assert inner.envs[0].unwrapped.frame_skip == 4 and inner.envs[0].spec.max_episode_steps == 1000
    finally:
        venv.close()
    assert make_env("hopper-fs1", registered=True).unwrapped.frame_skip == 4
