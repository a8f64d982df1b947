"""disc-intervention through the flow on a tiny budget: q(G) is fitted, saved and used by the methods."""

import numpy as np
import pytest

from causalcore.data.paths import experts_dir
from causalcore.data.tables import read_table
from causalcore.search.discovery_serialize import load_discovery
from causalcore.search.graphs import all_graphs, from_bits, to_bits


@pytest.mark.usefixtures("prefect_harness")
def test_tiny_disc_intervention_study(tmp_path):
    from flows.intervention import intervention_flow

    out = intervention_flow(
        env="mountaincar", methods=["policy-execution", "expert-query"], seeds=1, budget=3, n_demos=200, prior="disc",
        n_eval_episodes=2, out=str(tmp_path), experts=str(experts_dir()), discovery=dict(steps=50, warmup_steps=50, hidden=16),
    )
    df = read_table("interventions", tmp_path / "interventions", env="mountaincar")
    assert set(df.prior) == {"disc"} and set(df.method) == {"policy-execution", "expert-query"}
    assert sorted(df[df.method == "policy-execution"].n_episodes) == [0, 1, 2, 3]
    labels = read_table("interventions", tmp_path / "interventions", extra=("discovery",)).discovery
    assert set(labels) == {"categorical-w100-l0.5"}  # which q(G): MountainCar's default weight and sparsity
    (fitted,) = (tmp_path / "models" / "mountaincar").glob("*-discovery.pt")
    result = load_discovery(fitted)
    assert result.config.variant == "categorical" and result.config.steps == 50
    # the discovery row: q(G)'s mass on the true graph "110" and on graphs without the nuisance, as stored
    (row,) = read_table("discovery", tmp_path / "discovery").itertuples()
    truth = float(np.exp(result.distribution.log_prob(from_bits("110")[None]))[0])
    assert row.p_true_graph == pytest.approx(truth) and row.uniform_nuisance_free == 0.5 and row.demonstrator == "greedy"
    assert row.mode == to_bits(result.distribution.mode())
    assert len(out["discovery"]) == 3 and out["discovery"][0].startswith(f"q(G) on the true graph: {truth:.3f}")
    probs = read_table("discovery", tmp_path / "discovery", extra=("graph_probs",)).graph_probs[0]
    np.testing.assert_allclose(probs, np.exp(result.distribution.log_prob(all_graphs(3))))  # every graph's q, in order
    assert (tmp_path / "figures" / "discovery_mountaincar_n200.png").stat().st_size > 0
    # Another q(G) on the same seed writes its own rows beside the first run's: nothing is overwritten.
    intervention_flow(
        env="mountaincar", methods=["policy-execution"], seeds=1, budget=3, n_demos=200, prior="disc", n_eval_episodes=2,
        out=str(tmp_path), experts=str(experts_dir()), discovery=dict(steps=50, warmup_steps=50, hidden=16, likelihood_weight=5.0),
    )
    both = read_table("interventions", tmp_path / "interventions", extra=("discovery",))
    runs = both[both.method == "policy-execution"].groupby("discovery").size()
    assert runs.to_dict() == {"categorical-w100-l0.5": 4, "categorical-w5-l0.5": 4}
    with pytest.raises(ValueError, match="unknown prior"):
        intervention_flow(env="mountaincar", prior="bogus", out=str(tmp_path), experts=str(experts_dir()))


def test_likelihood_weight_needs_the_disc_prior(tmp_path, capsys):
    from flows.cli import main

    assert main(["intervene", "--likelihood-weight", "5", "--out", str(tmp_path / "r")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "needs --prior disc" in err, err
    assert main(["intervene", "--prior", "disc", "--likelihood-weight", "-1", "--out", str(tmp_path / "r")]) == 2
    assert "must be positive and finite" in capsys.readouterr().err
    assert main(["intervene", "--discovery-variant", "independent", "--out", str(tmp_path / "r")]) == 2
    assert "needs --prior disc" in capsys.readouterr().err
    assert not (tmp_path / "r").exists()
