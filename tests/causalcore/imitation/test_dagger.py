"""DAgger on a tiny environment: every visited state is one expert query, and the counts add up."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

from causalcore.envs.rollout import run_episodes
from causalcore.imitation.bc import BCConfig
from causalcore.imitation.dagger import DAggerConfig, run_dagger
from causalcore.imitation.graph_conditional import GraphPolicy

EPISODE_STEPS = 10


class Walk(gym.Env):
    """A 1-D walk: push left (0) or right (1) by 0.2; reward -|x|; ``EPISODE_STEPS`` steps per episode."""

    observation_space = gym.spaces.Box(-10.0, 10.0, shape=(1,), dtype=np.float32)
    action_space = gym.spaces.Discrete(2)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.x, self.t = float(self.np_random.uniform(-2, 2)), 0
        return np.array([self.x], dtype=np.float32), {}

    def step(self, action):
        self.x += 0.2 if int(action) == 1 else -0.2
        self.t += 1
        return np.array([self.x], dtype=np.float32), -abs(self.x), False, self.t >= EPISODE_STEPS, {}


def expert(states: np.ndarray) -> np.ndarray:
    return (states[:, 0] < 0).astype(np.int64)  # walk towards 0


pytestmark = pytest.mark.usefixtures("one_torch_thread")


def demos(n: int = 30) -> tuple[np.ndarray, np.ndarray]:
    x = np.random.default_rng(0).uniform(-0.3, 0.3, size=(n, 1)).astype(np.float32)  # a narrow start
    return x, expert(x)


def test_dagger_counts_every_label_as_a_query():
    x, a = demos()
    config = DAggerConfig(rounds=3, episodes_per_round=2, bc=BCConfig(steps=100, hidden=16, n_layers=2))
    labelled: list[int] = []

    def counting_expert(states):
        labelled.append(len(states))
        return expert(states)

    history = run_dagger(Walk, counting_expert, x, a, discrete=True, n_actions=2, config=config, seed=0)
    assert [r.round for r in history] == [0, 1, 2, 3]
    per_round = 2 * EPISODE_STEPS
    assert labelled == [per_round] * 3  # the expert saw every visited state, once
    assert [r.n_queries for r in history] == [0, per_round, 2 * per_round, 3 * per_round]
    assert [r.n_samples for r in history] == [30 + r.n_queries for r in history]
    assert history[0].rollout_return is None and all(r.rollout_return is not None for r in history[1:])


def test_dagger_stops_at_the_query_budget_and_improves():
    x, a = demos()
    config = DAggerConfig(rounds=10, episodes_per_round=3, max_queries=75, bc=BCConfig(steps=300, hidden=16, n_layers=2))
    history = run_dagger(Walk, expert, x, a, discrete=True, n_actions=2, config=config, seed=1)
    assert [r.n_queries for r in history] == [0, 30, 60, 75]  # the last round is cut to the budget
    # DAgger's aggregate covers the states the imitator visits: it acts like the expert there.
    probe = np.linspace(-2, 2, 41, dtype=np.float32)[:, None]
    probe = probe[np.abs(probe[:, 0]) > 0.1]
    agree = (GraphPolicy(history[-1].model)(probe) == expert(probe)).mean()
    assert agree > 0.9, agree
    final = run_episodes(Walk, GraphPolicy(history[-1].model), 5, seed=7).mean_return
    by_expert = run_episodes(Walk, expert, 5, seed=7).mean_return
    assert final > by_expert - 1.0


def test_dagger_continuous_actions_and_validation():
    class Push(Walk):
        action_space = gym.spaces.Box(-1.0, 1.0, shape=(1,), dtype=np.float32)

        def step(self, action):
            self.x += 0.2 * float(np.asarray(action).reshape(-1)[0])
            self.t += 1
            return np.array([self.x], dtype=np.float32), -abs(self.x), False, self.t >= EPISODE_STEPS, {}

    def push_expert(states):
        return np.clip(-states[:, :1], -1, 1).astype(np.float32)  # [T, 1]

    x = np.random.default_rng(0).uniform(-0.3, 0.3, size=(20, 1)).astype(np.float32)
    config = DAggerConfig(rounds=2, episodes_per_round=1, bc=BCConfig(steps=50, hidden=16, n_layers=2))
    history = run_dagger(Push, push_expert, x, push_expert(x), discrete=False, n_actions=1, config=config, seed=0)
    assert [r.n_queries for r in history] == [0, EPISODE_STEPS, 2 * EPISODE_STEPS]
    with pytest.raises(ValueError, match="rounds must be positive"):
        DAggerConfig(rounds=0)
    with pytest.raises(ValueError, match="max_queries"):
        DAggerConfig(max_queries=0)
    with pytest.raises(ValueError, match="demonstration actions"):
        run_dagger(Walk, expert, x, np.zeros(3, dtype=np.int64), discrete=True, n_actions=2, config=config, seed=0)


def test_dagger_gives_early_stopping_whole_episodes(monkeypatch):
    """With the demonstrations' episode ids, each rollout joins the aggregate as one new episode, so the
    validation split of ``config.bc.validation`` holds out whole episodes (not the aggregate's tail)."""
    import causalcore.imitation.dagger as dagger

    seen: list[np.ndarray | None] = []
    real_train_bc = dagger.train_bc

    def spying_train_bc(*args, episodes=None, **kwargs):
        seen.append(None if episodes is None else np.array(episodes))
        return real_train_bc(*args, episodes=episodes, **kwargs)

    monkeypatch.setattr(dagger, "train_bc", spying_train_bc)
    x, a = demos()
    ids = np.repeat([3, 7, 9], 10)  # three demonstration episodes of 10 states, ids not contiguous
    config = DAggerConfig(rounds=2, episodes_per_round=2, bc=BCConfig(steps=100, hidden=16, n_layers=2, validation=0.3, eval_every=20))
    history = run_dagger(Walk, expert, x, a, discrete=True, n_actions=2, config=config, seed=0, demo_episodes=ids)
    assert len(seen) == len(history) == 3
    np.testing.assert_array_equal(seen[0], ids)
    expected = np.concatenate([ids, np.repeat([10, 11], EPISODE_STEPS), np.repeat([12, 13], EPISODE_STEPS)])
    np.testing.assert_array_equal(seen[2], expected)
    assert len(seen[2]) == history[2].n_samples


def test_dagger_refuses_episode_ids_of_another_length():
    x, a = demos()
    config = DAggerConfig(rounds=1, bc=BCConfig(steps=10, hidden=16, n_layers=2))
    with pytest.raises(ValueError, match="2 demonstration episode ids for 30 states"):
        run_dagger(Walk, expert, x, a, discrete=True, n_actions=2, config=config, seed=0, demo_episodes=np.zeros(2))
