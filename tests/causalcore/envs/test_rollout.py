import numpy as np

from causalcore.envs.environments import make_env
from causalcore.envs.rollout import random_policy, run_episodes


def test_batched_rollout_matches_one_env_at_a_time():
    push_right = lambda obs: np.full(len(obs), 2)  # noqa: E731
    batched = run_episodes(lambda: make_env("mountaincar"), push_right, 6, seed=5, max_parallel=6)
    serial = run_episodes(lambda: make_env("mountaincar"), push_right, 6, seed=5, max_parallel=1)
    np.testing.assert_array_equal(batched.returns, serial.returns)
    # MountainCar: -1 per step, 200-step limit; always pushing right never reaches the flag.
    np.testing.assert_array_equal(batched.returns, -200.0)


def test_per_episode_policies_and_recording():
    left = lambda obs: np.zeros(len(obs), dtype=int)  # noqa: E731
    right = lambda obs: np.full(len(obs), 2)  # noqa: E731
    ep = run_episodes(lambda: make_env("mountaincar", "confounded"), [left, right, left], 3, seed=0, record=True)
    assert [int(a[5]) for a in ep.actions] == [0, 2, 0]
    # The recorded confounded state at step t carries the action of step t-1.
    assert ep.obs[1][6][2] == 2.0 and ep.obs[0][0][2] == 1.0
    rand = run_episodes(lambda: make_env("mountaincar"), random_policy(make_env("mountaincar").action_space, 0), 2, seed=0)
    assert rand.total_steps == 400
