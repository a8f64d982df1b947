"""The seed offsets: fixed (stored results were computed with them) and apart from one another."""

import numpy as np

from causalcore.data import seeds


def test_offsets_are_the_ones_the_stored_results_used():
    assert [seeds.evaluation_seed(3), seeds.intervention_seed(3), seeds.disputed_seed(3)] == [20_003, 30_003, 40_003]
    assert seeds.demo_seed(4) == 4 * 7919 and (seeds.HELD_OUT, seeds.VAE_FRAMES) == (10_000, 10_001)
    a, b = seeds.sampled_actions_rng(7, 2).random(3), np.random.default_rng([7, 0x5A4D, 2]).random(3)
    np.testing.assert_array_equal(a, b)


def test_the_streams_of_a_sweep_never_share_a_seed():
    study = range(10_000)  # sweeps run far fewer seeds
    streams = [{f(s) for s in study} for f in (seeds.evaluation_seed, seeds.intervention_seed, seeds.disputed_seed)]
    streams.append({seeds.HELD_OUT, seeds.VAE_FRAMES})
    assert sum(len(s) for s in streams) == len(set().union(*streams))
