"""`ccil compare` on a results root filled by the real flows, briefly: rows, costs and missing runs."""

import pyarrow.parquet as pq
import pytest

from causalcore.data.paths import experts_dir
from causalcore.data.tables import read_table
from causalcore.studies.comparison import METHODS
from flows.cli import main

TINY_GAIL = dict(n_envs=2, n_steps=64, batch_size=64, n_epochs=1, disc_updates=2, disc_batch_size=64)


pytestmark = pytest.mark.usefixtures("one_torch_thread")


@pytest.fixture(scope="module")
def study_root(tmp_path_factory, prefect_harness):
    from flows.intervention import intervention_flow

    root = tmp_path_factory.mktemp("results")
    intervention_flow(
        env="mountaincar", methods=["policy-execution", "dropout", "gail"], seeds=1, budget=3, n_demos=200,
        n_eval_episodes=2, out=str(root), experts=str(experts_dir()), gail_steps=512, gail=TINY_GAIL,
    )
    return root


def test_gail_rows_in_the_interventions_table(study_root):
    df = read_table("interventions", study_root / "interventions", extra=("n_steps",), env="mountaincar")
    gail = df[df.method.str.startswith("gail")]
    assert set(gail.method) == {"gail-original", "gail-confounded"}
    for _, part in gail.groupby("method"):
        part = part.sort_values("n_steps")
        assert part.n_steps.tolist() == [0, 128, 256, 384, 512]  # 5 checkpoints, in whole 128-step rollouts
        assert part.n_episodes.tolist() == [0, 0, 0, 0, 2]  # two environments, 200-step episodes
        assert (part.n_queries == 0).all() and (part.graph == "").all() and (part.graph_hamming == -1).all()
    assert df[~df.method.str.startswith("gail")].n_steps.isna().all()


@pytest.mark.usefixtures("prefect_harness")
def test_compare_writes_every_method_and_shows_missing_runs(study_root, capsys):
    assert main(["compare", "--env", "mountaincar", "--out", str(study_root)]) == 0
    printed = capsys.readouterr().out
    table = pq.read_table(study_root / "comparison" / "mountaincar.parquet").to_pandas().set_index("method")
    assert list(table.index) == [m.label for m in METHODS]
    ran = ["expert", "BC original", "BC confounded", "dropout", "GAIL original", "GAIL confounded", "policy execution (unif)"]
    assert (table.loc[ran, "status"] == "ok").all() and table.loc[ran, "reward_mean"].between(-200, 0).all()
    not_run = ["DAgger", "true graph (target)", "policy execution (disc)", "expert query (unif)", "expert query (disc)"]
    assert (table.loc[not_run, "status"] == "missing").all() and table.loc[not_run, "reward_mean"].isna().all()
    assert table.loc["policy execution (unif)", "n_episodes"] == 3 and len(table.loc["policy execution (unif)", "graph"]) == 3
    assert table.loc["GAIL confounded", "n_steps"] == 512 and table.loc["GAIL confounded", "n_queries"] == 0
    markdown = (study_root / "comparison" / "mountaincar.md").read_text()
    assert "| expert query (unif) | 0 | missing |" in markdown and markdown.strip() in printed


@pytest.mark.usefixtures("prefect_harness")
def test_each_study_has_its_own_comparison(study_root, capsys):
    """A second study on the same pools, dropout searched over the previous action alone: `ccil compare --suspect`
    writes its table beside the default one, and neither takes the other's rows."""
    from flows.intervention import intervention_flow

    intervention_flow(env="mountaincar", methods=["dropout"], seeds=1, budget=3, n_demos=200, n_eval_episodes=2, out=str(study_root),
                      experts=str(experts_dir()), suspects="previous-action")  # fmt: skip
    rows = read_table("interventions", study_root / "interventions", extra={"suspects": ""}, env="mountaincar")
    dropout = rows[rows.method == "dropout"].set_index("suspects").reward
    assert main(["compare", "--env", "mountaincar", "--suspect", "previous-action", "--out", str(study_root)]) == 0
    assert "comparison/mountaincar_suspects2.md" in capsys.readouterr().out
    own = pq.read_table(study_root / "comparison" / "mountaincar_suspects2.parquet").to_pandas().set_index("method")
    assert own.loc["dropout", "reward_mean"] == dropout["2"] and own.loc["policy execution (unif)", "status"] == "missing"
    assert main(["compare", "--env", "mountaincar", "--out", str(study_root)]) == 0
    default = pq.read_table(study_root / "comparison" / "mountaincar.parquet").to_pandas().set_index("method")
    assert default.loc["dropout", "reward_mean"] == dropout[""] and default.loc["policy execution (unif)", "status"] == "ok"
    assert default.loc["BC original", "reward_mean"] == own.loc["BC original", "reward_mean"]  # the same pools' references


@pytest.mark.parametrize(
    "argv, match",
    [
        (["compare", "--env", "mountaincar", "--representation", "objects"], "--representation applies to Atari games"),
        (["compare", "--env", "hopper", "--pool-size", "8000"], "--pool-size applies to Atari games"),
        (["compare", "--env", "mountaincar", "--suspect", "7"], "7"),
        (["compare", "--env", "pong", "--suspect", "digit"], "hold no named suspect"),
    ],
)
def test_compare_refuses_a_study_that_cannot_be(one_line_error, tmp_path, argv, match):
    tmp_path.joinpath("r").mkdir()
    one_line_error(argv + ["--out", str(tmp_path / "r")], match)


def test_compare_refuses_a_missing_root(tmp_path, capsys):
    assert main(["compare", "--env", "mountaincar", "--out", str(tmp_path / "none")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "does not exist" in err


@pytest.mark.parametrize(
    "argv, match",
    [
        (["intervene", "--method", "dagger", "--gail-steps", "100"], "--gail-steps needs gail"),
        (["intervene", "--method", "gail", "--budget", "100", "--gail-steps", "100"], "give the step budget once"),
        (["intervene", "--method", "gale"], "unknown method 'gale'"),
    ],
)
def test_gail_usage_errors(argv, match, tmp_path, capsys):
    assert main(argv + ["--out", str(tmp_path / "r")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and match in err, err
    assert not (tmp_path / "r").exists()


def test_all_leaves_gail_out():
    from flows.cli.intervene import parse_methods

    assert "gail" not in parse_methods("all") and parse_methods("gail,dropout") == ["gail", "dropout"]


def test_all_adds_the_refit_search_where_the_suspects_are_few():
    from flows.cli.intervene import parse_methods
    from flows.intervention_checks import refit_candidates_fit

    assert "policy-execution-refits" in parse_methods("all", refits_fit=True)
    assert "policy-execution-refits" not in parse_methods("all") and "policy-execution-refits" not in parse_methods("all", image=True, refits_fit=True)
    assert refit_candidates_fit("hopper", None) and refit_candidates_fit("mountaincar", "previous-action")
    assert not refit_candidates_fit("hopper", "all") and not refit_candidates_fit("mountaincar", None)
    assert not refit_candidates_fit("hopper", "0,1,2,3,4")  # 32 candidates, over MAX_REFIT_CANDIDATES
    assert not refit_candidates_fit("hopper", "no-such-suspect")  # check_suspects then names the fault
