"""VAE latents as the causal variables of Atari (thesis 4.4): latent demonstrations, the digit's latent,
and the intervention study (policy execution, expert query, dropout) over latents on a tiny budget."""

from __future__ import annotations

import numpy as np
import pytest

from causalcore.data.atari_demos import write_atari_demos
from causalcore.data.demonstrations import load_demos
from causalcore.imitation.bc import BCConfig, train_bc
from causalcore.representation.latents import (
    LatentAtari,
    LatentGraphPolicy,
    _TopDisputed,
    latent_action_information,
    latent_demos,
    latent_states,
)
from causalcore.representation.objects import PongObjects
from causalcore.representation.vae import encode
from causalcore.representation.vae_training import VAEConfig, train_vae
from causalcore.search.disagreement import select_queries

pytestmark = [pytest.mark.usefixtures("one_torch_thread"), pytest.mark.slow]  # Atari games through a VAE: seconds per test

LATENT_DIM = 16  # above EXACT_MAX_VARS: expert query runs Algorithm 2, the linear model with sampling
TINY_VAE = VAEConfig(latent_dim=LATENT_DIM, channels=(8, 16, 16), hidden=32, steps=5, batch_size=16)


@pytest.fixture(scope="module")
def pong(tmp_path_factory, untrained_expert):
    """Frame demonstrations of the untrained expert, a tiny VAE on their confounded view, and f([Z * G, G])."""
    path = write_atari_demos("pong", untrained_expert.act, 80, seed=0, path=tmp_path_factory.mktemp("d") / "d.parquet", max_steps=40)
    frames = load_demos(path)
    vae = train_vae(frames.obs, TINY_VAE, prev_action=frames.prev_action[:, 0], n_actions=6).model
    demos = latent_demos(frames, vae, setting="confounded", n_actions=6)
    model = train_bc(latent_states(demos), demos.action, discrete=True, n_actions=6,
                     config=BCConfig(steps=20, batch_size=16, hidden=16, graphs="uniform"), seed=0).model
    return frames, vae, demos, model


def test_latent_demos_keep_every_row_and_encode_the_drawn_state(pong):
    frames, vae, demos, _ = pong
    assert demos.obs.dtype == np.float32 and demos.obs.shape == (len(frames), LATENT_DIM)
    for name in ("episode", "step", "prev_action", "action", "reward"):
        np.testing.assert_array_equal(getattr(demos, name), getattr(frames, name))
    np.testing.assert_array_equal(demos.obs, encode(vae, frames.obs, prev_action=frames.prev_action[:, 0], n_actions=6))
    original = latent_demos(frames, vae, setting="original", n_actions=6)
    np.testing.assert_array_equal(original.obs, encode(vae, frames.obs))
    assert latent_states(demos) is demos.obs  # the latents alone: the digit is already inside them
    with pytest.raises(ValueError, match="encodes uint8 frame demonstrations"):
        latent_demos(demos, vae, setting="confounded", n_actions=6)
    with pytest.raises(ValueError, match="expected latent demonstrations"):
        latent_states(frames)


def test_the_policy_and_the_vae_must_agree_on_the_latents(pong):
    _, vae, _, model = pong
    other = train_bc(np.zeros((4, 3), np.float32), np.zeros(4, np.int64), discrete=True, n_actions=6,
                     config=BCConfig(steps=1), seed=0).model
    with pytest.raises(ValueError, match="takes 3 numbers in 3 variables, the representation gives 16 in 16"):
        LatentGraphPolicy(vae, other)
    # The object reader's values come in objects: a network over them one by one is refused too.
    reader = PongObjects(6)
    flat = train_bc(np.zeros((4, reader.latent_dim), np.float32), np.zeros(4, np.int64), discrete=True, n_actions=6,
                    config=BCConfig(steps=1), seed=0).model
    with pytest.raises(ValueError, match=f"takes {reader.latent_dim} numbers in {reader.latent_dim} variables, the representation gives "
                                         f"{reader.latent_dim} in 5"):
        LatentGraphPolicy(reader, flat)
    grouped = train_bc(np.zeros((4, reader.latent_dim), np.float32), np.zeros(4, np.int64), discrete=True, n_actions=6,
                       config=BCConfig(steps=1), seed=0, groups=reader.groups).model
    assert LatentGraphPolicy(reader, grouped, np.ones(5)).graph.shape == (5,)
    with pytest.raises(ValueError, match=r"one per episode \[E, 16\]"):
        LatentGraphPolicy(vae, model, np.ones(5))
    with pytest.raises(ValueError, match="vector states"):
        LatentAtari("mountaincar", vae)


def test_the_latent_that_carries_the_previous_action_stands_out():
    rng = np.random.default_rng(0)
    n = 2000
    prev = rng.integers(0, 6, n)
    z = rng.normal(size=(n, 5))
    z[:, 3] = prev + 0.05 * rng.normal(size=n)  # the digit's latent
    table = latent_action_information(z, prev, max_samples=1000)
    assert list(table.dim) == [0, 1, 2, 3, 4] and int(table.mi.idxmax()) == 3
    assert table.accuracy[3] > 0.9 and (table.accuracy.drop(3) < 0.3).all()  # chance is about 1/6
    assert table.mi[3] > 1.5 and (table.mi.drop(3).abs() < 0.1).all()  # ln 6 = 1.79 nats at most
    assert np.isclose(table.chance[0], np.bincount(prev[n // 2 :]).max() / (n - n // 2), atol=0.05)
    with pytest.raises(ValueError, match="need at least 32 samples"):
        latent_action_information(z[:10], prev[:10])


def test_streamed_selection_equals_ranking_all_states():
    """Keeping the m best as they come gives select_queries' answer on all of them, ties to the earlier state."""
    rng = np.random.default_rng(1)
    scores = rng.integers(0, 5, size=60).astype(float)  # many ties
    latents = np.arange(60, dtype=np.float32)[:, None].repeat(2, axis=1)
    frames = np.arange(60, dtype=np.uint8)[:, None, None, None].repeat(3, axis=1)
    kept = _TopDisputed(7)
    for lo in range(0, 60, 4):
        kept.offer(scores[lo : lo + 4], latents[lo : lo + 4], frames[lo : lo + 4])
    found = kept.result()
    order = select_queries(scores, 7)
    np.testing.assert_array_equal(found.latents[:, 0], order)
    np.testing.assert_array_equal(found.expert_frames[:, 0, 0, 0], order)
    assert found.n_visited == 60 and list(found.scores) == list(scores[order])


def test_intervention_study_over_latents_on_a_tiny_budget(pong, untrained_expert, tmp_path):
    from causalcore.data.tables import read_table, write_rows
    from causalcore.studies.curves import budget_to_reach, curves
    from causalcore.studies.interventions import EXACT_MAX_VARS, StudyContext
    from causalcore.studies.methods import (
        dagger_rows,
        dropout_rows,
        expert_query_rows,
        policy_execution_rows,
        true_graph_rows,
    )

    _, vae, demos, model = pong
    assert model.n_vars > EXACT_MAX_VARS, "expert query over latents is Algorithm 2 here"
    ctx = StudyContext(env="pong", seed=0, n_demos=len(demos), n_eval_episodes=1,
                       latents=LatentAtari("pong", vae, max_steps=15))
    assert ctx.truth is None
    pe = policy_execution_rows(ctx, model, budget=2)
    eq = expert_query_rows(ctx, model, untrained_expert.act, [2, 4], n_mix_episodes=2)
    do = dropout_rows(ctx, model)
    assert [r["n_episodes"] for r in pe] == [0, 1, 2] and all(r["n_queries"] == 0 for r in pe)
    assert [r["n_queries"] for r in eq] == [2, 4] and all(r["n_episodes"] == 2 for r in eq)
    assert do[0]["graph"] == "1" * LATENT_DIM
    rows = pe + eq + do
    assert all(len(r["graph"]) == LATENT_DIM and r["graph_hamming"] is None for r in rows), "no true graph over latents"
    assert all(np.isfinite(r["reward"]) for r in rows)
    # Same seed, same rows: the episodes, the graphs and the labels are all seeded.
    assert policy_execution_rows(ctx, model, budget=2) == pe
    # The table keeps the missing distance as null (NaN), and the curves say the true graph is unknown.
    write_rows("interventions", rows, tmp_path / "interventions" / "pong" / "rows.parquet")
    df = read_table("interventions", tmp_path / "interventions", env="pong")
    assert df.graph_hamming.isna().all()
    curve = curves(df, random=-21.0, expert=21.0)
    assert curve.true_graph.isna().all()
    assert budget_to_reach(curve, "policy-execution", -10.0) == 0.0  # by score alone
    with pytest.raises(ValueError, match="true graph over VAE latents is unknown"):
        true_graph_rows(ctx, model)
    with pytest.raises(ValueError, match="DAgger over Atari latents is not implemented"):
        dagger_rows(ctx, latent_states(demos), demos.action, untrained_expert.act, discrete=True, n_actions=6,
                    bc=BCConfig(), max_queries=1, rounds=1)


def test_random_return_on_atari_plays_capped_games():
    from causalcore.studies.random_level import random_return

    value = random_return("pong", 2, seed=0, max_steps=10)
    assert np.isfinite(value) and value == random_return("pong", 2, seed=0, max_steps=10)
    assert isinstance(value, float)
