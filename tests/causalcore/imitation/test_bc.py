import numpy as np
import torch

from causalcore.imitation.bc import BCConfig, train_bc
from causalcore.imitation.graph_conditional import GraphConditionalMLP
from causalcore.imitation.losses import dataset_loss
from causalcore.search.graph_losses import graph_losses


def numpy_forward(model: GraphConditionalMLP, x: np.ndarray, graph: np.ndarray) -> np.ndarray:
    """f([X * G, G]) by hand: standardize, mask, concatenate the mask, ReLU layers (an independent forward pass)."""
    z = (x - model.obs_mean.numpy()) / model.obs_std.numpy()
    h = np.concatenate([z * graph, np.broadcast_to(graph, z.shape)], axis=1)
    linears = [m for m in model.net if isinstance(m, torch.nn.Linear)]
    for i, layer in enumerate(linears):
        h = h @ layer.weight.detach().numpy().T + layer.bias.detach().numpy()
        if i < len(linears) - 1:
            h = np.maximum(h, 0.0)
    return h


def test_the_loss_of_a_fixed_model_by_hand():
    # Zero weights: the logits are the last bias, so the cross-entropy is -log softmax(bias)[a].
    model = GraphConditionalMLP(2, 3, discrete=True, hidden=4, n_layers=2)
    with torch.no_grad():
        for p in model.parameters():
            p.zero_()
        model.net[-1].bias.copy_(torch.tensor([0.0, 1.0, 2.0]))
    x = np.array([[0.5, -1.0], [2.0, 3.0]], dtype=np.float32)
    y = np.array([2, 0])
    log_z = np.log(1 + np.e + np.e**2)
    assert np.isclose(dataset_loss(model, x, y), ((log_z - 2.0) + (log_z - 0.0)) / 2, rtol=1e-6)
    # Continuous actions: the mean over samples of the mean squared error over action dimensions.
    reg = GraphConditionalMLP(2, 2, discrete=False, hidden=4, n_layers=2)
    with torch.no_grad():
        for p in reg.parameters():
            p.zero_()
        reg.net[-1].bias.copy_(torch.tensor([1.0, -1.0]))
    a = np.array([[1.0, 1.0], [3.0, -1.0]], dtype=np.float32)
    assert np.isclose(dataset_loss(reg, x, a), ((0 + 4) / 2 + (4 + 0) / 2) / 2, rtol=1e-6)


def test_bc_fits_a_separable_problem_and_reports_its_loss():
    rng = np.random.default_rng(0)
    x = rng.normal(size=(400, 2)).astype(np.float32)
    y = (x[:, 0] + x[:, 1] > 0).astype(np.int64)
    result = train_bc(x, y, discrete=True, n_actions=2, config=BCConfig(steps=600), seed=0)
    # The reported training loss is the cross-entropy of the trained network, computed here by hand.
    logits = numpy_forward(result.model, x.astype(np.float64), np.ones(2))
    log_p = logits - np.log(np.exp(logits).sum(axis=1, keepdims=True))
    assert np.isclose(result.train_loss, -log_p[np.arange(len(y)), y].mean(), rtol=1e-4)
    # Chance-level cross-entropy is log 2 = 0.693; a separable problem must go far below it.
    assert result.train_loss < 0.15


def test_bc_regression_and_determinism():
    rng = np.random.default_rng(1)
    x = rng.normal(size=(300, 3)).astype(np.float32)
    y = np.stack([x[:, 0] - x[:, 2], 0.5 * x[:, 1]], axis=1).astype(np.float32)
    a = train_bc(x, y, discrete=False, n_actions=2, config=BCConfig(steps=800), seed=3)
    b = train_bc(x, y, discrete=False, n_actions=2, config=BCConfig(steps=800), seed=3)
    assert a.train_loss == b.train_loss
    assert a.train_loss < 0.05 * float(np.mean(y**2))


def test_graph_losses_match_one_graph_at_a_time():
    rng = np.random.default_rng(2)
    x = rng.normal(size=(200, 3)).astype(np.float32)
    y = (x[:, 0] > 0).astype(np.int64)
    model = train_bc(x, y, discrete=True, n_actions=2, config=BCConfig(steps=300, graphs="uniform"), seed=0).model
    graphs = np.array([[1, 1, 1], [1, 0, 0], [0, 1, 1], [0, 0, 0]])
    batched = graph_losses(model, x, y, graphs)
    single = [dataset_loss(model, x, y, graph=g) for g in graphs]
    np.testing.assert_allclose(batched, single, rtol=1e-5)
    # The graph with the cause predicts; the one without it cannot beat chance by much.
    assert batched[1] < 0.3 < batched[2]


def test_a_budget_in_epochs_grows_with_the_data_above_its_floor():
    # ceil(epochs * n / batch), never under ``steps``; a data set smaller than the batch is one batch a pass.
    config = BCConfig(batch_size=256, steps=10, epochs=3)
    assert config.steps_for(1000) == 12  # ceil(3000 / 256)
    assert config.steps_for(10_000) == 118  # ceil(30000 / 256)
    assert config.steps_for(500) == 10  # ceil(1500 / 256) = 6, under the floor
    assert BCConfig(batch_size=256, steps=1, epochs=3).steps_for(100) == 3  # batch 100: a pass is one step
    assert BCConfig(steps=7).steps_for(10**6) == 7  # no epochs: a fixed number of steps
    # Unset, the new fields leave a config's dict (its cache key) as it was.
    assert set(BCConfig().to_dict()) == {"hidden", "n_layers", "learning_rate", "weight_decay", "batch_size", "steps", "graphs"}
    assert BCConfig(epochs=2, precision="bfloat16").to_dict()["epochs"] == 2


def test_bc_takes_the_steps_its_epochs_ask_for():
    rng = np.random.default_rng(0)
    x, y = rng.normal(size=(300, 3)).astype(np.float32), rng.integers(0, 2, 300)
    result = train_bc(x, y, discrete=True, n_actions=2, config=BCConfig(batch_size=64, steps=1, epochs=2.5), seed=0)
    assert result.steps == 12 and abs(result.epochs - 12 * 64 / 300) < 1e-12  # ceil(750 / 64)
