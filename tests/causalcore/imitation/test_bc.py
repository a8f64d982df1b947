import numpy as np

from causalcore.imitation.bc import BCConfig, train_bc
from causalcore.imitation.losses import dataset_loss
from causalcore.search.graph_losses import graph_losses


def test_bc_fits_a_separable_problem():
    rng = np.random.default_rng(0)
    x = rng.normal(size=(400, 2)).astype(np.float32)
    y = (x[:, 0] + x[:, 1] > 0).astype(np.int64)
    result = train_bc(x, y, discrete=True, n_actions=2, config=BCConfig(steps=600), seed=0)
    logits_correct = dataset_loss(result.model, x, y)
    assert result.train_loss == logits_correct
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
