"""Gymnasium ids registered by the user's own module (gym:MODULE:ENV_ID), and the worked example's braking car."""

import sys

import numpy as np
import pytest

from causalcore.envs.environments import env_source_digest, get_spec, make_env, state_dims

BRAKING = "gym:examples.braking:Braking-v0"


def test_a_module_id_is_imported_before_gymnasium_looks_it_up():
    spec = get_spec(BRAKING)
    assert spec.gym_id == "examples.braking:Braking-v0" and spec.state == "vector"
    env = make_env(BRAKING)
    obs, _ = env.reset(seed=0)
    assert obs.shape == (4,) and env.action_space.n == 2
    assert state_dims(BRAKING, "original") == (4, 0)


def test_a_module_outside_sys_path_is_found_in_the_current_directory(tmp_path, monkeypatch):
    (tmp_path / "my_cars.py").write_text(
        "import gymnasium as gym\n"
        "gym.register('MyCartPole-v0', entry_point='gymnasium.envs.classic_control:CartPoleEnv', max_episode_steps=50)\n"
    )
    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(sys, "path", [p for p in sys.path if p not in ("", str(tmp_path))])
    assert get_spec("gym:my_cars:MyCartPole-v0").gym_id == "my_cars:MyCartPole-v0"
    assert len(env_source_digest("gym:my_cars:MyCartPole-v0")) == 64 and env_source_digest("gym:CartPole-v1") == ""


@pytest.mark.parametrize(
    "name, match",
    [
        ("gym:no_such_module_here:Braking-v0", "cannot import module 'no_such_module_here'"),
        ("gym:examples.braking:NoSuchCar-v0", "unknown Gymnasium environment 'examples.braking:NoSuchCar-v0'"),
        ("gym::Braking-v0", "expected gym:MODULE:ENV_ID"),
    ],
)
def test_bad_module_ids_are_one_line(name, match):
    with pytest.raises(ValueError) as err:
        get_spec(name)
    assert match in str(err.value) and "\n" not in str(err.value), str(err.value)


def test_the_brake_light_is_the_previous_action_and_the_driver_ignores_it():
    from examples.braking import expert_action, record

    table, returns = record(3, seed=1)
    obs = np.stack(table.column("obs").to_numpy(zero_copy_only=False))
    action, step = table.column("action").to_numpy(), table.column("step").to_numpy()
    later = step > 0
    np.testing.assert_array_equal(obs[later, 3], action[np.flatnonzero(later) - 1])  # lit iff the previous action braked
    assert (obs[step == 0, 3] == 0).all()
    # What makes the light confusing: braking comes in runs, the light predicts the action far above chance.
    assert np.mean(obs[later, 3] == action[later]) > 0.8 > max(action.mean(), 1 - action.mean())
    assert expert_action(np.array([100.0, 10.0, 10.0])) == 0 and expert_action(np.array([4.0, 10.0, 10.0])) == 1
