"""Variational causal discovery (eq. 4.2) on a planted problem.

The planted problem: two causes x1, x2 (slow AR(1) processes, so the action
persists), the expert's action a = 1[x1 + x2 > 0], and nuisance columns that
are noisy copies of the previous action a_{t-1}, as in the confounded
setting. Passive data where the nuisances predict too: a_{t-1} == a_t on
~97% of the steps, so a policy on the nuisances alone has a cross-entropy of
~0.15 nats, one on the causes ~0.01, one on a single cause ~0.5.

Why the categorical q(G) must concentrate on the causes: eq. 4.2 over the
categorical family is E_q[-w L(G) - lambda |G|] + H(q), concave in q, with
maximum q*(G) ∝ exp(-w L(G) - lambda |G|) (L: the policy's loss with G). With
w = 20, any graph missing a cause loses >= 20 * 0.1 = 2 nats against its
counterpart with the cause, and each nuisance added to the true graph buys
nothing and costs lambda = 0.5. So q*(true graph) ≈ 1 / (1 + e^-0.5)^2 ≈ 0.39
(6x the uniform 1/16), the nuisance marginals ≈ sigmoid(-0.5) ≈ 0.38 and the
cause marginals near 1; the exact-expectation estimator follows the exact
gradient of a concave objective, so a short run gets close.
"""

import numpy as np
import pytest
import torch

from causalcore.search.discovery import DiscoveryConfig, fit_discovery
from causalcore.search.discovery_q import LatentGraphDistribution
from causalcore.search.discovery_serialize import load_discovery, save_discovery
from causalcore.search.graphs import Categorical, GraphDistribution, NaiveBayes, all_graphs, to_bits

torch.set_num_threads(1)
TRUE = np.array([1, 1, 0, 0], dtype=np.int8)
ALL_ONES = np.ones(4, dtype=np.int8)
UNIFORM = 1 / 16


def planted(n: int = 1000, *, rho: float = 0.99, noise: float = 0.1, n_nuisance: int = 2, seed: int = 0):
    rng = np.random.default_rng(seed)
    causes = np.zeros((n, 2))
    for t in range(1, n):
        causes[t] = rho * causes[t - 1] + np.sqrt(1 - rho**2) * rng.standard_normal(2)
    action = (causes.sum(axis=1) > 0).astype(np.int64)  # [n]
    lag = np.concatenate([[0], action[:-1]])  # a_{t-1}
    nuisance = lag[:, None] + noise * rng.standard_normal((n, n_nuisance))  # [n, n_nuisance]
    return np.concatenate([causes, nuisance], axis=1).astype(np.float32), action


def config(variant: str, **overrides) -> DiscoveryConfig:
    base = dict(
        variant=variant, hidden=32, n_layers=3, steps=400, warmup_steps=200, learning_rate=3e-3, graph_learning_rate=0.05,
        sparsity=0.5, likelihood_weight=20.0, latent_hidden=32, log_every=100,
    )
    return DiscoveryConfig(**{**base, **overrides})


def fit(variant: str, data=None, seed: int = 0, **overrides):
    x, a = planted() if data is None else data
    return fit_discovery(x, a, discrete=True, n_actions=2, config=config(variant, **overrides), seed=seed)


def mass(dist, graph) -> float:
    return float(np.exp(dist.log_prob(graph[None]))[0])


@pytest.fixture(scope="module")
def categorical():
    return fit("categorical")


def test_categorical_concentrates_on_the_planted_causes(categorical):
    q = categorical.distribution
    assert isinstance(q, Categorical) and isinstance(q, GraphDistribution)
    marg = q.marginals()
    assert to_bits(q.mode()) == "1100", marg
    assert marg[:2].min() > 0.7 and marg[2:].max() < 0.5, marg  # ~0.85 and ~0.4 measured
    assert mass(q, TRUE) > 3 * UNIFORM, mass(q, TRUE)  # ~0.35 measured (0.39 at the optimum)
    assert mass(q, TRUE) > 2 * mass(q, ALL_ONES)
    # The log records the objective's parts and the anneal.
    joint = [r for r in categorical.log if r["phase"] == "joint"]
    assert joint and joint[-1]["tau"] == pytest.approx(0.2) and len(joint[-1]["graph/marginals"]) == 4


def test_independent_bernoullis_collapse_towards_all_causes(categorical):
    # The product family cannot say "the causes, or else the nuisances": measured over seeds 0-3, it
    # ends with the all-ones graph at 0.11-0.21 (its mode in 2-3 of 4 seeds) and the true graph at
    # 0.01-0.37, where the categorical has 0.06-0.12 and 0.26-0.37. Asserted: more mass on all-ones
    # than uniform and than the categorical puts there (held on every seed measured).
    q = fit("independent").distribution
    assert isinstance(q, NaiveBayes)
    assert mass(q, ALL_ONES) > UNIFORM
    assert mass(q, ALL_ONES) > mass(categorical.distribution, ALL_ONES)


def test_latent_model_concentrates_on_the_causes_when_the_nuisances_predict_less():
    # The latent model (U ~ N(0, I_10), 2-layer MLP, InfoGAN bound) starts as nearly independent
    # Bernoullis and, trained by straight-through gradients, shares their trap on the problem above
    # (measured: true graph 0.01-0.49 over seeds). With noisier nuisances (a_{t-1} == a_t ~90%, noise
    # 0.5: a nuisance alone ~0.4 nats) it finds the causes on every seed measured (true graph 0.38-0.55).
    data = planted(1000, rho=0.95, noise=0.5)
    result = fit("latent", data, steps=600)
    q = result.distribution
    assert isinstance(q, LatentGraphDistribution)
    marg = q.marginals()
    assert marg[:2].min() > 0.8 and marg[2:].max() < 0.6, marg
    assert mass(q, TRUE) > 3 * UNIFORM, mass(q, TRUE)
    joint = [r for r in result.log if r["phase"] == "joint"]
    assert all(np.isfinite(r["entropy/log_b"]) for r in joint)


def test_continuous_actions_use_a_gaussian_likelihood_in_nats():
    # a = x1 + x2 (continuous), nuisances = a_{t-1} + noise. The Gaussian log-likelihood with a learned
    # sigma makes graphs differ by 1/2 log(MSE ratio) nats whatever the action units, so the causes win
    # as with discrete actions (a mean squared error of ~0.01 would not move q(G) at all).
    x, a = planted(1000)
    target = (x[:, :1] + x[:, 1:2]).astype(np.float32)  # [n, 1]
    x[:, 2:] = np.concatenate([[[0.0]], target[:-1]]) + 0.1 * np.random.default_rng(1).standard_normal((len(x), 2))
    result = fit_discovery(x, target, discrete=False, n_actions=1, config=config("categorical"), seed=0)
    q = result.distribution
    assert to_bits(q.mode()) == "1100" and mass(q, TRUE) > 3 * UNIFORM, q.marginals()
    assert result.noise_std is not None and 0 < result.noise_std < 0.3  # the policy's error, not the init's 1


def test_distributions_normalize_over_all_graphs():
    x, a = planted(300, n_nuisance=1)  # N = 3, as MountainCar
    for variant, estimator in (("categorical", "exact"), ("categorical", "gumbel"), ("latent", "straight-through"), ("independent", "relaxed")):
        q = fit(variant, (x, a), estimator=estimator, steps=30, warmup_steps=10).distribution
        p = np.exp(q.log_prob(all_graphs(3)))  # [8]
        assert p.sum() == pytest.approx(1.0, abs=1e-9), (variant, p)
        assert np.allclose(q.marginals(), p @ all_graphs(3), atol=1e-9), variant
        assert q.sample(5, np.random.default_rng(0)).shape == (5, 3)
        assert q.mode().shape == (3,)


def test_same_seed_same_fit_and_round_trip(tmp_path):
    x, a = planted(300)
    for variant in ("categorical", "latent"):
        one = fit(variant, (x, a), seed=4, steps=40, warmup_steps=20)
        two = fit(variant, (x, a), seed=4, steps=40, warmup_steps=20)
        other = fit(variant, (x, a), seed=5, steps=40, warmup_steps=20)
        assert np.array_equal(one.marginals(), two.marginals())
        assert all(torch.equal(p, q) for p, q in zip(one.model.state_dict().values(), two.model.state_dict().values(), strict=True))
        assert not np.array_equal(one.marginals(), other.marginals())
        path = tmp_path / f"{variant}.pt"
        save_discovery(one, path)
        back = load_discovery(path)
        assert back.config == one.config and back.config.variant == variant and back.noise_std is None
        assert np.allclose(back.distribution.log_prob(all_graphs(4)), one.distribution.log_prob(all_graphs(4)))
        xs = torch.as_tensor(x[:10])
        assert torch.equal(back.model(xs, torch.ones(4)), one.model(xs, torch.ones(4)))


def test_bad_files_and_configs_are_refused(tmp_path):
    bad = tmp_path / "bad.pt"
    bad.write_bytes(b"not a torch file")
    with pytest.raises(ValueError, match="not a readable discovery file"):
        load_discovery(bad)
    with pytest.raises(ValueError, match="variant"):
        DiscoveryConfig(variant="mixture")
    with pytest.raises(ValueError, match="estimator"):
        DiscoveryConfig(variant="categorical", estimator="straight-through")
    with pytest.raises(ValueError, match="sparsity"):
        DiscoveryConfig(sparsity=-1.0)
    with pytest.raises(ValueError, match="categorical"):
        DiscoveryConfig(variant="categorical").resolve(14)
    assert DiscoveryConfig().resolve(3).variant == "categorical"
    assert DiscoveryConfig().resolve(14).variant == "latent"
    assert DiscoveryConfig().resolve(14).estimator == "straight-through"


def test_graph_mass_by_hand():
    from causalcore.search.graph_mass import graph_mass

    # Over 3 variables ("110" true, the last a nuisance): q puts 0.5 on "110", 0.3 on "111", 0.2 on "001".
    probs = np.zeros(8)
    index = {to_bits(g): i for i, g in enumerate(all_graphs(3))}
    probs[[index["110"], index["111"], index["001"]]] = 0.5, 0.3, 0.2
    got = graph_mass(Categorical.from_probs(probs), np.array([1, 1, 0]), 1, sparsity=0.5)
    on = 1 / (1 + np.exp(0.5))  # sigmoid(-lambda), the sparsity prior's P(G_i = 1)
    assert got["p_true_graph"] == pytest.approx(0.5) and got["p_nuisance_free"] == pytest.approx(0.5)
    assert got["uniform_true_graph"] == 1 / 8 and got["uniform_nuisance_free"] == 1 / 2
    assert got["prior_true_graph"] == pytest.approx(on * on * (1 - on)) and got["prior_nuisance_free"] == pytest.approx(1 - on)
    assert got["mode"] == "110" and got["mode_is_true"]
    np.testing.assert_allclose(got["graph_probs"], probs)  # every graph, in all_graphs order
    # 14 variables, 3 nuisances: latent q(G) whose g ignores U (independent Bernoullis with known p).
    p = np.linspace(0.1, 0.9, 14)
    logit = np.log(p) - np.log1p(-p)
    latent = LatentGraphDistribution(np.zeros((4, 10)), np.zeros(4), np.zeros((14, 4)), logit, n_mc=64)
    truth = np.r_[np.ones(11), np.zeros(3)].astype(np.int8)
    got = graph_mass(latent, truth, 3, sparsity=0.0)
    assert got["p_nuisance_free"] == pytest.approx(np.prod(1 - p[11:]))
    assert got["p_true_graph"] == pytest.approx(np.prod(p[:11]) * np.prod(1 - p[11:]))
    assert got["prior_nuisance_free"] == pytest.approx(1 / 8) and got["uniform_true_graph"] == 2.0**-14
    assert got["graph_probs"] is None  # 16,384 graphs: no list
    independent = graph_mass(NaiveBayes.from_marginals(p), truth, 3, sparsity=0.0)
    assert independent["p_nuisance_free"] == pytest.approx(np.prod(1 - p[11:]))
    with pytest.raises(ValueError, match="nuisance"):
        graph_mass(latent, truth, 0, sparsity=0.0)


# --- the exact estimator scores graphs with the searches' one graph-scoring function ------------


def _small_case(discrete: bool):
    """A fixed small problem: 3 variables, 10 states, a seeded network, a non-uniform categorical q(G)."""
    from causalcore.imitation.graph_conditional import GraphConditionalMLP
    from causalcore.search.discovery_q import CategoricalQ

    torch.manual_seed(3)
    model = GraphConditionalMLP(3, 3 if discrete else 2, discrete=discrete, hidden=8, n_layers=3)
    x = torch.randn(10, 3)
    y = torch.randint(0, 3, (10,)) if discrete else torch.randn(10, 2)
    q = CategoricalQ(3)
    with torch.no_grad():
        q.logits.copy_(torch.linspace(-1.0, 1.0, 8))
    log_std = None if discrete else torch.tensor(-0.3, requires_grad=True)
    return model, x, y, q, log_std


def _nll_by_hand(model, x, y, graph, log_std) -> torch.Tensor:
    """Mean -log pi(a | x, G) of one graph, each graph's own forward pass (not the batched forward_graphs)."""
    out = model(x, graph)  # [B, out]
    if model.discrete:
        return -torch.log_softmax(out, dim=-1)[torch.arange(len(y)), y].mean()
    k, sigma = out.shape[1], torch.exp(log_std)
    per_sample = 0.5 * (((out - y) / sigma) ** 2).sum(dim=1) + k * log_std + 0.5 * k * np.log(2 * np.pi)
    return per_sample.mean()


@pytest.mark.parametrize("discrete", [True, False])
def test_the_exact_estimator_gives_the_objective_computed_graph_by_graph(discrete):
    from causalcore.search.discovery import _objective

    model, x, y, q, log_std = _small_case(discrete)
    cfg = config("categorical", estimator="exact", sparsity=0.5, likelihood_weight=7.0)
    objective, metrics = _objective(q, model, x, y, cfg, 1.0, torch.Generator().manual_seed(0), log_std)
    probs = torch.softmax(q.logits, dim=0)
    nll = sum(p * _nll_by_hand(model, x, y, g, log_std) for p, g in zip(probs, q.graphs, strict=True))
    expected = -7.0 * nll - 0.5 * (probs * q.graphs.sum(dim=1)).sum() - (probs * torch.log(probs)).sum()
    assert metrics["losses/nll"] == pytest.approx(nll.item(), rel=1e-5)
    assert objective.item() == pytest.approx(expected.item(), rel=1e-5)
    # The gradients too: the estimator trains the policy (and sigma) through the shared scorer.
    grads = torch.autograd.grad(objective, [*model.parameters(), q.logits])
    expected_grads = torch.autograd.grad(expected, [*model.parameters(), q.logits])
    for got, want in zip(grads, expected_grads, strict=True):
        assert torch.allclose(got, want, rtol=1e-4, atol=1e-6)


def test_the_searches_scorer_gives_each_graphs_mean_loss_computed_graph_by_graph():
    from causalcore.search.graph_losses import graph_losses

    model, x, y, _, _ = _small_case(discrete=True)
    graphs = all_graphs(3)
    with torch.no_grad():
        expected = [float(_nll_by_hand(model, x, y, torch.as_tensor(g, dtype=torch.float32), None)) for g in graphs]
    # Chunks of 2 graphs (max_rows = 2 x 10 states) or all at once: the same losses.
    for max_rows in (20, 1 << 18):
        assert graph_losses(model, x.numpy(), y.numpy(), graphs, max_rows=max_rows) == pytest.approx(expected, rel=1e-5)


def test_the_exact_estimator_scores_graphs_with_the_shared_function(monkeypatch):
    import causalcore.search.discovery as discovery
    from causalcore.search import graph_losses

    calls = []

    def recording(*args, **kwargs):
        calls.append(args[3].shape)
        return graph_losses.graph_sample_losses(*args, **kwargs)

    monkeypatch.setattr(discovery, "graph_sample_losses", recording)
    model, x, y, q, log_std = _small_case(discrete=True)
    discovery._objective(q, model, x, y, config("categorical", estimator="exact"), 1.0, torch.Generator().manual_seed(0))
    assert calls == [q.graphs.shape]
