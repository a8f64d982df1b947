"""disc-intervention: the learned q(G) as the searches' MAP prior and pi_mix's graph distribution."""

import numpy as np
import pytest
import torch

from causalcore.imitation.graph_conditional import GraphConditionalMLP
from causalcore.imitation.init import seeded_init_
from causalcore.search.graphs import Categorical, Uniform, all_graphs
from causalcore.search.linear_model import DEFAULT_TEMPERATURE, GaussianPrior
from causalcore.studies import interventions as study
from causalcore.studies import methods

torch.set_num_threads(1)


def q_without_nuisance() -> Categorical:
    # MountainCar's N = 3: most mass on "110" (position, velocity; no previous action).
    probs = np.full(8, 0.02)
    probs[6] = 1 - 0.02 * 7  # row 6 of all_graphs(3) is 110
    return Categorical.from_probs(probs)


def model() -> GraphConditionalMLP:
    m = GraphConditionalMLP(3, 3, discrete=True, hidden=8, n_layers=2, obs_mean=np.array([-0.5, 0.0, 1.0]), obs_std=np.array([0.5, 0.03, 0.8]))
    seeded_init_(m, torch.Generator().manual_seed(0))
    return m.eval()


def test_the_prior_comes_from_q_only_for_disc():
    q = q_without_nuisance()
    uniform = study.StudyContext(env="mountaincar", seed=0, n_demos=10)
    disc = study.StudyContext(env="mountaincar", seed=0, n_demos=10, prior="disc")
    assert study._prior(uniform, None, q) is None  # unif-intervention: plain ridge regression
    assert isinstance(study._mix(uniform, 3, q), Uniform)
    prior = study._prior(disc, None, q, DEFAULT_TEMPERATURE)
    expected = GaussianPrior.from_distribution(q, DEFAULT_TEMPERATURE)
    assert np.allclose(prior.mean, expected.mean) and prior.mean[2] < 0 < prior.mean[0]
    assert study._mix(disc, 3, q) is q
    with pytest.raises(ValueError, match="q\\(G\\)"):
        study._prior(disc, None, None)
    with pytest.raises(ValueError, match="q\\(G\\)"):
        study._mix(disc, 3, None)
    assert set(study.PRIORS) == {"uniform", "disc"}


def test_disc_rows_on_mountaincar():
    # A tiny untrained policy: only the plumbing is tested (rows, prior column, answers from q's prior).
    q = q_without_nuisance()
    ctx = study.StudyContext(env="mountaincar", seed=0, n_demos=10, n_eval_episodes=1, prior="disc")
    rows = methods.policy_execution_rows(ctx, model(), 2, q=q)
    assert [r["n_episodes"] for r in rows] == [0, 1, 2] and {r["prior"] for r in rows} == {"disc"}
    assert rows[0]["graph"] == "110"  # before any episode: the mode of the prior, i.e. of q's marginals

    def expert(states):
        return np.where(np.asarray(states)[:, 1] > 0, 2, 0)  # push along the velocity

    rows = methods.expert_query_rows(ctx, model(), expert, [5, 20], n_mix_episodes=1, q=q)
    assert [r["n_queries"] for r in rows] == [5, 20] and all(len(r["graph"]) == 3 for r in rows)
    assert all(g in {"".join(map(str, b)) for b in all_graphs(3)} for g in (r["graph"] for r in rows))
