"""One graph bit masking several dimensions: the grouped MLP against the ungrouped one with the expanded mask."""

import numpy as np
import pytest
import torch

from causalcore.imitation.bc import BCConfig, train_bc
from causalcore.imitation.graph_conditional import GraphConditionalMLP
from causalcore.imitation.serialize import load_policy, save_policy

pytestmark = pytest.mark.usefixtures("one_torch_thread")


def test_a_grouped_bit_masks_every_dimension_of_its_variable():
    groups = (0, 0, 1, 2, 1)  # variable 0: dims 0, 1; variable 1: dims 2, 4; variable 2: dim 3
    model = GraphConditionalMLP(3, 2, discrete=True, groups=groups)
    assert model.n_vars == 3 and model.n_inputs == 5 and model.net[0].in_features == 5 + 3
    x = torch.randn(6, 5)
    graph = torch.tensor([1.0, 0.0, 1.0])
    # The first layer sees [z * mask, graph], mask the graph spread over the dimensions: computed by hand here.
    z = (x - model.obs_mean) / model.obs_std
    mask = torch.tensor([1.0, 1.0, 0.0, 1.0, 0.0])
    expected = model.net(torch.cat([z * mask, graph.expand(6, 3)], dim=-1))
    torch.testing.assert_close(model(x, graph), expected)
    # A masked variable's dimensions do not matter; a kept one's do.
    moved = x.clone()
    moved[:, [2, 4]] += 5.0
    torch.testing.assert_close(model(moved, graph), model(x, graph))
    moved[:, 0] += 5.0
    assert not torch.allclose(model(moved, graph), model(x, graph))


def test_ungrouped_models_are_as_before_and_grouped_ones_round_trip(tmp_path):
    plain = GraphConditionalMLP(4, 3, discrete=True)
    assert plain.net[0].in_features == 8 and "groups" not in plain.config()  # files of earlier runs load unchanged
    states = np.random.default_rng(0).normal(size=(64, 4)).astype(np.float32)
    actions = (states[:, 0] > 0).astype(np.int64)
    result = train_bc(states, actions, discrete=True, n_actions=2, config=BCConfig(steps=20, graphs="uniform"), seed=0, groups=(0, 0, 1, 1))
    assert result.model.n_vars == 2 and result.model.config()["groups"] == [0, 0, 1, 1]
    save_policy(result.model, tmp_path / "p.pt")
    loaded = load_policy(tmp_path / "p.pt")
    x, g = torch.as_tensor(states), torch.tensor([1.0, 0.0])
    torch.testing.assert_close(loaded(x, g), result.model(x, g))


def test_groups_must_cover_every_variable():
    with pytest.raises(ValueError, match="groups must name every one of the 3 variables"):
        GraphConditionalMLP(3, 2, discrete=True, groups=(0, 0, 1))
