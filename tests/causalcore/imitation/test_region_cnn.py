"""The graph-conditional CNN over frame regions: its masks by hand, its graph input, its training and files."""

import numpy as np
import pytest
import torch

from causalcore.envs.atari import imitator_states
from causalcore.envs.digits import patch_shape
from causalcore.imitation.bc import BCConfig
from causalcore.imitation.region_cnn import (
    RegionGraphCNN,
    RegionGraphPolicy,
    region_dataset_loss,
    train_region_bc,
)
from causalcore.representation.regions import REGIONS, TRUE_GRAPH, pong_regions, region_graphs


def two_regions() -> np.ndarray:
    regions = np.zeros((2, 32, 32), dtype=bool)
    regions[0, 0:2, 10:20] = True
    regions[1, :6, :4] = True
    return regions


def test_a_dropped_region_is_zero_in_both_frames_and_nothing_else_changes():
    model = RegionGraphCNN(6, two_regions())
    mask = model.pixel_mask(torch.tensor([[1.0, 0.0], [0.0, 1.0], [1.0, 1.0]]))  # [3, 1, 32, 32]
    expected = np.ones((3, 32, 32), dtype=np.float32)
    expected[0, :6, :4] = 0  # the second region dropped
    expected[1, 0:2, 10:20] = 0  # the first
    np.testing.assert_array_equal(mask[:, 0].numpy(), expected)
    # The network sees the masked frames: pixels of a dropped region do not move its output, a kept one's do.
    frames = torch.randint(0, 256, (1, 2, 32, 32), dtype=torch.uint8)
    other = frames.clone()
    other[:, :, :6, :4] = 255 - other[:, :, :6, :4]  # only the digit's region differs
    drop_digit, keep_all = torch.tensor([1.0, 0.0]), torch.ones(2)
    torch.testing.assert_close(model(frames, drop_digit), model(other, drop_digit), rtol=0, atol=0)
    assert not torch.equal(model(frames, keep_all), model(other, keep_all))


def test_the_graph_is_an_input_beside_the_features():
    model = RegionGraphCNN(6, two_regions())
    blank = torch.zeros(1, 2, 32, 32, dtype=torch.uint8)  # nothing to mask: only the graph input differs
    assert not torch.equal(model(blank, torch.tensor([1.0, 0.0])), model(blank, torch.tensor([1.0, 1.0])))
    assert model.head[0].in_features == 16 * 64 + 2


@pytest.mark.parametrize(
    "regions, match",
    [(np.zeros((2, 16, 16), dtype=bool), "boolean masks"), (np.ones((2, 32, 32), dtype=bool), "must not overlap"),
     (np.zeros((1, 32, 32), dtype=bool), "at least one pixel")],
)
def test_bad_regions_are_refused(regions, match):
    with pytest.raises(ValueError, match=match):
        RegionGraphCNN(6, regions)


def test_pong_regions_are_the_score_band_and_the_digit_patch():
    regions = pong_regions(6)
    assert REGIONS == ("score", "digit") and list(TRUE_GRAPH) == [1.0, 0.0]
    rows, cols = patch_shape(6)
    assert regions[1].sum() == rows * cols == 24 and regions[1, :rows, :cols].all()
    assert regions[0].sum() == 3 * 28 and regions[0, :3, 4:].all()  # rows 0-2, the enemy's and the player's columns
    assert not (regions[0] & regions[1]).any() and not regions[:, 6:].any()  # the field below row 5 is never masked
    np.testing.assert_array_equal(region_graphs(), [[0, 0], [0, 1], [1, 0], [1, 1]])


def test_training_learns_from_the_kept_digit_and_not_from_the_dropped_one():
    """States whose only signal is the drawn previous action, which the label copies: with the digit kept the
    network learns it, with the digit dropped it can only guess (the label spread over 3 actions: log 3)."""
    rng = np.random.default_rng(0)
    n = 300
    frames = np.zeros((n, 2, 32, 32), dtype=np.uint8)
    prev = rng.integers(0, 3, n)
    config = BCConfig(steps=150, batch_size=32, learning_rate=2e-3)
    graphs = np.array([[1.0, 0.0], [1.0, 1.0]], dtype=np.float32)
    model = train_region_bc(frames, prev, prev, n_actions=6, regions=pong_regions(6), graphs=graphs, config=config, seed=0)
    kept = region_dataset_loss(model, frames, prev, prev, [1.0, 1.0])
    dropped = region_dataset_loss(model, frames, prev, prev, [1.0, 0.0])
    assert kept < 0.1 and dropped == pytest.approx(np.log(3), abs=0.1)
    # The policy acts on the confounded state, its own previous action drawn.
    from causalcore.envs.atari_rollout import AtariObs

    obs = AtariObs(expert_frames=None, frames=frames[:8], prev_action=prev[:8], view=frames[:8])
    np.testing.assert_array_equal(RegionGraphPolicy(model, [1.0, 1.0])(obs), prev[:8])
    x = imitator_states(torch.from_numpy(frames[:8]), torch.from_numpy(prev[:8]), "confounded", 6)
    assert (x[:, :, :6, :4] > 0).any()  # the digit is drawn where the region is


def test_a_saved_network_loads_back_the_same(tmp_path):
    from causalcore.imitation.serialize import load_policy, save_policy

    model = RegionGraphCNN(6, pong_regions(6))
    again = RegionGraphCNN.from_config(model.config())
    again.load_state_dict(model.state_dict())
    save_policy(model, tmp_path / "region.pt")
    loaded = load_policy(tmp_path / "region.pt")  # the study's rows task loads it as any imitator file
    assert isinstance(loaded, RegionGraphCNN) and not loaded.training
    frames = torch.randint(0, 256, (4, 2, 32, 32), dtype=torch.uint8)
    for other in (again, loaded):
        torch.testing.assert_close(model(frames, torch.tensor([1.0, 0.0])), other(frames, torch.tensor([1.0, 0.0])), rtol=0, atol=0)
