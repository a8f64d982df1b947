"""Expert query asks about states the imitator has data for: the support filter and pi_mix's random-action interventions.

The planted problem is Hopper's failure in miniature, with every loss computable by hand: a linear expert with
bounded actions, a copycat nuisance, an imitator that extrapolates linearly off its demonstrations. Far from the
demonstrations the graphs disagree most, and there the copycat wins; near them the true graph is exact.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
import torch

from causalcore.envs.environments import PreviousActionWrapper
from causalcore.imitation.graph_conditional import GraphConditionalMLP
from causalcore.search.disagreement import (
    RandomActionIntervention,
    collect_pi_mix_states,
    most_disputed,
)
from causalcore.search.expert_query import ExpertQueryConfig, expert_query_exact
from causalcore.search.graphs import PointMass, Uniform
from causalcore.search.support import DemonstrationSupport
from causalcore.studies.defaults import study_defaults
from causalcore.studies.methods import method


def test_support_distance_by_hand():
    # Demonstrations (0, 0), (2, 0), (0, 4), (2, 4): mean (1, 2), std (1, 2) per variable.
    support = DemonstrationSupport(np.array([[0.0, 0.0], [2.0, 0.0], [0.0, 4.0], [2.0, 4.0]]), radius=1.0)
    # (1, 2) is (0, 0) in standard units, each corner (+-1, +-1): distance sqrt(2). (3, 0) is (2, -1): 1 from (1, -1).
    np.testing.assert_allclose(support.distance(np.array([[1.0, 2.0], [3.0, 0.0], [0.0, 0.0]])), [np.sqrt(2), 1.0, 0.0])
    np.testing.assert_array_equal(support.contains(np.array([[1.0, 2.0], [3.0, 0.0]])), [False, True])
    for bad in (0.0, -1.0, np.inf):
        with pytest.raises(ValueError, match="radius"):
            DemonstrationSupport(np.zeros((3, 2)), radius=bad)
    with pytest.raises(ValueError, match=r"\[B, 2\]"):
        support.distance(np.zeros((1, 3)))


class PlantedImitator(GraphConditionalMLP):
    """What a graph-conditional network learns from demonstrations where x2 (the previous action) = x0 + x1 = the action.

    Graph with x2: copies it (the copycat). Else the conditional mean of x0 + x1 given the causes kept
    (x0, x1 independent, mean 0): the sum of those kept. Linear in the state, so it extrapolates without bound.
    """

    def __init__(self):
        super().__init__(3, 1, discrete=False, hidden=4, n_layers=2)

    def forward(self, x: torch.Tensor, graph: torch.Tensor) -> torch.Tensor:
        g = graph.to(x.dtype).expand_as(x)  # [B, 3]
        causes = (x[:, :2] * g[:, :2]).sum(dim=1)  # [B]
        return torch.where(g[:, 2] > 0, x[:, 2], causes).unsqueeze(-1)  # [B, 1]


def expert(states: np.ndarray) -> np.ndarray:
    """The planted expert: a = clip(x0 + x1, -1, 1), blind to x2."""
    return np.clip(states[:, 0] + states[:, 1], -1.0, 1.0)[:, None]


# Near the demonstrations (|x0|, |x1| <= 0.5) with the previous action intervened on, and two states far away where
# the imitator has fallen over and keeps pushing at the bound (x2 = 1).
NEAR = np.array([[0.2, 0.3, -1.0], [-0.4, 0.1, 1.0], [0.5, -0.5, 0.8]], dtype=np.float32)
FAR = np.array([[6.0, 4.0, 1.0], [8.0, 7.0, 1.0]], dtype=np.float32)
STATES = np.concatenate([NEAR, FAR])
DEMOS = np.stack(np.meshgrid(np.linspace(-0.5, 0.5, 11), np.linspace(-0.5, 0.5, 11)), axis=-1).reshape(-1, 2)


def test_planted_the_most_disputed_states_are_far_away_and_crown_the_copycat():
    """The thesis's choice (no support): the two far states are the most disputed, and on their labels (1, 1) every
    graph that copies x2 = 1 is exact while the true graph's 10 and 15 cost (81 + 196) / 2 = 138.5."""
    model = PlantedImitator()
    order = most_disputed(model, STATES, 2, Uniform(3), np.random.default_rng(0))
    assert sorted(order.tolist()) == [3, 4]
    scores = expert_query_exact(model, STATES[order], expert(STATES[order]))
    assert scores.loss_of("110") == pytest.approx(138.5)
    assert scores.best_loss == 0.0 and scores.best_bits.endswith("1")  # a copycat graph wins


def test_planted_within_the_support_the_true_graph_is_exact_and_the_copycat_loses():
    """Only states near the demonstrations' causes (x0, x1) may be queried: the three NEAR ones, labels 0.5, -0.3, 0.
    The true graph 110 predicts them exactly; the copycat 111 predicts -1, 1, 0.8: ((1.5)^2 + 1.3^2 + 0.8^2) / 3."""
    model = PlantedImitator()
    support = DemonstrationSupport(DEMOS, radius=0.5)
    eligible = support.contains(STATES[:, :2])
    np.testing.assert_array_equal(eligible, [True, True, True, False, False])
    order = most_disputed(model, STATES, 3, Uniform(3), np.random.default_rng(0), eligible=eligible)
    assert sorted(order.tolist()) == [0, 1, 2]  # indices into STATES
    scores = expert_query_exact(model, STATES[order], expert(STATES[order]))
    assert scores.best_bits == "110" and scores.best_loss == 0.0
    assert scores.loss_of("111") == pytest.approx((1.5**2 + 1.3**2 + 0.8**2) / 3)
    assert scores.loss_of("000") == pytest.approx((0.5**2 + 0.3**2 + 0.0) / 3)  # the empty graph predicts 0
    with pytest.raises(ValueError, match="eligible"):
        most_disputed(model, STATES, 3, Uniform(3), np.random.default_rng(0), eligible=np.zeros(len(STATES), dtype=bool))


def test_random_action_intervention_replaces_the_share_asked_for_within_the_bounds():
    box = gym.spaces.Box(low=np.array([-1.0, 0.0], dtype=np.float32), high=np.array([1.0, 2.0], dtype=np.float32))
    policy = RandomActionIntervention(lambda obs: np.full((len(obs), 2), 5.0, dtype=np.float32), box, 0.3, np.random.default_rng(0))
    actions = np.concatenate([policy(np.zeros((1000, 1))) for _ in range(10)])  # [10000, 2]
    swapped = (actions != 5.0).all(axis=1)
    assert abs(swapped.mean() - 0.3) < 0.02  # binomial s.e. 0.0046
    assert ((actions[swapped] >= box.low) & (actions[swapped] <= box.high)).all()
    assert abs(actions[swapped, 1].mean() - 1.0) < 0.05  # uniform on [0, 2]
    discrete = RandomActionIntervention(lambda obs: np.full(len(obs), 7), gym.spaces.Discrete(3), 1.0, np.random.default_rng(0))
    assert set(discrete(np.zeros((300, 1))).tolist()) == {0, 1, 2}
    with pytest.raises(ValueError, match="bounded"):
        RandomActionIntervention(lambda obs: obs, gym.spaces.Box(-np.inf, np.inf, (1,)), 0.5, np.random.default_rng(0))


class Drift(gym.Env):
    """x_{t+1} = x_t + a_t / 10 with a in [-1, 1]; ten steps."""

    observation_space = gym.spaces.Box(-np.inf, np.inf, (1,), np.float32)
    action_space = gym.spaces.Box(-1.0, 1.0, (1,), np.float32)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.x, self.t = 0.0, 0
        return np.array([self.x], dtype=np.float32), {}

    def step(self, action):
        self.x += float(np.clip(action[0], -1, 1)) / 10
        self.t += 1
        return np.array([self.x], dtype=np.float32), 0.0, False, self.t >= 10, {}


def test_pi_mix_with_action_noise_records_the_random_previous_actions():
    """The policy always pushes 0.5 (its bias); with noise 1 every recorded previous action after reset is a draw in [-1, 1]."""
    model = GraphConditionalMLP(2, 1, discrete=False, hidden=4, n_layers=2)
    with torch.no_grad():
        for p in model.parameters():
            p.zero_()
        model.net[-1].bias.fill_(0.5)
    make = lambda: PreviousActionWrapper(Drift(), np.zeros(1, dtype=np.float32))  # noqa: E731
    plain = collect_pi_mix_states(make, model, PointMass("10"), 3, seed=0, rng=np.random.default_rng(0))
    assert plain.shape == (30, 2) and np.allclose(plain[plain[:, 0] != 0, 1], 0.5)
    noisy = collect_pi_mix_states(make, model, PointMass("10"), 3, seed=0, rng=np.random.default_rng(0), action_noise=1.0)
    prev = noisy.reshape(3, 10, 2)[:, 1:, 1]  # after the first step of each episode
    assert not np.isclose(prev, 0.5).any() and (np.abs(prev) <= 1).all() and prev.std() > 0.3
    again = collect_pi_mix_states(make, model, PointMass("10"), 3, seed=0, rng=np.random.default_rng(0), action_noise=1.0)
    np.testing.assert_array_equal(noisy, again)
    with pytest.raises(ValueError, match="probability"):
        collect_pi_mix_states(make, model, PointMass("10"), 1, seed=0, rng=np.random.default_rng(0), action_noise=1.5)


def test_expert_query_config_checks_and_where_it_is_the_default():
    with pytest.raises(ValueError, match="action_noise"):
        ExpertQueryConfig(action_noise=-0.1)
    with pytest.raises(ValueError, match="support_radius"):
        ExpertQueryConfig(support_radius=0.0)
    hopper = study_defaults("hopper")["budget"]
    assert hopper.expert_query == ExpertQueryConfig(action_noise=0.3, support_radius=1.0)
    assert method("expert-query").wants_demos(hopper)
    mountaincar = study_defaults("mountaincar")["budget"]
    assert mountaincar.expert_query is None and "expert_query" not in mountaincar.to_dict()  # its cache keys unchanged
    assert not method("expert-query").wants_demos(mountaincar)


def test_the_study_queries_only_supported_states_and_needs_the_demonstrations_for_it():
    from causalcore.imitation.bc import BCConfig, train_bc
    from causalcore.studies.interventions import StudyContext
    from causalcore.studies.methods import expert_query_rows

    rng = np.random.default_rng(0)
    demo_x = np.stack([rng.uniform(-0.6, -0.4, 300), rng.uniform(-0.01, 0.01, 300), rng.integers(0, 3, 300)], axis=1).astype(np.float32)
    model = train_bc(demo_x, rng.integers(0, 3, 300), discrete=True, n_actions=3, config=BCConfig(graphs="uniform", steps=20), seed=0).model
    ctx = StudyContext(env="mountaincar", seed=0, n_demos=300, n_eval_episodes=1)
    support = DemonstrationSupport(demo_x[:, :2], radius=1.0)
    push_right = lambda s: np.full(len(s), 2)  # noqa: E731
    states, labels = ctx.disputed_labels(model, Uniform(3), 2, 50, push_right, np.random.default_rng(0), action_noise=0.5, support=support)
    assert 0 < len(states) <= 50 and support.contains(states[:, :2]).all() and (labels == 2).all()
    with pytest.raises(ValueError, match="demo_states"):
        expert_query_rows(ctx, model, push_right, [5], n_mix_episodes=1, config=ExpertQueryConfig(support_radius=1.0))
    far = DemonstrationSupport(demo_x[:, :2] + 100.0, radius=0.1)
    with pytest.raises(ValueError, match="none of the states"):
        ctx.disputed_labels(model, Uniform(3), 1, 5, push_right, np.random.default_rng(0), support=far)


def test_densest_within_noise_by_hand():
    from causalcore.search.expert_query import densest_within_noise

    graphs = np.array([[0, 0], [1, 0], [0, 1], [1, 1]], dtype=np.int8)
    losses = np.array([[1.0, 1.0, 1.0, 1.0], [0.1, 0.3, 0.1, 0.3], [0.5, 0.5, 0.5, 0.5], [0.3, 0.1, 0.3, 0.2]])
    # 11 against the argmin 10: differences 0.2, -0.2, 0.2, -0.1, mean 0.025, s.e. sqrt(0.1275 / 3) / 2 = 0.103: within.
    assert densest_within_noise(losses, graphs) == 3
    # Differences 0.3, 0.1, 0.3, 0.1: mean 0.2 against a s.e. of 0.0577: the labels tell 11 apart, the argmin stays.
    losses[3] = 0.4
    assert densest_within_noise(losses, graphs) == 1
    assert densest_within_noise(losses[:, :1], graphs) == 1  # one label: no spread, only ties are within
    with pytest.raises(ValueError, match="per-sample losses"):
        densest_within_noise(losses[:3], graphs)


def test_expert_query_answer_densest_on_the_planted_problem():
    from causalcore.search.expert_query import expert_query_exact_incremental

    model = PlantedImitator()
    steps = expert_query_exact_incremental(model, NEAR, expert(NEAR), [1, 3], answer="densest")
    # On the first label (0.2, 0.3, -1; expert 0.5) only 110 is exact: 111 copies -1, 100 and 010 say 0.2 and 0.3.
    assert [s.best_bits for s in steps] == ["110", "110"] and steps[-1].best_loss == 0.0
    with pytest.raises(ValueError, match="MAP"):
        expert_query_exact_incremental(model, NEAR, expert(NEAR), [3], answer="densest", log_prior=np.zeros(8))
    with pytest.raises(ValueError, match="answer"):
        ExpertQueryConfig(answer="mode")
