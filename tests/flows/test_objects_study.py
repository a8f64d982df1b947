"""The intervention study on Pong over the object reader's variables: end to end on a tiny budget."""


import numpy as np
import pandas as pd
import pytest
import torch

from causalcore.data.atari_demos import load_view
from causalcore.data.demonstrations import load_demos
from causalcore.data.paths import experts_dir
from causalcore.data.tables import read_parquet
from causalcore.imitation.serialize import load_policy
from causalcore.representation.objects import OBJECTS, PongObjects, object_groups
from causalcore.representation.vae import encode
from causalcore.representation.vae_serialize import load_vae
from causalcore.search.graphs import from_bits
from causalcore.studies import defaults

pytestmark = pytest.mark.slow  # Pong emulators and the expert: minutes


@pytest.mark.usefixtures("prefect_harness")
def test_a_tiny_pong_study_over_its_objects(tmp_path, tiny_pong_study):
    from flows.intervention import intervention_flow

    tiny_pong_study(budget=defaults.StudyBudget(episodes=2, query_counts=(2,), mix_episodes=1, max_steps=30))
    methods = ["dropout", "policy-execution", "expert-query"]
    result = intervention_flow(env="pong", methods=methods, seeds=1, n_eval_episodes=1, out=str(tmp_path), experts=str(experts_dir()),
                               representation="objects", suspects="score,digit")  # fmt: skip
    reader = load_vae(result["vae"]["vae_path"])
    assert isinstance(reader, PongObjects) and result["vae"]["view"] == "32max" and result["vae"]["objects"] == list(OBJECTS)

    # The policy's demonstrations are the reader's values of the 32x32 max-pooled view, the digit drawn,
    # and its network masks them object by object.
    train = next((tmp_path / "demos" / "pong").rglob("train-*-view32max.parquet"))
    latents = load_demos(next((tmp_path / "latents" / "pong").glob("train-n*.parquet")))
    pool = load_demos(train)
    expected = encode(reader, load_view(train, 32, "max"), prev_action=pool.prev_action[:, 0], n_actions=6)
    np.testing.assert_array_equal(latents.obs, expected)
    policy = load_policy(next((tmp_path / "models" / "pong").glob("latent-graph-policy-*.pt")))
    assert policy.groups == object_groups() and policy.n_vars == len(OBJECTS)

    # The levels over the objects: BC on them in both settings (the original setting's digit is never drawn).
    refs = pd.concat([read_parquet(p).to_pandas() for p in (tmp_path / "latent_references" / "pong").glob("*.parquet")])
    assert sorted(refs.setting) == ["confounded", "original"] and set(refs.imitator_view) == {"pong-objects"}
    assert result["levels"]["BC original"] == refs[refs.setting == "original"].reward.iloc[0]
    assert {"CNN BC original (frames)", "CNN BC confounded (frames)"} <= set(result["levels"])
    # BC, not the graph-conditional network: trained on the all-ones graph alone, where the network trains on the suspects' subsets.
    bc = load_policy(next((tmp_path / "latent_references" / "pong").glob("confounded-*.pt")))
    assert any(not torch.equal(a, b) for a, b in zip(bc.state_dict().values(), policy.state_dict().values(), strict=True))
    original = load_demos(next((tmp_path / "latents" / "pong").glob("train-original-*.parquet")))
    assert (original.obs[:, -1] == 0).all() and (latents.obs[:, -1] > 0).all()

    probes = read_parquet(next((tmp_path / "probes" / "pong").glob("*.parquet"))).to_pandas()
    assert set(probes.resolution) == {"32x32 max"} and set(probes.representation) == {"pong-objects"}
    rows = pd_rows(tmp_path)
    assert set(rows.method) == set(methods)
    assert set(rows.representation) == {"pong-objects of 32x32 max frames"}
    assert np.isfinite(rows.reward).all()
    # Over objects the true graph is known (every object but the digit): each answer's distance to it is counted.
    truth = np.array([1, 1, 1, 1, 0])
    for graph, distance in zip(rows.graph, rows.graph_hamming, strict=True):
        assert len(graph) == len(OBJECTS) and distance == int(np.abs(from_bits(graph) - truth).sum())
        assert graph.startswith("111")  # the suspects are the score and the digit: the ball and the paddles stay causes
    assert set(rows.suspects) == {"3,4"}

    # The study's own comparison: its methods found, its BC lines the BC over the objects; the default study has none.
    from causalcore.studies.comparison import stored_comparison

    table = stored_comparison("pong", tmp_path, suspects="score,digit", representation="objects").set_index("method")
    assert table.loc["BC original", "reward_mean"] == result["levels"]["BC original"]
    assert table.loc["BC confounded", "reward_mean"] == result["levels"]["BC confounded"]
    assert (table.loc[["dropout", "policy execution (unif)", "expert query (unif)"], "status"] == "ok").all()
    assert table.loc["dropout", "reward_mean"] == rows[rows.method == "dropout"].reward.iloc[0]
    assert (stored_comparison("pong", tmp_path).set_index("method").loc[["dropout", "policy execution (unif)"], "status"] == "missing").all()


def pd_rows(root):
    return pd.concat([read_parquet(p).to_pandas() for p in (root / "interventions" / "pong").glob("*.parquet")], ignore_index=True)
