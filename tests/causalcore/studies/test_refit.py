"""The refit on a chosen graph: a planted lagged-action task."""

import math

import numpy as np
import pytest
import torch

from causalcore.data.demonstrations import Demonstrations
from causalcore.imitation.bc import BCConfig, train_bc
from causalcore.imitation.losses import dataset_loss
from causalcore.studies.refit import (
    graph_columns,
    refit_candidates,
    refit_demos,
    refit_on_graph,
    refits_act_for,
)

W = np.array([[1.0, -0.5, 0.8, 0.0], [0.3, 1.0, -0.7, 0.6]])


def lagged_action_episodes(rng: np.random.Generator, n_episodes: int, length: int):
    """Four slowly varying causes x (AR(1), rho 0.95), the action a = tanh(W x + 0.5 sin(2 x[3], 2 x[2])),
    and the nuisance: the previous action, as good a predictor of a as the causes (consecutive actions
    are close). Returns causes [n, 4], confounded states [n, 6] (causes, previous action), actions [n, 2]."""
    xs, prevs, actions = [], [], []
    for _ in range(n_episodes):
        x, prev = rng.normal(size=4), np.zeros(2)
        for _ in range(length):
            x = 0.95 * x + math.sqrt(1 - 0.95**2) * rng.normal(size=4)
            a = np.tanh(W @ x + 0.5 * np.sin(2 * x[::-1][:2]))
            xs.append(x.copy())
            prevs.append(prev)
            actions.append(a)
            prev = a
    x, prev, a = (np.asarray(v, dtype=np.float32) for v in (xs, prevs, actions))
    return x, np.hstack([x, prev]), a


TRUTH = np.array([1, 1, 1, 1, 0, 0])
BC = BCConfig(hidden=64, n_layers=3, steps=1000, batch_size=64)
TOLERANCE = 1.25  # the refit acting with the true graph: held-out MSE at most 1.25 x BC's on the causes alone
SHARED_TOLERANCE = 2.0  # the shared network acting with the true graph: at most 2 x BC's
# The shared network of eq. 4.1 given 4x BC's steps (as the study gives it more): on uniform graphs, and on graphs that
# keep each variable with probability 0.9 (BCConfig graphs="bernoulli"), so that the near-full graphs are well covered.
SHARED = {"uniform": BCConfig(**{**BC.to_dict(), "graphs": "uniform", "steps": 4000}),
          "keep 0.9": BCConfig(**{**BC.to_dict(), "graphs": "bernoulli", "keep": 0.9, "steps": 4000})}


def test_planted_lagged_action_the_shared_network_on_near_full_graphs_and_the_refit_match_bc_on_the_true_inputs():
    """Held-out action MSE (fresh episodes), mean over 2 seeds, acting with the true graph.

    BC fitted on the causes alone sets the bar. The shared graph-conditional network on uniform graphs misses
    it: measured 3.7x and 4.6x BC's MSE on seeds 0 and 1 (mean 0.0262 against 0.0065, 4.0x). Trained on graphs
    that keep each variable with probability 0.9 it comes within SHARED_TOLERANCE: measured 1.12x and 1.40x
    (mean 1.22x; on seeds 2-4, 1.59x, 1.49x, 1.62x: not within the refit's 1.25 on every seed). The refit on
    the true graph is BC on those causes.
    """
    bc, refit = [], []
    shared = {name: [] for name in SHARED}
    for seed in range(2):
        x, states, actions = lagged_action_episodes(np.random.default_rng(seed), 20, 50)  # 1,000 samples
        x_test, states_test, actions_test = lagged_action_episodes(np.random.default_rng(1000 + seed), 40, 50)
        bc.append(dataset_loss(train_bc(x, actions, discrete=False, n_actions=2, config=BC, seed=seed).model, x_test, actions_test))
        for name, config in SHARED.items():
            network = train_bc(states, actions, discrete=False, n_actions=2, config=config, seed=seed)
            shared[name].append(dataset_loss(network.model, states_test, actions_test, TRUTH))
        model = refit_on_graph(states, actions, TRUTH, discrete=False, n_actions=2, bc=BC, seed=seed).model
        refit.append(dataset_loss(model, graph_columns(states_test, TRUTH), actions_test))
    assert np.mean(bc) < 0.05 * actions.var()  # the causes determine the action: BC learns it
    assert np.mean(shared["uniform"]) > SHARED_TOLERANCE * np.mean(bc), (shared, bc)  # the planted problem is there
    assert np.mean(shared["keep 0.9"]) <= SHARED_TOLERANCE * np.mean(bc), (shared, bc)
    assert np.mean(refit) <= TOLERANCE * np.mean(bc), (refit, bc)


def _states(seed, n=300, n_vars=5):
    rng = np.random.default_rng(seed)
    x = (rng.normal(size=(n, n_vars)) * np.arange(1, n_vars + 1) + np.arange(n_vars)).astype(np.float32)
    return x, np.stack([np.sin(x[:, 0]), x[:, 1] * x[:, 2] / 10], axis=1).astype(np.float32)


def test_the_refit_on_the_true_graph_is_bc_on_the_causes_and_on_all_ones_bc_confounded():
    x, a = _states(2)
    confounded = np.hstack([x, np.roll(a, 1, axis=0)])  # the causes first, then a lagged action (2 columns)
    truth = np.array([1] * 5 + [0] * 2)
    config = BCConfig(steps=200, hidden=16, n_layers=3)
    for graph, inputs in [(truth, x), (np.ones(7, dtype=int), confounded)]:
        refit = refit_on_graph(confounded, a, graph, discrete=False, n_actions=2, bc=config, seed=3)
        plain = train_bc(inputs, a, discrete=False, n_actions=2, config=config, seed=3)
        assert refit.train_loss == plain.train_loss
        for p, q in zip(refit.model.parameters(), plain.model.parameters(), strict=True):
            assert torch.equal(p, q)
        # Acting on full confounded observations: the very floats BC acts with (Hopper's returns are
        # chaotic in the actions: a rounding difference alone moved a return from 913 to 1158).
        with torch.no_grad():
            expected = plain.model(torch.as_tensor(inputs), torch.ones(inputs.shape[1])).numpy()
        assert np.array_equal(refit.act(confounded.astype(np.float64)), expected)
    empty = refit_on_graph(confounded, a, np.zeros(7, dtype=int), discrete=False, n_actions=2, bc=config, seed=3)
    out = empty.act(confounded)  # no inputs: one action for every state, the demonstrations' mean after training
    assert out.shape == (300, 2) and np.allclose(out, out[0]) and np.allclose(out[0], a.mean(0), atol=0.1)
    with pytest.raises(ValueError, match="7 bits"):
        refit_on_graph(confounded, a, np.ones(5), discrete=False, n_actions=2, bc=config, seed=0)


def test_a_refit_per_candidate_and_the_act_function_that_picks_it():
    # Each candidate's refit is refit_demos on that graph (the same weights); act_for(G) acts as G's own refit,
    # and a graph outside the candidates is an error that names it, not some other refit.
    x, a = _states(4, n=120, n_vars=3)
    demos = Demonstrations(episode=np.repeat(np.arange(4), 30), step=np.tile(np.arange(30), 4), obs=x, prev_action=np.roll(a, 1, axis=0),
                           action=a, reward=np.zeros(120, np.float32))
    config = BCConfig(steps=50, hidden=16, n_layers=2)
    graphs = np.array([[1, 1, 1, 0, 0], [1, 1, 1, 1, 1]])
    refits = refit_candidates(demos, graphs, n_actions=2, bc=config, seed=1)
    assert list(refits) == ["11100", "11111"]
    obs = demos.states("confounded")
    act_for = refits_act_for(refits)
    for g in graphs:
        alone = refit_demos(demos, g, n_actions=2, bc=config, seed=1)
        for p, q in zip(refits[''.join(map(str, g))].model.parameters(), alone.model.parameters(), strict=True):
            assert torch.equal(p, q)
        assert np.array_equal(act_for(g.astype(np.int8))(obs), alone.act(obs))
    assert not np.array_equal(act_for(graphs[0])(obs), act_for(graphs[1])(obs))
    with pytest.raises(ValueError, match="no refit for graph 11110"):
        act_for(np.array([1, 1, 1, 1, 0]))


def test_refits_saved_by_the_study_load_back_acting_as_they_did(tmp_path):
    # The rows task reads each candidate's refit from its .pt (save_policy beside the refits row): the same actions.
    from causalcore.imitation.serialize import save_policy
    from causalcore.studies.refit import load_refits

    x, a = _states(5, n=90, n_vars=3)
    demos = Demonstrations(episode=np.repeat(np.arange(3), 30), step=np.tile(np.arange(30), 3), obs=x, prev_action=np.roll(a, 1, axis=0),
                           action=a, reward=np.zeros(90, np.float32))
    refits = refit_candidates(demos, np.array([[1, 1, 1, 0, 0], [1, 1, 1, 0, 1]]), n_actions=2, bc=BCConfig(steps=30, hidden=8, n_layers=2), seed=2)
    paths = {}
    for bits, refit in refits.items():
        save_policy(refit.model, paths.setdefault(bits, str(tmp_path / f"{bits}.pt")))
    loaded = load_refits(paths)
    obs = demos.states("confounded")
    assert list(loaded) == ["11100", "11101"]
    for bits, refit in loaded.items():
        assert np.array_equal(refit.graph, refits[bits].graph) and np.array_equal(refit.act(obs), refits[bits].act(obs))
        assert np.isnan(refit.train_loss)  # the loss lives in the refits row, not in the file
    assert not np.array_equal(loaded["11100"].act(obs), loaded["11101"].act(obs))
