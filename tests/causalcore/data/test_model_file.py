"""A user's own stable-baselines3 model as the expert (--expert PATH): its algorithm read from the archive, its spaces checked."""

import numpy as np
import pytest

from causalcore.data.experts import ExpertError, load_model_file

BRAKING = "gym:examples.braking:Braking-v0"


def test_a_model_of_the_environment_loads_with_its_own_algorithm(tmp_path):
    import gymnasium as gym
    from stable_baselines3 import DQN

    import examples.braking  # noqa: F401  (registers Braking-v0)

    DQN("MlpPolicy", gym.make("Braking-v0"), seed=0, device="cpu").save(str(tmp_path / "driver.zip"))
    expert = load_model_file(tmp_path / "driver.zip", BRAKING)
    assert type(expert.model).__name__ == "DQN"
    actions = expert.act(np.zeros((5, 4), dtype=np.float32))
    assert actions.shape == (5,) and set(actions.tolist()) <= {0, 1}


def test_a_model_of_another_environment_or_no_model_is_refused(tmp_path):
    from stable_baselines3 import PPO

    PPO("MlpPolicy", "Pendulum-v1", seed=0, device="cpu", n_steps=64).save(str(tmp_path / "pendulum.zip"))
    with pytest.raises(ExpertError, match=r"the model acts on Box\(.*\(3,\).* -> Box.*, the gym:examples.braking:Braking-v0 environment has"):
        load_model_file(tmp_path / "pendulum.zip", BRAKING)
    with pytest.raises(ExpertError, match="no such expert model file"):
        load_model_file(tmp_path / "absent.zip", BRAKING)
