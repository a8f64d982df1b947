"""The graph-conditional network's FiLM conditioning and BC's Polyak (EMA) weight averaging (issue 16, item 1)."""

import numpy as np
import pytest
import torch

from causalcore.imitation.bc import BCConfig, ema_update_, train_bc
from causalcore.imitation.graph_conditional import GraphConditionalMLP, imitator_for
from causalcore.imitation.serialize import load_policy, save_policy
from tests.causalcore.imitation.by_hand import numpy_forward


def assert_round_trips(model: GraphConditionalMLP, x: np.ndarray, graphs: np.ndarray, path) -> None:
    """Saved and loaded, the network keeps its conditioning and computes the same actions, bit for bit."""
    save_policy(model, path)
    loaded = load_policy(path)
    assert loaded.config()["conditioning"] == model.conditioning
    with torch.no_grad():
        assert torch.equal(loaded(torch.as_tensor(x), torch.as_tensor(graphs)), model(torch.as_tensor(x), torch.as_tensor(graphs)))


def test_film_with_zero_modulation_is_the_plain_network_on_the_masked_input():
    rng = np.random.default_rng(0)
    x = rng.normal(size=(50, 5)).astype(np.float32)
    gen = torch.Generator().manual_seed(0)
    film = imitator_for(torch.as_tensor(x), 2, discrete=False, hidden=8, n_layers=3, generator=gen, conditioning="film")
    assert film.film[-1].weight.abs().sum() == 0 and film.film[-1].bias.abs().sum() == 0  # an untrained modulation: gamma = beta = 0
    plain = GraphConditionalMLP(5, 2, discrete=False, hidden=8, n_layers=3, obs_mean=film.obs_mean.numpy(), obs_std=film.obs_std.numpy())
    plain.net.load_state_dict(film.net.state_dict())
    graphs = (rng.random((50, 5)) < 0.5).astype(np.float32)
    with torch.no_grad():
        out = film(torch.as_tensor(x), torch.as_tensor(graphs))
        assert out.shape == (50, 2)
        assert torch.allclose(out, plain(torch.as_tensor(x), torch.as_tensor(graphs)), atol=1e-6)
    assert np.allclose(out.numpy(), numpy_forward(plain, x, graphs), atol=1e-5)


def test_film_scales_and_shifts_each_hidden_layer_by_its_graphs_gamma_and_beta():
    rng = np.random.default_rng(1)
    model = GraphConditionalMLP(4, 3, discrete=False, hidden=6, n_layers=4, conditioning="film", film_hidden=5)
    with torch.no_grad():
        for p in model.film.parameters():
            p.copy_(torch.as_tensor(rng.normal(size=p.shape) * 0.5, dtype=torch.float32))
    x = rng.normal(size=(7, 4)).astype(np.float32)
    graphs = (rng.random((7, 4)) < 0.5).astype(np.float32)
    # The modulation by hand: G -> relu(W1 G + b1) -> W2 . + b2, read as gammas then betas, layer by layer [B, 2, L, H].
    w1, b1, w2, b2 = (t.detach().numpy() for t in (model.film[0].weight, model.film[0].bias, model.film[2].weight, model.film[2].bias))
    film = (np.maximum(graphs @ w1.T + b1, 0.0) @ w2.T + b2).reshape(7, 2, 3, 6)
    with torch.no_grad():
        out = model(torch.as_tensor(x), torch.as_tensor(graphs)).numpy()
    assert np.allclose(out, numpy_forward(model, x, graphs, film), atol=1e-5)
    assert not np.allclose(out, numpy_forward(model, x, graphs), atol=1e-3)  # the modulation matters
    # One graph for every state ([N]) as GraphPolicy passes it, and every graph at once.
    with torch.no_grad():
        one = model(torch.as_tensor(x), torch.as_tensor(graphs[0]))
        assert torch.allclose(one[0], torch.as_tensor(out[0]), atol=1e-6)
        assert model.forward_graphs(torch.as_tensor(x), torch.as_tensor(graphs[:2])).shape == (2, 7, 3)


def test_film_networks_round_trip_and_concat_files_keep_their_config(tmp_path):
    model = GraphConditionalMLP(3, 2, discrete=True, hidden=8, n_layers=3, conditioning="film", film_hidden=4)
    with torch.no_grad():
        model.film[-1].bias.fill_(0.3)
    save_policy(model, tmp_path / "film.pt")
    loaded = load_policy(tmp_path / "film.pt")
    assert loaded.config() == model.config() and loaded.config()["conditioning"] == "film" and loaded.config()["film_hidden"] == 4
    x, g = torch.randn(5, 3), torch.tensor([1.0, 0.0, 1.0])
    with torch.no_grad():
        assert torch.equal(loaded(x, g), model(x, g))
    plain = GraphConditionalMLP(3, 2, discrete=True)
    assert "conditioning" not in plain.config() and "film" not in dict(plain.named_children())  # earlier files load unchanged
    with pytest.raises(ValueError, match="conditioning must be one of"):
        GraphConditionalMLP(3, 2, discrete=True, conditioning="gates")


def test_film_trains_through_bc_and_is_keyed_only_where_set():
    rng = np.random.default_rng(0)
    x = rng.normal(size=(200, 4)).astype(np.float32)
    y = np.stack([x[:, 0] * x[:, 1], x[:, 2]], axis=1).astype(np.float32)
    config = BCConfig(hidden=16, n_layers=3, steps=200, batch_size=32, graphs="bernoulli", keep=0.8, conditioning="film")
    result = train_bc(x, y, discrete=False, n_actions=2, config=config, seed=0)
    assert result.model.conditioning == "film" and result.model.film[-1].weight.abs().sum() > 0  # the modulation learned
    assert result.train_loss < float(np.var(y, axis=0).mean())
    assert "conditioning" not in BCConfig().to_dict() and "ema" not in BCConfig().to_dict()
    keyed = BCConfig(conditioning="film", ema=0.99).to_dict()
    assert (keyed["conditioning"], keyed["ema"]) == ("film", 0.99) and BCConfig(**keyed) == BCConfig(conditioning="film", ema=0.99)
    for bad, message in ((dict(conditioning="gates"), "conditioning must be one of"), (dict(ema=1.0), "ema must be a decay"),
                         (dict(ema=0.0), "ema must be a decay"), (dict(ema=0.9, validation=0.1), "early stopping")):
        with pytest.raises(ValueError, match=message):
            BCConfig(**bad)


def test_ema_update_by_hand():
    a, w = [torch.tensor([1.0, 2.0]), torch.tensor([[0.0]])], [torch.tensor([3.0, 0.0]), torch.tensor([[4.0]])]
    ema_update_(a, w, 0.75)  # 0.75 * a + 0.25 * w
    assert torch.allclose(a[0], torch.tensor([1.5, 1.5])) and torch.allclose(a[1], torch.tensor([[1.0]]))
    ema_update_(a, w, 0.5)
    assert torch.allclose(a[0], torch.tensor([2.25, 0.75])) and torch.allclose(a[1], torch.tensor([[2.5]]))


def test_bc_with_ema_holds_the_average_of_its_weight_trajectory():
    # The averaged weights after 2 steps from the initial weights w0: d^2 w0 + d (1 - d) w1 + (1 - d) w2, where
    # w_t are the weights of a plain run after t steps (same seed: same init, minibatches and graphs).
    rng = np.random.default_rng(2)
    x, y = rng.normal(size=(64, 3)).astype(np.float32), rng.normal(size=(64, 2)).astype(np.float32)
    d, fit = 0.6, dict(discrete=False, n_actions=2, seed=5)
    base = dict(hidden=8, n_layers=3, batch_size=16, learning_rate=0.05, graphs="uniform")
    w0 = imitator_for(torch.as_tensor(x), 2, discrete=False, hidden=8, n_layers=3, generator=torch.Generator().manual_seed(5))
    w1 = train_bc(x, y, config=BCConfig(steps=1, **base), **fit).model
    w2 = train_bc(x, y, config=BCConfig(steps=2, **base), **fit).model
    averaged = train_bc(x, y, config=BCConfig(steps=2, ema=d, **base), **fit).model
    for p0, p1, p2, pa in zip(w0.parameters(), w1.parameters(), w2.parameters(), averaged.parameters(), strict=True):
        assert not torch.equal(p1, p2)
        assert torch.allclose(pa, d * d * p0 + d * (1 - d) * p1 + (1 - d) * p2, atol=1e-6)


def test_the_bilinear_term_by_hand_zero_at_first_and_round_trips(tmp_path):
    rng = np.random.default_rng(3)
    x = rng.normal(size=(9, 4)).astype(np.float32)
    graphs = (rng.random((9, 4)) < 0.6).astype(np.float32)
    gen = torch.Generator().manual_seed(1)
    model = imitator_for(torch.as_tensor(x), 2, discrete=False, hidden=6, n_layers=3, generator=gen, conditioning="bilinear")
    assert model.bilinear.weight.shape == (6, 16) and model.bilinear.weight.abs().sum() == 0
    with torch.no_grad():
        assert np.allclose(model(torch.as_tensor(x), torch.as_tensor(graphs)).numpy(), numpy_forward(model, x, graphs), atol=1e-5)
        model.bilinear.weight.copy_(torch.as_tensor(rng.normal(size=(6, 16)), dtype=torch.float32))
        out = model(torch.as_tensor(x), torch.as_tensor(graphs)).numpy()
    # By hand: unit k's first-layer pre-activation gains sum_ij A[k, i, j] (z_i g_i) g_j, A = weight viewed [H, D, N].
    z = (x - model.obs_mean.numpy()) / model.obs_std.numpy()
    a = model.bilinear.weight.detach().numpy().reshape(6, 4, 4)
    linears = [m for m in model.net if isinstance(m, torch.nn.Linear)]
    h = np.concatenate([z * graphs, graphs], axis=1) @ linears[0].weight.detach().numpy().T + linears[0].bias.detach().numpy()
    h = np.maximum(h + np.einsum("bi,kij,bj->bk", z * graphs, a, graphs), 0.0)
    h = np.maximum(h @ linears[1].weight.detach().numpy().T + linears[1].bias.detach().numpy(), 0.0)
    assert np.allclose(out, h @ linears[2].weight.detach().numpy().T + linears[2].bias.detach().numpy(), atol=1e-5)
    assert_round_trips(model, x, graphs, tmp_path / "bilinear.pt")


def test_the_hypernetworks_first_layer_by_hand_zero_at_first_and_round_trips(tmp_path):
    rng = np.random.default_rng(4)
    x = rng.normal(size=(6, 3)).astype(np.float32)
    graphs = (rng.random((6, 3)) < 0.6).astype(np.float32)
    model = imitator_for(torch.as_tensor(x), 2, discrete=False, hidden=5, n_layers=2, generator=torch.Generator().manual_seed(2), conditioning="hyper")
    with torch.no_grad():
        assert np.allclose(model(torch.as_tensor(x), torch.as_tensor(graphs)).numpy(), numpy_forward(model, x, graphs), atol=1e-5)
        for p in model.hyper.parameters():
            p.copy_(torch.as_tensor(rng.normal(size=p.shape), dtype=torch.float32))
        out = model(torch.as_tensor(x), torch.as_tensor(graphs)).numpy()
    # By hand: per sample, the first layer's weights on z * g are W[:, :3] + dW(g), dW = (W2 relu(W1 g + b1) + b2) viewed [H, D].
    w1, b1, w2, b2 = (t.detach().numpy() for t in (model.hyper[0].weight, model.hyper[0].bias, model.hyper[2].weight, model.hyper[2].bias))
    z = (x - model.obs_mean.numpy()) / model.obs_std.numpy()
    first, last = model.net[0], model.net[2]
    for b in range(6):
        delta = (w2 @ np.maximum(w1 @ graphs[b] + b1, 0.0) + b2).reshape(5, 3)
        weights = first.weight.detach().numpy().copy()
        weights[:, :3] += delta
        h = np.maximum(weights @ np.concatenate([z[b] * graphs[b], graphs[b]]) + first.bias.detach().numpy(), 0.0)
        assert np.allclose(out[b], last.weight.detach().numpy() @ h + last.bias.detach().numpy(), atol=1e-5)
    assert_round_trips(model, x, graphs, tmp_path / "hyper.pt")


def test_each_graph_has_its_own_first_layer_bias_row_and_round_trips(tmp_path):
    rng = np.random.default_rng(5)
    x = rng.normal(size=(6, 3)).astype(np.float32)
    graphs = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 1], [1, 1, 1], [1, 0, 1], [1, 0, 0]], dtype=np.float32)
    model = imitator_for(torch.as_tensor(x), 2, discrete=False, hidden=5, n_layers=2, generator=torch.Generator().manual_seed(2), conditioning="embedding")
    codes = model.graph_code.weight.detach().numpy()
    assert codes.shape == (8, 16) and 0.6 < codes.std() < 1.4  # drawn at random, N(0, 1)
    table = codes @ model.graph_bias.weight.detach().numpy().T  # [8, 5]: each graph's first-layer bias
    with torch.no_grad():
        out = model(torch.as_tensor(x), torch.as_tensor(graphs)).numpy()
    # By hand: the row of graph g is sum_j g_j 2^j; its code's projection is added to the first layer's pre-activation.
    z = (x - model.obs_mean.numpy()) / model.obs_std.numpy()
    first, last = model.net[0], model.net[2]
    for b, row in enumerate([0, 1, 6, 7, 5, 1]):
        h = np.maximum(first.weight.detach().numpy() @ np.concatenate([z[b] * graphs[b], graphs[b]]) + first.bias.detach().numpy() + table[row], 0.0)
        assert np.allclose(out[b], last.weight.detach().numpy() @ h + last.bias.detach().numpy(), atol=1e-5)
    assert_round_trips(model, x, graphs, tmp_path / "embedding.pt")
    wide = imitator_for(torch.as_tensor(x), 2, discrete=False, hidden=5, n_layers=2, generator=torch.Generator().manual_seed(2), conditioning="embedding",
                        embedding_scale=3.0)
    assert torch.allclose(wide.graph_code.weight, 3.0 * model.graph_code.weight)  # the same draws, scaled
    assert BCConfig(conditioning="embedding", embedding_scale=2.0).to_dict()["embedding_scale"] == 2.0 and "embedding_scale" not in BCConfig().to_dict()
    with pytest.raises(ValueError, match="embedding_scale"):
        BCConfig(embedding_scale=2.0)
    with pytest.raises(ValueError, match="at most 16 variables"):
        GraphConditionalMLP(17, 2, discrete=True, conditioning="embedding")
