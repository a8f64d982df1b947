"""Pong's score and digit as regions: the reader that hands the region network the frames, and the intervention
study (policy execution, expert query, dropout, the true graph) over it on a tiny budget."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from causalcore.data.atari_demos import in_view, write_atari_demos
from causalcore.data.demonstrations import load_demos
from causalcore.imitation.bc import BCConfig
from causalcore.imitation.region_cnn import RegionGraphPolicy, seeded_region_cnn, train_region_bc
from causalcore.representation.latents import LatentAtari, LatentGraphPolicy
from causalcore.representation.regions import (
    REGIONS,
    TRUE_GRAPH,
    VIEW,
    PongRegions,
    pong_regions,
    region_graphs,
)
from causalcore.representation.vae_serialize import load_vae, save_vae
from causalcore.search.disagreement import disagreement_scores

pytestmark = pytest.mark.usefixtures("one_torch_thread")


def test_the_reader_hands_over_the_frames_and_names_each_pixels_region():
    reader = PongRegions(6)
    frames = torch.randint(0, 256, (3, 2, 32, 32), dtype=torch.uint8)
    z, logvar = reader.encode(frames)
    assert z.shape == (3, 2048) and z.dtype == torch.float32 and not logvar.any()
    np.testing.assert_array_equal(z.numpy(), frames.reshape(3, -1).numpy().astype(np.float32))
    groups = np.asarray(reader.groups).reshape(2, 32, 32)
    # By hand: the score band is rows 0-2, columns 4-31; the digit's patch rows 0-5, columns 0-3; both frames alike.
    assert (groups[:, 0:3, 4:32] == 0).all() and (groups[:, 0:6, 0:4] == 1).all()
    assert (groups == 0).sum() == 2 * 3 * 28 and (groups == 1).sum() == 2 * 6 * 4 and (groups == -1).sum() == 2048 - 168 - 48
    np.testing.assert_array_equal(reader.true_graph(), [1.0, 0.0])
    with pytest.raises(ValueError, match="regions lie on states"):
        reader.encode(torch.zeros(1, 2, 64, 64, dtype=torch.uint8))


def test_the_reader_round_trips_through_the_representation_file(tmp_path):
    loaded = load_vae(save_vae(PongRegions(6), tmp_path / "regions.pt"))
    assert isinstance(loaded, PongRegions) and loaded.groups == PongRegions(6).groups and loaded.objects == REGIONS


def test_the_network_answers_on_flat_states_as_on_frames_and_every_graph_at_once():
    model = seeded_region_cnn(6, pong_regions(6), torch.Generator().manual_seed(0))
    assert (model.n_vars, model.n_inputs, model.n_outputs) == (2, 2048, 6) and model.groups == PongRegions(6).groups
    frames = torch.randint(0, 256, (5, 2, 32, 32), dtype=torch.uint8)
    flat = PongRegions(6).encode(frames)[0]
    graphs = torch.from_numpy(region_graphs())  # [4, 2]
    together = model.forward_graphs(flat, graphs)  # [4, 5, 6]
    for k, g in enumerate(graphs):
        torch.testing.assert_close(together[k], model(frames, g))
        torch.testing.assert_close(model(flat, g), model(frames, g))
    # The searches' disagreement runs on it as on an MLP over vectors: one score per state, none negative.
    scores = disagreement_scores(model, flat.numpy(), region_graphs(), np.full(4, 0.25))
    assert scores.shape == (5,) and (scores >= 0).all()


@pytest.fixture(scope="module")
def pong_regions_study(tmp_path_factory, untrained_expert):
    """Max-pooled frame demonstrations of the untrained expert and a region network trained on them a few steps."""
    path = write_atari_demos("pong", untrained_expert.act, 60, seed=0, path=tmp_path_factory.mktemp("d") / "d.parquet", max_steps=30,
                             view=VIEW)
    demos = load_demos(path)
    frames = in_view(demos, path, VIEW).obs
    model = train_region_bc(frames, demos.prev_action[:, 0], demos.action, n_actions=6, regions=pong_regions(6), graphs=region_graphs(),
                            config=BCConfig(steps=5, batch_size=16), seed=0)
    return demos, model


def test_the_latent_policy_over_the_reader_acts_as_the_region_policy(pong_regions_study):
    _, model = pong_regions_study
    atari = LatentAtari("pong", PongRegions(6), max_steps=12, view=VIEW)
    seen = []

    def both(obs):
        ours = atari.policy(model, TRUE_GRAPH)(obs)
        seen.append((ours, RegionGraphPolicy(model, TRUE_GRAPH)(obs)))
        return ours

    atari.run(both, 2, seed=3)
    assert len(seen) == 12
    for ours, theirs in seen:
        np.testing.assert_array_equal(ours, theirs)
    assert isinstance(atari.policy(model), LatentGraphPolicy)


def test_intervention_study_over_regions_on_a_tiny_budget(pong_regions_study, untrained_expert):
    from causalcore.studies.interventions import StudyContext
    from causalcore.studies.methods import (
        dropout_rows,
        expert_query_rows,
        policy_execution_rows,
        true_graph_rows,
    )

    demos, model = pong_regions_study
    ctx = StudyContext(env="pong", seed=0, n_demos=len(demos), n_eval_episodes=1, latents=LatentAtari("pong", PongRegions(6), max_steps=10,
                                                                                                        view=VIEW))
    np.testing.assert_array_equal(ctx.truth, TRUE_GRAPH)
    pe = policy_execution_rows(ctx, model, budget=2)
    eq = expert_query_rows(ctx, model, untrained_expert.act, [2, 4], n_mix_episodes=2)
    do, true = dropout_rows(ctx, model), true_graph_rows(ctx, model)
    assert [r["n_episodes"] for r in pe] == [0, 1, 2] and [r["n_queries"] for r in eq] == [2, 4]
    assert do[0]["graph"] == "11" and do[0]["graph_hamming"] == 1
    assert true[0]["graph"] == "10" and true[0]["graph_hamming"] == 0
    rows = pe + eq + do + true
    assert all(len(r["graph"]) == 2 and r["graph_hamming"] == sum(a != b for a, b in zip(r["graph"], "10", strict=True)) for r in rows)
    assert all(np.isfinite(r["reward"]) for r in rows)
    assert policy_execution_rows(ctx, model, budget=2) == pe  # seeded episodes: the same rows again
