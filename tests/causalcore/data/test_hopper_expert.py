"""Hopper: the shipped expert, and a continuous-action imitator end to end on a tiny budget."""

import numpy as np
import pytest
import torch

from causalcore.data.collection import collect_demos
from causalcore.data.experts import load_expert, read_manifest, verify_expert
from causalcore.data.paths import experts_dir
from causalcore.imitation.bc import BCConfig
from causalcore.studies.diagnosis import clone_and_score

pytestmark = pytest.mark.slow  # the shipped Hopper expert in MuJoCo: seconds per test


@pytest.fixture(scope="module")
def expert():
    if "hopper" not in read_manifest(experts_dir()):
        pytest.skip("no Hopper expert in experts/manifest.json")
    return load_expert("hopper", experts_dir())


def test_shipped_expert_passes_its_checksum(expert):
    entry = verify_expert("hopper", experts_dir())
    assert entry["gym_id"] == "Hopper-v5" and set(entry["files"]) == {"model.zip", "obs_norm.npz"}
    assert entry["eval_return_mean"] >= 3000
    actions = expert.act(np.zeros((4, 11), dtype=np.float32))
    assert actions.shape == (4, 3) and np.all(np.abs(actions) <= 1.0)


def test_tiny_hopper_imitator_end_to_end(expert):
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        demos = collect_demos("hopper", expert.act, 300, seed=0)
        test = collect_demos("hopper", expert.act, 200, seed=1)
        assert demos.action.shape == (300, 3) and demos.prev_action.shape == (300, 3)
        # The confounded state is the 11-D state plus the previous 3-D action, zeros at reset.
        np.testing.assert_array_equal(demos.states("confounded")[0, 11:], np.zeros(3))
        np.testing.assert_array_equal(demos.states("confounded")[1, 11:], demos.action[0])
        for setting in ("original", "confounded"):
            score = clone_and_score("hopper", setting, demos, test, bc=BCConfig(steps=50, hidden=32), seed=0, n_eval_episodes=2, start="standard")
            assert np.isfinite(score.train_loss) and np.isfinite(score.test_loss)
            assert score.model.n_vars == (11 if setting == "original" else 14) and not score.model.discrete
            assert score.reward > -100  # Hopper: about +1 per step alive, small control costs
    finally:
        torch.set_num_threads(threads)


def _censored_normal_mean(mean: float, std: float, low: float, high: float) -> float:
    """E[clip(X, low, high)] for X ~ N(mean, std^2), by quadrature on a fine grid."""
    x = np.linspace(mean - 10 * std, mean + 10 * std, 200_001)
    density = np.exp(-0.5 * ((x - mean) / std) ** 2)
    return float(np.sum(np.clip(x, low, high) * density) / np.sum(density))


def test_sampled_actions_follow_the_experts_gaussian(expert):
    # The expert's Gaussian: mean = its greedy action where that lies inside the bounds, std = exp(log_std).
    state = np.zeros((1, 11), dtype=np.float32)
    state[0, 0] = 1.25  # standing height
    greedy = expert.act(state)[0]
    std = np.exp(expert.model.policy.log_std.detach().numpy())
    samples = expert.sample(np.repeat(state, 20_000, axis=0), np.random.default_rng(0))
    assert samples.shape == (20_000, 3) and np.all(np.abs(samples) <= 1.0)
    inside = np.flatnonzero(np.abs(greedy) < 0.9)
    assert len(inside) > 0
    for i in inside:  # a censored normal: clipping at the bounds pulls the mean inwards
        expected = _censored_normal_mean(float(greedy[i]), float(std[i]), -1.0, 1.0)
        se = samples[:, i].std() / np.sqrt(len(samples))
        assert abs(samples[:, i].mean() - expected) < 4 * se


def test_sampled_demonstrations_repeat_for_a_seed_and_differ_between_seeds(expert):
    from causalcore.data.collection import demonstrator_policy

    first = collect_demos("hopper", demonstrator_policy(expert, "sampled", 3), 300, seed=3)
    again = collect_demos("hopper", demonstrator_policy(expert, "sampled", 3), 300, seed=3)
    other = collect_demos("hopper", demonstrator_policy(expert, "sampled", 4), 300, seed=3)
    greedy = collect_demos("hopper", demonstrator_policy(expert, "greedy", 3), 300, seed=3)
    np.testing.assert_array_equal(first.action, again.action)
    assert not np.array_equal(first.action, other.action)
    np.testing.assert_array_equal(first.obs[0], greedy.obs[0])  # the same reset, then the draws differ
    assert not np.allclose(first.action, greedy.action)


def test_a_discrete_expert_cannot_be_sampled():
    mountaincar = load_expert("mountaincar", experts_dir())
    with pytest.raises(ValueError, match="sampled demonstrations need a Gaussian policy"):
        mountaincar.sample(np.zeros((2, 2), dtype=np.float32), np.random.default_rng(0))
