"""The intervention study on Pong over its score and digit as regions of the frames: end to end on a tiny budget."""

import numpy as np
import pandas as pd
import pytest
import torch

from causalcore.data.atari_demos import load_view
from causalcore.data.demonstrations import load_demos
from causalcore.data.paths import experts_dir
from causalcore.data.tables import read_parquet
from causalcore.imitation.region_cnn import RegionGraphCNN
from causalcore.imitation.serialize import load_policy
from causalcore.representation.regions import REGIONS, PongRegions, pong_regions
from causalcore.representation.vae_serialize import load_vae
from causalcore.studies import defaults

pytestmark = pytest.mark.slow  # Pong emulators and the expert: minutes


@pytest.mark.usefixtures("prefect_harness")
def test_a_tiny_pong_study_over_its_regions(tmp_path, tiny_pong_study):
    from causalcore.studies.comparison import stored_comparison
    from flows.compare import comparison_name
    from flows.intervention import intervention_flow

    tiny_pong_study(budget=defaults.StudyBudget(episodes=2, query_counts=(2,), mix_episodes=1, max_steps=30), region_bc=dict(epochs=2))
    methods = ["dropout", "policy-execution", "expert-query", "true-graph"]  # the true graph is known over a reader
    result = intervention_flow(env="pong", methods=methods, seeds=1, n_eval_episodes=1, out=str(tmp_path), experts=str(experts_dir()),
                               representation="regions")
    assert isinstance(load_vae(result["vae"]["vae_path"]), PongRegions)
    assert result["vae"]["view"] == "32max" and result["vae"]["objects"] == list(REGIONS) and "probes" not in result["vae"]

    # The network every method starts from: the region network, trained on the first 60 samples of the seed's pool in
    # the 32x32 max-pooled view (2 passes of 16: 8 steps), its masks Pong's score band and digit patch.
    policy = load_policy(next((tmp_path / "models" / "pong").glob("region-policy-*.pt")))
    assert isinstance(policy, RegionGraphCNN) and torch.equal(policy.regions.bool(), torch.from_numpy(pong_regions(6)))
    train = next((tmp_path / "demos" / "pong").rglob("train-*-view32max.parquet"))
    assert len(load_demos(train)) == 60 and load_view(train, 32, "max").shape == (60, 2, 32, 32)

    # Its levels: the CNN imitator on the same max-pooled frames, both settings; no CNN on the area frames at all.
    refs = pd.concat([read_parquet(p).to_pandas() for p in (tmp_path / "latent_references" / "pong").glob("*.parquet")])
    assert sorted(refs.setting) == ["confounded", "original"] and set(refs.imitator_view) == {"32max"}
    assert not (tmp_path / "references").exists()
    assert result["levels"]["BC original"] == refs[refs.setting == "original"].reward.iloc[0]
    assert not any(k.startswith("CNN ") for k in result["levels"])

    rows = pd.concat([read_parquet(p).to_pandas() for p in (tmp_path / "interventions" / "pong").glob("*.parquet")], ignore_index=True)
    assert set(rows.method) == set(methods) and set(rows.representation) == {"pong-regions of 32x32 max frames"}
    assert np.isfinite(rows.reward).all() and set(rows.suspects) == {""}
    # Two bits, the true graph keeps the score and drops the digit: each answer's distance to it is counted.
    for graph, distance in zip(rows.graph, rows.graph_hamming, strict=True):
        assert len(graph) == 2 and distance == (graph[0] != "1") + (graph[1] != "0")
    assert all("_regions" in f for f in result["figures"] if "interventions_pong" in f)

    # The study's own comparison: its methods found, its BC lines the max-pooled CNN's; the default study sees none of it.
    table = stored_comparison("pong", tmp_path, representation="regions").set_index("method")
    assert table.loc["BC original", "reward_mean"] == result["levels"]["BC original"]
    assert (table.loc[["dropout", "policy execution (unif)", "expert query (unif)", "true graph (target)"], "status"] == "ok").all()
    assert table.loc["true graph (target)", "reward_mean"] == rows[rows.method == "true-graph"].reward.iloc[0]
    assert table.loc["dropout", "reward_mean"] == rows[rows.method == "dropout"].reward.iloc[0]
    assert (stored_comparison("pong", tmp_path).set_index("method").loc[["dropout", "policy execution (unif)"], "status"] == "missing").all()
    assert comparison_name("pong", None, "regions") == "pong_regions"

    # The results document: the study under its own heading, its levels the max-pooled CNN's, its command the one that ran.
    from flows.cli import main

    assert main(["results", "markdown", "--out", str(tmp_path), "--to", str(tmp_path / "RESULTS.md")]) == 0
    doc = (tmp_path / "RESULTS.md").read_text()
    assert "samples, over pong-regions of 32x32 max frames" in doc
    assert f"Reference levels on these pools: expert {result['levels']['expert']:.1f}, BC original {result['levels']['BC original']:.1f}" in doc
    command = next(line for line in doc.splitlines() if line.startswith("ccil intervene --env pong") and "--representation regions" in line)
    assert "--eval-episodes 1 " in command and "--n-demos 60 " in command and "--latent-dim" not in command
    assert "#### Every method in one table, searched over every graph, over Pong's score and digit as regions of the frames" in doc
    assert any(line.startswith("ccil compare --env pong") and "--representation regions" in line for line in doc.splitlines())

    # The same study on the first 60 samples of 90-sample draws (--pool-size): one draw per seed, in the max-pooled view
    # (nothing drawn without it), every file and level its own, the first study's tables untouched.
    first = stored_comparison("pong", tmp_path, representation="regions").set_index("method")
    pooled = intervention_flow(env="pong", methods=["dropout", "true-graph"], seeds=1, n_eval_episodes=1, out=str(tmp_path),
                               experts=str(experts_dir()), representation="regions", pool_size=90)
    drawn = sorted(p.name for p in (tmp_path / "demos" / "pong").rglob("train-*n90*.parquet"))
    assert len(drawn) == 1 and drawn[0].endswith("-view32max.parquet")
    assert len(load_demos(next((tmp_path / "demos" / "pong").rglob(drawn[0])))) == 90
    assert len(list((tmp_path / "models" / "pong").glob("region-policy-n60-pool90-seed0-*.pt"))) == 1
    pool_refs = pd.concat([read_parquet(p).to_pandas() for p in (tmp_path / "latent_references_pool90" / "pong").glob("*.parquet")])
    assert sorted(pool_refs.setting) == ["confounded", "original"] and set(pool_refs.n_demos) == {60}
    assert pooled["levels"]["BC original"] == pool_refs[pool_refs.setting == "original"].reward.iloc[0]
    pool_rows = pd.concat([read_parquet(p).to_pandas() for p in (tmp_path / "interventions" / "pong").glob("*-n60-pool90-*.parquet")])
    assert set(pool_rows.method) == {"dropout", "true-graph"} and set(pool_rows.pool_size) == {90} and set(pool_rows.n_demos) == {60}
    assert set(rows.pool_size) == {0}
    table = stored_comparison("pong", tmp_path, representation="regions", pool_size=90).set_index("method")
    assert table.loc["dropout", "reward_mean"] == pool_rows[pool_rows.method == "dropout"].reward.iloc[0]
    assert table.loc["BC original", "reward_mean"] == pooled["levels"]["BC original"]
    assert table.loc["policy execution (unif)", "status"] == "missing"  # this study ran none
    again = stored_comparison("pong", tmp_path, representation="regions").set_index("method")
    assert again[["reward_mean", "status"]].equals(first[["reward_mean", "status"]])
    assert comparison_name("pong", None, "regions", 90) == "pong_regions_pool90"

    assert main(["results", "markdown", "--out", str(tmp_path), "--to", str(tmp_path / "RESULTS.md")]) == 0
    doc = (tmp_path / "RESULTS.md").read_text()
    assert "#### greedy demonstrations, 60 samples (the first of each seed's 90-sample draw), over pong-regions of 32x32 max frames" in doc
    assert f"BC original {pooled['levels']['BC original']:.1f}" in doc
    assert any(line.startswith("ccil intervene --env pong") and "--pool-size 90" in line and "--n-demos 60 " in line for line in doc.splitlines())
    assert any(line.startswith("ccil compare --env pong") and "--pool-size 90" in line for line in doc.splitlines())
