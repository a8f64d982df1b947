"""The expert's normalized score against a random policy, and the RL zoo's hyperparameters for experts."""

import pytest

from causalcore.data.expert_configs import SB3_DEFAULTS, expert_config
from causalcore.data.expert_score import (
    LOW_SCORE,
    ExpertScore,
    random_policy_return,
    reference_return,
    score_expert,
)
from causalcore.data.experts import make_training_env, new_model
from causalcore.envs.environments import get_spec

pytestmark = pytest.mark.usefixtures("one_torch_thread")


def test_normalized_score_by_hand():
    # CartPole's reference is its reward_threshold, 475: (250 - 25) / (475 - 25) = 0.5.
    weak = score_expert("gym:CartPole-v1", 250.0, 25.0)
    assert (weak.reference, weak.reference_source) == (475.0, "Gymnasium reward_threshold")
    assert weak.normalized == pytest.approx(0.5)
    assert "normalized score 0.50" in weak.report()
    assert weak.warning().startswith("warning: the gym:CartPole-v1 expert's normalized score is 0.50 (below 0.8)")
    assert len(weak.warning().splitlines()) == 1
    # MountainCar: random -200, reference -110; an expert at -101 scores (-101 + 200) / 90 = 1.1, no warning.
    good = score_expert("mountaincar", -101.0, -200.0)
    assert good.normalized == pytest.approx(99 / 90) and good.warning() is None
    # Exactly at the threshold of the warning: 0.8 is not low.
    assert ExpertScore("x", expert=80.0, random=0.0, reference=100.0).warning() is None
    low = ExpertScore("x", expert=79.0, random=0.0, reference=100.0)
    assert low.normalized == pytest.approx(0.79) and LOW_SCORE == 0.8 and low.warning() is not None


def test_reference_levels_and_where_none_is_known():
    assert reference_return("pong") == (9.3, "human score, Mnih et al. 2015")
    assert reference_return("gym:Acrobot-v1") == (-100.0, "Gymnasium reward_threshold")
    assert reference_return("gym:Pendulum-v1")[0] == -172.2  # Gymnasium declares none for Pendulum
    # No level known: said so, no normalized score, no warning.
    unknown = ExpertScore("gym:CartPole-v1", expert=9.0, random=22.0)
    assert unknown.normalized is None and unknown.warning() is None
    assert "normalized score not available" in unknown.report()


def test_random_return_by_hand():
    # A random policy never reaches MountainCar's flag in 200 steps: -1 a step, -200 every episode.
    assert random_policy_return("mountaincar", 5, seed=10_000) == -200.0
    # Pendulum's reward lies in [-16.27, 0] a step for 200 steps; random torques average far below zero.
    assert -16.3 * 200 <= random_policy_return("gym:Pendulum-v1", 3, seed=10_000) < -500
    # The same seed, the same episodes (the start states of the evaluation it is compared with).
    assert random_policy_return("gym:CartPole-v1", 4, seed=7) == random_policy_return("gym:CartPole-v1", 4, seed=7)


def test_classic_control_experts_use_the_zoo_hyperparameters():
    config = expert_config("gym:CartPole-v1", "dqn")
    assert config.source == "rl-baselines3-zoo hyperparams/dqn.yml CartPole-v1" and config.steps == 50_000
    model = new_model(get_spec("gym:CartPole-v1"), config, make_training_env(get_spec("gym:CartPole-v1"), config, 0), seed=0, device="cpu")
    assert model.learning_rate == 2.3e-3 and model.batch_size == 64 and model.target_update_interval == 10
    assert model.train_freq.frequency == 256 and model.gradient_steps == 128 and model.exploration_final_eps == 0.04
    assert [layer.out_features for layer in model.q_net.q_net if hasattr(layer, "out_features")] == [256, 256, 2]
    # "lin_0.001" in ppo.yml: the learning rate decays linearly from 0.001 to zero.
    ppo = expert_config("gym:CartPole-v1", "ppo")
    assert (ppo.n_envs, ppo.steps, ppo.linear_decay) == (8, 100_000, ("learning_rate", "clip_range"))
    ppo_model = new_model(get_spec("gym:CartPole-v1"), ppo, make_training_env(get_spec("gym:CartPole-v1"), ppo, 0), seed=0, device="cpu")
    assert ppo_model.lr_schedule(1.0) == pytest.approx(1e-3) and ppo_model.lr_schedule(0.5) == pytest.approx(5e-4)
    # normalize: true in the zoo's file trains on normalized observations.
    assert expert_config("gym:Acrobot-v1", "ppo").normalize_obs
    # --steps overrides the zoo's budget, not its hyperparameters.
    assert expert_config("gym:Acrobot-v1", "dqn", steps=5000).hyperparams["gradient_steps"] == -1


def test_without_a_zoo_entry_sb3_defaults_are_used_and_said():
    config = expert_config("gym:CartPole-v0", "dqn")  # the zoo tunes CartPole-v1 only
    assert config.source == SB3_DEFAULTS and config.hyperparams == {}
    assert "no entry" in SB3_DEFAULTS
