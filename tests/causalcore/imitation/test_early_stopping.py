"""The validation split that early stopping stops on: whole episodes, seeded, within the asked share."""

import numpy as np
import pytest

from causalcore.imitation.early_stopping import split_rng, validation_split


def _episodes(lengths) -> np.ndarray:
    return np.repeat(np.arange(len(lengths)), lengths)


def test_the_split_holds_out_whole_episodes_within_the_share():
    lengths = [30, 5, 12, 40, 8, 25, 9, 17, 3, 51]
    episode = _episodes(lengths)
    n = len(episode)
    for seed in range(10):
        split = validation_split(episode, n, 0.2, split_rng(seed))
        assert split.whole_episodes and split.episodes == len(set(episode[split.validation]))
        held, kept = set(episode[split.validation]), set(episode[split.train])
        assert held and kept and not held & kept, "an episode is on both sides"
        assert len(split.validation) == sum(lengths[e] for e in held), "a held-out episode is not whole"
        assert len(split.validation) <= 0.2 * n
        np.testing.assert_array_equal(np.sort(np.concatenate([split.train, split.validation])), np.arange(n))
        assert (np.diff(split.train) > 0).all() and (np.diff(split.validation) > 0).all(), "each side stays in time order"


def test_the_split_is_seeded():
    episode = _episodes([10] * 20)
    same = [validation_split(episode, len(episode), 0.25, split_rng(3)).validation for _ in range(2)]
    np.testing.assert_array_equal(*same)
    chosen = {tuple(np.unique(episode[validation_split(episode, len(episode), 0.25, split_rng(s)).validation])) for s in range(6)}
    assert len(chosen) > 1, "the seed does not change which episodes are held out"
    assert all(len(c) == 5 for c in chosen)  # 0.25 of 200 samples: five episodes of ten


def test_without_an_episode_that_fits_the_split_is_the_tail():
    # One long game, or two whose shorter one is over the share: the last floor(0.1 n) samples.
    for episode in (np.zeros(95, np.int64), _episodes([60, 35]), None):
        split = validation_split(episode, 95, 0.1, split_rng(0))
        assert not split.whole_episodes and split.episodes == 0
        np.testing.assert_array_equal(split.validation, np.arange(86, 95))
        np.testing.assert_array_equal(split.train, np.arange(86))
    with pytest.raises(ValueError, match="at least 2 samples"):
        validation_split(None, 1, 0.5, split_rng(0))
    with pytest.raises(ValueError, match="one episode index per sample"):
        validation_split(np.zeros(4), 5, 0.5, split_rng(0))
