"""The intervention flow end to end on a tiny budget: every method writes its rows."""

from pathlib import Path

import pytest

from causalcore.data.paths import experts_dir
from causalcore.data.tables import SCHEMAS, read_table


@pytest.mark.usefixtures("prefect_harness")
def test_tiny_intervention_study(tmp_path):
    from flows.intervention import intervention_flow

    result = intervention_flow(
        env="mountaincar", seeds=1, budget=3, n_demos=200, n_eval_episodes=2, out=str(tmp_path), experts=str(experts_dir())
    )
    df = read_table("interventions", tmp_path / "interventions", env="mountaincar")
    assert list(df.columns) == SCHEMAS["interventions"].names
    assert set(df.method) == {"policy-execution", "expert-query", "dagger", "dropout", "true-graph"}
    assert (df[df.method == "true-graph"].graph == "110").all()
    pe = df[df.method == "policy-execution"].sort_values("n_episodes")
    assert pe.n_episodes.tolist() == [0, 1, 2, 3] and (pe.n_queries == 0).all()
    eq = df[df.method == "expert-query"]
    assert eq.n_queries.max() <= 3 and (eq.graph.str.len() == 3).all()
    assert (df.graph_hamming[df.method != "dagger"] >= 0).all()
    assert df.reward.between(-200, 0).all()
    assert set(result["levels"]) == {"expert", "BC original", "BC confounded", "random"}
    # A refit per distinct final graph of the seed; on the true graph it is BC original, on all ones
    # BC confounded, draw for draw (the references, on the same evaluation episodes).
    refits = read_table("refits", tmp_path / "refits", env="mountaincar")
    finals = {g for m in ("policy-execution", "expert-query", "dropout", "true-graph")
              for g in [df[df.method == m].sort_values(["n_episodes", "n_queries"]).graph.iloc[-1]]}
    assert sorted(refits.graph) == sorted(finals)
    references = read_table("diagnosis", tmp_path / "references", env="mountaincar").set_index("setting").reward
    assert refits.set_index("graph").reward["111"] == references["confounded"]
    assert refits.set_index("graph").reward["110"] == references["original"]
    refit = result["refit"].set_index("method")
    assert refit.loc["true-graph", "refit_mean"] == refits.set_index("graph").reward["110"]
    assert all(p.endswith(".png") for p in result["figures"])


@pytest.mark.usefixtures("prefect_harness")
def test_a_search_over_named_suspects(tmp_path):
    from causalcore.studies.comparison import stored_comparison
    from causalcore.studies.stored import stored_interventions
    from flows.intervention import intervention_flow

    common = dict(env="mountaincar", seeds=1, budget=3, n_demos=200, n_eval_episodes=2, out=str(tmp_path), experts=str(experts_dir()),
                  methods=["policy-execution", "expert-query", "dropout"])
    result = intervention_flow(**common, suspects="previous-action")
    assert sorted(Path(f).name for f in result["figures"]) == ["interventions_mountaincar_n_episodes_uniform_suspects2.png",
                                                              "interventions_mountaincar_n_queries_uniform_suspects2.png"]
    rows = read_table("interventions", tmp_path / "interventions", env="mountaincar", extra={"suspects": ""})
    assert (rows.suspects == "2").all()  # the previous action, MountainCar's third variable
    assert set(rows.graph) <= {"110", "111"}  # every answer keeps position and velocity
    assert rows[rows.method == "policy-execution"].n_episodes.tolist() == [0, 1, 2, 3]
    # The network trained on the two candidates alone: its file is not the full search's.
    assert [p.name for p in (tmp_path / "models" / "mountaincar").glob("graph-policy-*.pt")] and len(list((tmp_path / "models").rglob("*.pt"))) == 1
    intervention_flow(**common)  # every graph: rows of their own, never pooled with the suspects'
    stored = stored_interventions(tmp_path, "mountaincar")
    assert sorted(stored.groupby("suspects").size().index) == ["", "2"]
    assert len(stored[stored.suspects == ""]) == len(rows)
    assert len(list((tmp_path / "models").rglob("graph-policy-*.pt"))) == 2
    # the comparison shows what `ccil intervene --env mountaincar` searches by default: every graph
    table = stored_comparison("mountaincar", tmp_path).set_index("method")
    full = stored[(stored.suspects == "") & (stored.method == "dropout")]
    assert table.loc["dropout", "n_seeds"] == 1 and table.loc["dropout", "reward_mean"] == full.reward.iloc[0]


@pytest.mark.usefixtures("prefect_harness")
def test_expert_query_answering_by_main_effects_is_a_study_of_its_own(tmp_path):
    from causalcore.studies.comparison import stored_comparison
    from causalcore.studies.stored import stored_interventions
    from flows.intervention import intervention_flow

    common = dict(env="mountaincar", seeds=1, budget=3, n_demos=200, n_eval_episodes=2, out=str(tmp_path), experts=str(experts_dir()),
                  methods=["expert-query", "dropout"])
    result = intervention_flow(**common, query_answer="main-effects")
    assert sorted(Path(f).name for f in result["figures"]) == ["interventions_mountaincar_n_queries_uniform_main-effects.png"]
    intervention_flow(**common)  # the thesis's argmin: rows of their own
    stored = stored_interventions(tmp_path, "mountaincar")
    assert stored.groupby("query_answer").method.apply(sorted).to_dict() == {
        "argmin": ["dropout", "expert-query"], "main-effects": ["dropout", "expert-query"]}
    # ``ccil compare`` shows the default search: the argmin's rows.
    table = stored_comparison("mountaincar", tmp_path).set_index("method")
    argmin = stored[(stored.query_answer == "argmin") & (stored.method == "expert-query")].sort_values("n_queries")
    assert table.loc["expert query (unif)", "reward_mean"] == argmin.reward.iloc[-1]


@pytest.mark.usefixtures("prefect_harness")
def test_policy_execution_acting_with_a_refit_per_candidate(tmp_path):
    # --method policy-execution-refits over MountainCar's previous action: a BC refitted on both candidates (110, 111)
    # before the search; the rows are this method's, and each answer's reward is its refit's own, on the same
    # evaluation episodes, draw for draw (the refit task scored it there).
    from flows.intervention import intervention_flow

    common = dict(env="mountaincar", seeds=1, budget=3, n_demos=200, n_eval_episodes=2, out=str(tmp_path), experts=str(experts_dir()),
                  suspects="previous-action")
    result = intervention_flow(**common, methods=["policy-execution-refits", "dropout"])
    rows = read_table("interventions", tmp_path / "interventions", env="mountaincar", extra={"suspects": ""})
    assert set(rows.method) == {"policy-execution-refits", "dropout"}
    searched = rows[rows.method == "policy-execution-refits"].sort_values("n_episodes")
    assert searched.n_episodes.tolist() == [0, 1, 2, 3] and (searched.n_queries == 0).all()
    refits = read_table("refits", tmp_path / "refits", env="mountaincar")
    assert sorted(refits.graph) == ["110", "111"]  # every candidate's, the final answers' among them
    assert sorted(p.suffix for p in (tmp_path / "refits" / "mountaincar").iterdir()) == [".parquet", ".parquet", ".pt", ".pt"]
    by_graph = refits.set_index("graph").reward
    for r in searched.itertuples():
        assert r.reward == by_graph[r.graph]
    # On the all-ones graph the refit is BC confounded; the shared network (dropout) acts otherwise.
    references = read_table("diagnosis", tmp_path / "references", env="mountaincar").set_index("setting").reward
    assert by_graph["111"] == references["confounded"]
    # The shared-against-refit summary has no shared network to show for it; dropout's refit is the all-ones one.
    assert list(result["refit"].method) == ["dropout"] and result["refit"].refit_mean.iloc[0] == by_graph["111"]
    assert "policy-execution-refits" in result["reach"]
    # Policy execution with the shared network beside it: the refits are cache hits, not trained again.
    written = {p: p.stat().st_mtime_ns for p in (tmp_path / "refits").rglob("*")}
    intervention_flow(**common, methods=["policy-execution", "policy-execution-refits"])
    assert {p: p.stat().st_mtime_ns for p in (tmp_path / "refits").rglob("*")} == written


def test_named_suspects_are_checked_before_any_flow_starts(one_line_error, tmp_path):
    base = ["intervene", "--seeds", "1", "--out", str(tmp_path)]
    one_line_error([*base, "--env", "mountaincar", "--suspect", "3"], "must lie in 0..2")
    one_line_error([*base, "--env", "mountaincar", "--suspect", "previous-action", "--prior", "disc"], "uniform prior")
    one_line_error([*base, "--env", "pong", "--suspect", "previous-action"], "VAE latents")
    # Answer rules that score every candidate: not over Atari's 30 latents (Algorithm 2), nor under a learned prior.
    one_line_error([*base, "--env", "pong", "--query-answer", "main-effects"], "Algorithm 2, which answers with its mode")
    one_line_error([*base, "--env", "mountaincar", "--query-answer", "densest", "--prior", "disc"], "is for the uniform prior")
    # A BC refitted per candidate and seed: named suspects, few of them, vector states.
    refits = [*base, "--method", "policy-execution-refits"]
    one_line_error([*refits, "--env", "mountaincar", "--suspect", "all"], "name the suspects (--suspect previous-action")
    one_line_error([*refits, "--env", "hopper", "--suspect", "0,1,2,3,4"], "at most 16: 5 suspects give 32")
    one_line_error([*refits, "--env", "pong"], "policy-execution-refits cannot run over Atari latents")
    assert not any(tmp_path.iterdir())
