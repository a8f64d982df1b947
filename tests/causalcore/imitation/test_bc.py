import numpy as np
import pytest
import torch

from causalcore.imitation.bc import BCConfig, train_bc
from causalcore.imitation.early_stopping import split_rng, validation_split
from causalcore.imitation.graph_conditional import GraphConditionalMLP
from causalcore.imitation.losses import dataset_loss
from causalcore.search.graph_losses import graph_losses
from tests.causalcore.imitation.by_hand import numpy_forward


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


# --- early stopping on a validation split of the training episodes ----------------------------


def _noisy_labels(n: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """A planted over-fitting problem: the action is the sign of x0, but 30% of the labels are flipped."""
    x = rng.normal(size=(n, 2)).astype(np.float32)
    y = (x[:, 0] > 0).astype(np.int64)
    return x, np.where(rng.random(n) < 0.3, 1 - y, y)


def _cross_entropy(logits: np.ndarray, y: np.ndarray) -> float:
    log_p = logits - np.log(np.exp(logits).sum(axis=1, keepdims=True))
    return float(-log_p[np.arange(len(y)), y].mean())


def test_early_stopping_stops_an_over_fitting_imitator_at_its_best_weights():
    rng = np.random.default_rng(0)
    x, y = _noisy_labels(240, rng)
    x_test, y_test = _noisy_labels(4000, rng)
    episodes = np.repeat(np.arange(24), 10)
    fixed = BCConfig(steps=1500, batch_size=32)
    stopping = BCConfig(steps=1500, batch_size=32, validation=0.25, eval_every=25, patience=4)
    to_the_end = train_bc(x, y, discrete=True, n_actions=2, config=fixed, seed=0)
    stopped = train_bc(x, y, discrete=True, n_actions=2, config=stopping, seed=0, episodes=episodes)
    assert to_the_end.steps_trained == to_the_end.best_step == to_the_end.steps == 1500
    assert stopped.steps == 1500 and stopped.best_step < stopped.steps_trained < 1500, "it did not stop early"
    history = dict(stopped.validation_history)
    assert sorted(history) == list(range(25, stopped.steps_trained + 1, 25))
    assert stopped.steps_trained == stopped.best_step + 4 * 25  # patience 4: four evaluations without a new best
    assert min(history.values()) == history[stopped.best_step] == stopped.validation_loss
    # The returned weights are the best ones: their loss on the held-out episodes (the same seeded split, a
    # forward pass by hand) is the best validation loss seen.
    split = validation_split(episodes, len(x), 0.25, split_rng(0))
    assert stopped.validation_samples == len(split.validation) == 60 and stopped.validation_episodes == split.episodes == 6
    by_hand = _cross_entropy(numpy_forward(stopped.model, x[split.validation].astype(np.float64), np.ones(2)), y[split.validation])
    assert np.isclose(by_hand, stopped.validation_loss, rtol=1e-5)
    # Fitted (and standardized) on the other episodes only; better on fresh samples than training to the end.
    np.testing.assert_allclose(stopped.model.obs_mean.numpy(), x[split.train].mean(0), rtol=1e-5)
    assert dataset_loss(stopped.model, x_test, y_test) < dataset_loss(to_the_end.model, x_test, y_test) - 0.03


def test_uniform_graphs_stop_on_the_mean_over_one_fixed_graph_per_validation_sample():
    rng = np.random.default_rng(1)
    x, y = _noisy_labels(240, rng)
    x = np.concatenate([x, rng.normal(size=(240, 1)).astype(np.float32)], axis=1)  # a third, irrelevant variable
    episodes = np.repeat(np.arange(24), 10)
    config = BCConfig(steps=1500, batch_size=32, graphs="uniform", validation=0.25, eval_every=25, patience=4)
    result = train_bc(x, y, discrete=True, n_actions=2, config=config, seed=5, episodes=episodes)
    assert result.steps_trained < 1500
    # The split's generator draws the episodes first, then one uniform graph per validation sample.
    rng = split_rng(5)
    split = validation_split(episodes, len(x), 0.25, rng)
    graphs = rng.integers(0, 2, (len(split.validation), 3)).astype(np.float64)  # [V, 3]
    by_hand = _cross_entropy(numpy_forward(result.model, x[split.validation].astype(np.float64), graphs), y[split.validation])
    assert np.isclose(by_hand, result.validation_loss, rtol=1e-5)
    again = train_bc(x, y, discrete=True, n_actions=2, config=config, seed=5, episodes=episodes)
    assert again.validation_history == result.validation_history and again.train_loss == result.train_loss


def test_atari_bc_stops_early_on_whole_episodes_of_frames():
    from causalcore.data.demonstrations import Demonstrations
    from causalcore.imitation.bc import atari_dataset_loss, train_atari_bc

    rng = np.random.default_rng(0)
    n = 320
    demos = Demonstrations(
        episode=np.repeat(np.arange(16), 20).astype(np.int32), step=np.tile(np.arange(20), 16).astype(np.int32),
        obs=rng.integers(0, 256, (n, 2, 32, 32), dtype=np.uint8), prev_action=rng.integers(0, 6, (n, 1)).astype(np.float32),
        action=rng.integers(0, 6, n).astype(np.int64), reward=np.zeros(n, np.float32),
    )  # labels unrelated to the frames: all a network can do is memorize them
    config = BCConfig(steps=400, batch_size=32, validation=0.25, eval_every=10, patience=3)
    result = train_atari_bc(demos, "confounded", n_actions=6, config=config, seed=0)
    assert result.best_step < result.steps_trained < 400
    split = validation_split(demos.episode, n, 0.25, split_rng(0))
    assert split.whole_episodes and len(split.validation) == 80 == result.validation_samples and result.validation_episodes == 4
    held_out = Demonstrations(**{k: getattr(demos, k)[split.validation] for k in ("episode", "step", "obs", "prev_action", "action", "reward")})
    assert np.isclose(atari_dataset_loss(result.model, held_out, "confounded"), result.validation_loss, rtol=1e-5)
    assert result.validation_loss == min(loss for _, loss in result.validation_history)


def test_early_stopping_config_is_checked_and_keys_only_where_set():
    for bad, message in (
        (dict(validation=0.0), "validation must be a share in"), (dict(validation=0.7), "validation must be a share in"),
        (dict(validation=0.1, eval_every=0), "eval_every must be positive"), (dict(validation=0.1, patience=-1), "patience must be positive"),
        (dict(patience=3), "set validation too"), (dict(eval_every=50), "set validation too"),
    ):
        with pytest.raises(ValueError, match=message) as error:
            BCConfig(**bad)
        assert "\n" not in str(error.value)
    assert "validation" not in BCConfig(epochs=2).to_dict() and "patience" not in BCConfig().to_dict()
    keyed = BCConfig(validation=0.1, eval_every=50).to_dict()
    assert (keyed["validation"], keyed["eval_every"], keyed["patience"]) == (0.1, 50, 5)
    assert BCConfig(**keyed) == BCConfig(validation=0.1, eval_every=50)
    assert BCConfig().stopping == "fixed budget" and "patience 5" in BCConfig(validation=0.1).stopping


def _replayed_graph_bc(x: np.ndarray, y: np.ndarray, config: BCConfig, seed: int, draw_graphs) -> GraphConditionalMLP:
    """The BC loop written out by hand: the model from the seeded generator, then per step the sample
    indices and ``draw_graphs(B, N, generator)`` from the same generator, MSE, one Adam step."""
    from causalcore.imitation.graph_conditional import imitator_for

    xt, yt = torch.as_tensor(x), torch.as_tensor(y)
    generator = torch.Generator().manual_seed(seed)
    model = imitator_for(xt, y.shape[1], discrete=False, hidden=config.hidden, n_layers=config.n_layers, generator=generator)
    optimizer = torch.optim.Adam(model.parameters(), lr=config.learning_rate)
    for _ in range(config.steps):
        idx = torch.randint(0, len(x), (config.batch_size,), generator=generator)
        graph = draw_graphs(config.batch_size, x.shape[1], generator)
        loss = torch.nn.functional.mse_loss(model(xt[idx], graph), yt[idx])
        optimizer.zero_grad(set_to_none=True)
        loss.backward()
        optimizer.step()
    return model


@pytest.mark.parametrize("graphs, keep, draw", [
    ("uniform", None, lambda b, n, g: torch.randint(0, 2, (b, n), generator=g).float()),  # eq. 4.1's draws, as before "bernoulli" existed
    ("bernoulli", 0.8, lambda b, n, g: (torch.rand((b, n), generator=g) < 0.8).float()),
])
def test_graph_conditional_bc_draws_its_graphs_as_written_out_by_hand(graphs, keep, draw):
    rng = np.random.default_rng(0)
    x = rng.normal(size=(200, 5)).astype(np.float32)
    y = np.stack([x[:, 0] * x[:, 1], np.sin(x[:, 2])], axis=1).astype(np.float32)
    config = BCConfig(hidden=16, n_layers=3, steps=30, batch_size=16, graphs=graphs, keep=keep)
    trained = train_bc(x, y, discrete=False, n_actions=2, config=config, seed=3).model
    by_hand = _replayed_graph_bc(x, y, config, 3, draw)
    for p, q in zip(trained.parameters(), by_hand.parameters(), strict=True):
        assert torch.equal(p, q)


def test_bernoulli_graphs_keep_each_variable_with_their_probability():
    from causalcore.imitation.bc import training_graphs, validation_graphs

    n, n_vars, keep = 20_000, 14, 0.8
    config = BCConfig(graphs="bernoulli", keep=keep)
    for graphs in (training_graphs(config, n, n_vars, torch.Generator().manual_seed(0)),
                   validation_graphs(config, n, n_vars, np.random.default_rng(0))):
        assert graphs.shape == (n, n_vars) and set(graphs.unique().tolist()) <= {0.0, 1.0}
        se = np.sqrt(keep * (1 - keep) / n)  # of one variable's keep rate
        assert np.all(np.abs(graphs.mean(0).numpy() - keep) < 4.5 * se), graphs.mean(0)
        # Independent bits: the all-ones graph (and a true graph of 11 causes, 3 nuisances) at their product's rate.
        assert abs(float((graphs.sum(1) == n_vars).float().mean()) - keep**n_vars) < 4.5 * np.sqrt(keep**n_vars / n)
        truth = torch.tensor([1.0] * 11 + [0.0] * 3)
        p_truth = keep**11 * (1 - keep) ** 3
        assert abs(float((graphs == truth).all(1).float().mean()) - p_truth) < 4.5 * np.sqrt(p_truth / n) + 1e-4


def test_graph_sampling_config_is_checked_and_keys_keep_only_where_set():
    from causalcore.imitation.bc import graph_conditional

    for bad, message in (
        (dict(graphs="bernoulli"), "needs keep"), (dict(graphs="bernoulli", keep=1.0), "needs keep"), (dict(graphs="bernoulli", keep=0.0), "needs keep"),
        (dict(keep=0.8), "keep probability of graphs='bernoulli'"), (dict(graphs="uniform", keep=0.5), "keep probability of graphs='bernoulli'"),
        (dict(graphs="halves"), "graphs must be one of"),
    ):
        with pytest.raises(ValueError, match=message) as error:
            BCConfig(**bad)
        assert "\n" not in str(error.value)
    assert "keep" not in BCConfig(graphs="uniform").to_dict()  # the keys of every config without it stay as they were
    keyed = BCConfig(graphs="bernoulli", keep=0.9).to_dict()
    assert keyed["keep"] == 0.9 and BCConfig(**keyed) == BCConfig(graphs="bernoulli", keep=0.9)
    # The graph-conditional policy: uniform graphs (eq. 4.1) unless the config names its own distribution.
    assert graph_conditional(BCConfig(steps=7)) == BCConfig(steps=7, graphs="uniform")
    assert graph_conditional(BCConfig(graphs="bernoulli", keep=0.9)) == BCConfig(graphs="bernoulli", keep=0.9)


def test_a_cosine_schedule_decays_adams_rate_to_zero_over_the_budget(monkeypatch):
    # The rate of each optimizer step, read off Adam as it steps: lr * (1 + cos(pi t / T)) / 2 for t = 0..T-1,
    # by hand for T = 4: 1, (1 + 1/sqrt 2) / 2, 1/2, (1 - 1/sqrt 2) / 2 of lr; a constant rate stays lr.
    seen: list[float] = []
    step = torch.optim.Adam.step

    def recording_step(self, *args, **kwargs):
        seen.append(self.param_groups[0]["lr"])
        return step(self, *args, **kwargs)

    monkeypatch.setattr(torch.optim.Adam, "step", recording_step)
    rng = np.random.default_rng(0)
    x, y = rng.normal(size=(32, 3)).astype(np.float32), rng.normal(size=(32, 2)).astype(np.float32)
    fit = dict(discrete=False, n_actions=2, seed=0)
    cosine = BCConfig(hidden=8, steps=4, batch_size=8, learning_rate=0.01, lr_schedule="cosine")
    decayed = train_bc(x, y, config=cosine, **fit)
    r = 1 / np.sqrt(2)
    assert np.allclose(seen, [0.01, 0.01 * (1 + r) / 2, 0.005, 0.01 * (1 - r) / 2], rtol=1e-12, atol=0)
    seen.clear()
    constant = train_bc(x, y, config=BCConfig(hidden=8, steps=4, batch_size=8, learning_rate=0.01), **fit)
    assert seen == [0.01] * 4
    # Same seed, same minibatches and first step: the weights part only where the rates did.
    assert not torch.equal(decayed.model.net[0].weight, constant.model.net[0].weight)


def test_the_lr_schedule_is_checked_and_keyed_only_where_set():
    with pytest.raises(ValueError, match="lr_schedule must be one of") as error:
        BCConfig(lr_schedule="linear-ish")
    assert "\n" not in str(error.value)
    # The keys of a constant-rate config are those it had before the field existed (cached results stay theirs).
    assert list(BCConfig(hidden=256, steps=5000).to_dict()) == ["hidden", "n_layers", "learning_rate", "weight_decay", "batch_size", "steps", "graphs"]
    keyed = BCConfig(lr_schedule="cosine").to_dict()
    assert keyed["lr_schedule"] == "cosine" and BCConfig(**keyed) == BCConfig(lr_schedule="cosine")


LISTED = ("11100", "11111", "10101")


def test_listed_graphs_are_drawn_uniformly_from_the_list_and_no_other():
    from causalcore.imitation.bc import training_graphs, validation_graphs

    n = 30_000
    config = BCConfig(graphs="listed", listed=LISTED)
    rows = torch.tensor([[float(b) for b in bits] for bits in LISTED])
    for graphs in (training_graphs(config, n, 5, torch.Generator().manual_seed(0)), validation_graphs(config, n, 5, np.random.default_rng(0))):
        assert graphs.shape == (n, 5)
        which = (graphs[:, None, :] == rows[None]).all(-1)  # [n, K]: the listed graph each draw equals
        assert torch.all(which.sum(1) == 1)  # every draw is one of the listed graphs
        se = np.sqrt((1 / 3) * (2 / 3) / n)
        assert np.all(np.abs(which.float().mean(0).numpy() - 1 / 3) < 4.5 * se), which.float().mean(0)


def test_graph_conditional_bc_on_listed_graphs_is_the_loop_written_out_by_hand():
    rows = torch.tensor([[float(b) for b in bits] for bits in LISTED])
    rng = np.random.default_rng(0)
    x = rng.normal(size=(200, 5)).astype(np.float32)
    y = np.stack([x[:, 0] * x[:, 1], np.sin(x[:, 2])], axis=1).astype(np.float32)
    config = BCConfig(hidden=16, n_layers=3, steps=30, batch_size=16, graphs="listed", listed=LISTED)
    trained = train_bc(x, y, discrete=False, n_actions=2, config=config, seed=3).model
    by_hand = _replayed_graph_bc(x, y, config, 3, lambda b, n, g: rows[torch.randint(len(rows), (b,), generator=g)])
    for p, q in zip(trained.parameters(), by_hand.parameters(), strict=True):
        assert torch.equal(p, q)


def test_listed_graphs_are_checked_and_keyed_only_where_set():
    from causalcore.imitation.bc import training_graphs

    for bad, message in (
        (dict(graphs="listed"), "needs listed"), (dict(graphs="listed", listed=()), "needs listed"),
        (dict(graphs="listed", listed=("110", "1101")), "needs listed"), (dict(graphs="listed", listed=("1a0",)), "needs listed"),
        (dict(graphs="uniform", listed=("11",)), "names the graphs of graphs='listed'"),
    ):
        with pytest.raises(ValueError, match=message) as error:
            BCConfig(**bad)
        assert "\n" not in str(error.value)
    with pytest.raises(ValueError, match="graphs over 5 variables, the states have 4"):
        training_graphs(BCConfig(graphs="listed", listed=LISTED), 8, 4, torch.Generator().manual_seed(0))
    assert "listed" not in BCConfig(graphs="uniform").to_dict()
    keyed = BCConfig(graphs="listed", listed=LISTED).to_dict()
    # Read back from JSON (a list), the config is the same one and keys the same.
    import json

    again = BCConfig(**json.loads(json.dumps(keyed)))
    assert again == BCConfig(graphs="listed", listed=LISTED) and again.to_dict() == keyed and keyed["listed"] == LISTED
