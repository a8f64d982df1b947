"""What the previous action alone tells about the next one (an Atari game's row of Table 4.1), against hand-worked values."""

from __future__ import annotations

import math

import numpy as np
import pytest

from causalcore.data.demonstrations import Demonstrations, save_demos
from causalcore.studies.mutual_information_table import (
    previous_action_information,
    previous_action_rows,
    stored_action_pairs,
)


def test_an_action_that_always_repeats_tells_everything_and_an_independent_one_nothing():
    same = previous_action_information([0, 0, 1, 1], [0, 0, 1, 1], n_actions=2)
    assert same == pytest.approx(dict(mi=1.0, action_entropy=1.0, repeat=1.0, prev_accuracy=1.0, prior_accuracy=0.5))
    independent = previous_action_information([0, 0, 1, 1], [0, 1, 0, 1], n_actions=2)
    assert independent == pytest.approx(dict(mi=0.0, action_entropy=1.0, repeat=0.5, prev_accuracy=0.5, prior_accuracy=0.5))


def test_a_lopsided_joint_by_hand():
    # p(prev, next): (0,0) 1/2, (0,1) 1/4, (1,1) 1/4; p(prev) = (3/4, 1/4), p(next) = (1/2, 1/2); a third action never taken.
    got = previous_action_information([0, 0, 0, 1], [0, 0, 1, 1], n_actions=3)
    mi = 0.5 * math.log2(0.5 / 0.375) + 0.25 * math.log2(0.25 / 0.375) + 0.25 * math.log2(0.25 / 0.125)
    assert got["mi"] == pytest.approx(mi) and mi == pytest.approx(0.3112781, abs=1e-7)
    # previous 0 answers 0 (right on 2 of its 3), previous 1 answers 1 (right on 1 of 1)
    assert got["prev_accuracy"] == pytest.approx(0.75) and got["repeat"] == pytest.approx(0.75)
    assert got["action_entropy"] == pytest.approx(1.0) and got["prior_accuracy"] == pytest.approx(0.5)


def test_actions_of_another_game_or_unpaired_are_refused():
    with pytest.raises(ValueError, match="outside 0..5"):
        previous_action_information([0, 8], [1, 2], n_actions=6)
    with pytest.raises(ValueError, match="as many previous actions as actions"):
        previous_action_information([0, 1], [1], n_actions=6)


def test_the_pairs_are_read_back_from_a_stored_file_without_its_frames(tmp_path):
    rng = np.random.default_rng(0)
    n = 50
    action = rng.integers(0, 6, n)
    prev = np.r_[0, action[:-1]]
    demos = Demonstrations(
        obs=rng.integers(0, 255, (n, 2, 32, 32), dtype=np.uint8), prev_action=prev[:, None].astype(np.float32),
        action=action, episode=np.zeros(n, dtype=np.int64), step=np.arange(n), reward=np.zeros(n, dtype=np.float32),
    )
    path = save_demos(demos, tmp_path / "pool.parquet")
    got_prev, got_action = stored_action_pairs(path, 40)
    assert got_prev.tolist() == prev[:40].tolist() and got_action.tolist() == action[:40].tolist()
    with pytest.raises(ValueError, match="holds 50 demonstrations, fewer than the 60"):
        stored_action_pairs(path, 60)
    (row,) = previous_action_rows("pong", got_prev, got_action, 6)
    assert row["variable"] == "prev_action" and not row["is_cause"] and row["conditional_mi"] == 0.0
