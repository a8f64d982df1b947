"""The confusing_mdp flow end to end on a tiny grid, its cache, and the `ccil mdp` command's error paths."""

import pyarrow.parquet as pq
import pytest

from causalcore.data.tables import SCHEMAS, read_table
from causalcore.envs import confusing_mdp as cm
from flows.cli import main

TINY = dict(resolution=5, half_range=4.0, trajectory_steps=60, seed=1)


@pytest.fixture(scope="module")
def tiny_run(prefect_harness, tmp_path_factory):
    from flows.mdp import confusing_mdp_flow

    out = tmp_path_factory.mktemp("results")
    return out, confusing_mdp_flow(**TINY, out=str(out))


def test_writes_the_grid_table_and_both_figures(tiny_run):
    out, result = tiny_run
    path = out / "confusing_mdp" / "grid.parquet"
    assert result["grid"] == str(path) and result["rows"] == 25
    assert pq.read_schema(path).remove_metadata() == SCHEMAS["confusing_mdp"]
    df = read_table("confusing_mdp", out / "confusing_mdp")
    assert len(df) == 25 and list(df.columns) == SCHEMAS["confusing_mdp"].names
    assert sorted(df.alpha.unique()) == [-4.0, -2.0, 0.0, 2.0, 4.0] == sorted(df.beta.unique())
    assert df.demo_accuracy.between(0, 1).all() and df.rollout_accuracy.between(0, 1).all()
    # The rows are the exact values of their imitators.
    row = df[(df.alpha == 4.0) & (df.beta == 0.0)].iloc[0]
    assert row.reward == pytest.approx(float(cm.evaluate(cm.ConfusingMDP(), 4.0, 0.0).reward), rel=1e-12)
    for name in ("fig_2_6.png", "fig_2_5.png"):
        assert (out / "figures" / name).stat().st_size > 10_000
    summary = {r["imitator"]: r for r in result["summary"]}
    assert summary["never brake"]["reward"] == pytest.approx(-50.0)
    assert summary["always brake"]["reward"] == pytest.approx(-5.0)


def test_a_run_with_other_parameters_never_leaves_a_stale_grid(tiny_run):
    from flows.mdp import confusing_mdp_flow

    out, _ = tiny_run
    path = out / "confusing_mdp" / "grid.parquet"
    first = read_table("confusing_mdp", out / "confusing_mdp")
    # Another flip probability overwrites the one grid file ...
    confusing_mdp_flow(**{**TINY, "seed": 2}, flip_prob=0.3, out=str(out))
    other = read_table("confusing_mdp", out / "confusing_mdp")
    assert not other.reward.equals(first.reward)
    # ... and going back to the first parameters must not trust the cached path.
    confusing_mdp_flow(**TINY, out=str(out))
    assert read_table("confusing_mdp", out / "confusing_mdp").equals(first)
    # An unchanged file is a cache hit: it is not rewritten.
    before = path.stat().st_mtime_ns
    confusing_mdp_flow(**TINY, out=str(out))
    assert path.stat().st_mtime_ns == before


def test_results_mdp_prints_the_stored_grid(tiny_run, capsys):
    out, _ = tiny_run
    assert main(["results", "mdp", "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "25 imitators" in printed and "worst reward on the grid" in printed


def test_one_imitator_needs_no_flow(capsys):
    assert main(["mdp", "--alpha", "-8", "--beta", "10"]) == 0
    printed = capsys.readouterr().out
    m = cm.evaluate(cm.ConfusingMDP(), -8.0, 10.0)
    assert f"{100 * float(m.demo_accuracy):.4f}%" in printed and f"{float(m.reward):.4f}" in printed


@pytest.mark.parametrize(
    "argv,words",
    [
        (["mdp", "--resolution", "0"], "resolution"),
        (["mdp", "--resolution", "-5"], "resolution"),
        (["mdp", "--range", "-1"], "range"),
        (["mdp", "--flip-prob", "1.5"], "flip probability"),
        (["mdp", "--flip-prob", "0", "--alpha", "1", "--beta", "1"], "flip probability"),
        (["mdp", "--alpha", "1"], "--beta"),
        (["mdp", "--alpha", "1", "--beta", "2", "--resolution", "5"], "--resolution"),
        (["mdp", "--alpha", "inf", "--beta=-inf"], "infinite"),
    ],
)
def test_bad_input_is_one_line_and_exit_2(argv, words, tmp_path, capsys):
    assert main([*argv, "--out", str(tmp_path / "results")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("ccil: error:") and words in err
    assert not (tmp_path / "results").exists()  # nothing half-written


def test_results_mdp_without_a_grid(tmp_path, capsys):
    (tmp_path / "empty").mkdir()
    assert main(["results", "mdp", "--out", str(tmp_path / "empty")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "ccil mdp" in err


def test_publishes_its_table_report_with_embedded_figures_and_progress(tiny_run):
    from prefect.artifacts import Artifact

    out, _ = tiny_run
    report = Artifact.get("confusing-mdp-report")
    assert report.data.count("](data:image/png;base64,") == 2 and "file://" not in report.data
    assert f"Reproduce: `ccil mdp --resolution 5 --range 4 --flip-prob 0.01 --seed 1 --out {out}`" in report.data
    assert Artifact.get("confusing-mdp") is not None and Artifact.get("confusing-mdp-progress").data == 100.0
