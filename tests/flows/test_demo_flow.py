"""The demo flow on a tiny budget: one run, the diagnosis and the intervention study as its subflows."""

import pytest

from causalcore.data.paths import experts_dir
from causalcore.data.tables import read_table


@pytest.mark.usefixtures("prefect_harness")
def test_tiny_demo_runs_both_studies(tmp_path):
    from flows.demo import demo_flow

    result = demo_flow(
        out=str(tmp_path),
        experts=str(experts_dir()),
        diagnosis=dict(sizes=[40], seeds=1, n_eval_episodes=2),
        intervention=dict(methods=["dropout", "policy-execution"], seeds=1, budget=2, n_demos=200, n_eval_episodes=2),
    )
    diagnosis = read_table("diagnosis", tmp_path / "diagnosis", env="mountaincar")
    assert sorted(diagnosis.setting) == ["confounded", "original"] and (diagnosis.n_demos == 40).all()
    interventions = read_table("interventions", tmp_path / "interventions", env="mountaincar")
    assert set(interventions.method) == {"dropout", "policy-execution"}
    assert interventions[interventions.method == "policy-execution"].n_episodes.max() == 2
    assert set(result) == {"diagnosis", "intervention"}
    assert set(result["intervention"]["levels"]) == {"expert", "BC original", "BC confounded", "random"}
