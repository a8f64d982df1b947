"""A Gymnasium id for the built-in confounded MountainCar (previous action appended, wide start), registered
by this module: a recording of the built-in demonstrations replays in it exactly as the built-in study rolls out."""

import gymnasium as gym

ENV_ID = "MountainCarPreviousAction-v0"


def make_confounded_mountaincar():
    from causalcore.envs.environments import make_env

    return make_env("mountaincar", "confounded", start="wide")


if ENV_ID not in gym.registry:
    gym.register(ENV_ID, entry_point=make_confounded_mountaincar)
