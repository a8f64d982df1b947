"""Fixtures the library's Atari tests share."""

from dataclasses import replace

import pytest


@pytest.fixture(scope="module")
def untrained_expert():
    """A PPO CnnPolicy expert for Pong (untrained: the pipeline is under test, not the score)."""
    from stable_baselines3 import PPO

    from causalcore.data.expert_configs import ATARI_PPO
    from causalcore.data.experts import Expert, make_training_env
    from causalcore.envs.environments import get_spec

    venv = make_training_env(get_spec("pong"), replace(ATARI_PPO, n_envs=1), seed=0)
    model = PPO("CnnPolicy", venv, seed=0, device="cpu", n_steps=64, batch_size=64)
    venv.close()
    return Expert(env="pong", model=model)
