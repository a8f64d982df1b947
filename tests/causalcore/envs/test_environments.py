import numpy as np
import pytest

from causalcore.envs.environments import get_spec, make_env, state_dims, true_graph


def test_confounded_state_carries_the_previous_action():
    env = make_env("mountaincar", "confounded")
    obs, _ = env.reset(seed=3)
    # Documented reset value: MountainCar's "do not push" action (1).
    assert obs.shape == (3,) and obs[2] == 1.0
    for action in [0, 2, 2, 1, 0]:
        obs, *_ = env.step(action)
        assert obs[2] == float(action)


def test_confounded_state_is_original_state_plus_action():
    original, confounded = make_env("mountaincar", "original"), make_env("mountaincar", "confounded")
    o, _ = original.reset(seed=7)
    c, _ = confounded.reset(seed=7)
    np.testing.assert_array_equal(o, c[:2])
    for action in [2, 0, 1]:
        o, *_ = original.step(action)
        c, *_ = confounded.step(action)
        np.testing.assert_array_equal(o, c[:2])


def test_continuous_previous_action_is_the_vector():
    env = make_env("hopper", "confounded")
    obs, _ = env.reset(seed=0)
    assert obs.shape == (14,)
    np.testing.assert_array_equal(obs[11:], np.zeros(3))
    action = np.array([0.5, -0.25, 1.0], dtype=np.float32)
    obs, *_ = env.step(action)
    np.testing.assert_array_equal(obs[11:], action)


def test_previous_action_is_the_action_the_environment_executed():
    """An imitator's regression can leave the action box; MuJoCo clamps the controls (ctrlrange), so the previous
    action in the state is the clamped one, and the observation stays inside its declared space."""
    action = np.array([1.7, -3.2, 0.4], dtype=np.float32)
    clipped = np.clip(action, -1.0, 1.0)
    executed = []
    for a in (action, clipped):
        env = make_env("hopper", "original")
        env.reset(seed=0)
        executed.append(env.step(a)[0])
    np.testing.assert_array_equal(executed[0], executed[1])  # what Hopper did with the action: the same as with its clamp
    env = make_env("hopper", "confounded")
    env.reset(seed=0)
    obs, *_ = env.step(action)
    np.testing.assert_array_equal(obs[11:], clipped)
    np.testing.assert_array_equal(obs[:11], executed[0].astype(np.float32))
    assert env.observation_space.contains(obs)


def test_wide_start_covers_the_documented_ranges():
    env = make_env("mountaincar", "original", start="wide")
    starts = np.array([env.reset(seed=s)[0] for s in range(300)])
    assert -1.0 <= starts[:, 0].min() < -0.9 and 0.4 < starts[:, 0].max() <= 0.5
    assert np.abs(starts[:, 1]).max() <= 0.07 and starts[:, 1].std() > 0.03


def test_true_graph_marks_previous_action_as_nuisance():
    assert state_dims("mountaincar", "confounded") == (3, 1)
    np.testing.assert_array_equal(true_graph("mountaincar", "confounded"), [1, 1, 0])
    np.testing.assert_array_equal(true_graph("hopper", "confounded"), [1] * 11 + [0] * 3)
    np.testing.assert_array_equal(true_graph("mountaincar", "original"), [1, 1])


def test_unknown_environment_names_the_known_ones():
    with pytest.raises(ValueError, match="unknown environment 'nosuch'; known: .*mountaincar"):
        get_spec("nosuch")
    with pytest.raises(ValueError, match="unknown setting"):
        make_env("mountaincar", "sideways")
    assert get_spec("gym:CartPole-v1").gym_id == "CartPole-v1"
