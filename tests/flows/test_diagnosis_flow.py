"""The diagnosis flow end to end on a tiny budget, and its cache across runs."""

import pandas as pd
import pytest

from causalcore.data.paths import experts_dir
from causalcore.data.tables import SCHEMAS, read_table

TINY = dict(env="mountaincar", sizes=[40, 80], seeds=2, start="standard", n_eval_episodes=2, n_test=200, bc={"steps": 30})


@pytest.fixture(scope="module")
def tiny_run(prefect_harness, tmp_path_factory):
    from flows.diagnosis import diagnosis_flow

    out = tmp_path_factory.mktemp("results")
    first = diagnosis_flow(**TINY, out=str(out), experts=str(experts_dir()))
    return out, first


def test_writes_one_row_per_setting_size_and_seed(tiny_run):
    out, result = tiny_run
    df = read_table("diagnosis", out / "diagnosis", env="mountaincar")
    assert len(df) == 2 * 2 * 2 == result["rows"]
    assert set(df.setting) == {"original", "confounded"} and sorted(df.n_demos.unique()) == [40, 80]
    assert list(df.columns) == SCHEMAS["diagnosis"].names
    # MountainCar returns lie in [-200, 0] (-1 per step, 200-step limit).
    assert df.reward.between(-200, 0).all() and df.expert_reward.between(-200, 0).all()
    assert (out / "figures" / "fig_3_3_mountaincar.png").stat().st_size > 10_000
    # The expert's normalized score: a random policy scores -200 on MountainCar (it never reaches the flag).
    score = result["expert_score"]
    assert score.random == -200.0 and score.expert == df.expert_reward.iloc[0] and score.reference == -110.0
    assert score.normalized == (score.expert + 200) / 90 and score.warning() is None


def test_second_run_comes_from_the_cache(tiny_run):
    from flows.diagnosis import diagnosis_flow

    out, first = tiny_run
    before = read_table("diagnosis", out / "diagnosis", env="mountaincar")
    files = {p: p.stat().st_mtime_ns for p in (out / "diagnosis").rglob("*.parquet")}
    state = diagnosis_flow(**TINY, out=str(out), experts=str(experts_dir()), return_state=True)
    assert state.is_completed()
    # Nothing retrained: every row file is untouched, and the flow reports the same summary.
    assert {p: p.stat().st_mtime_ns for p in (out / "diagnosis").rglob("*.parquet")} == files
    again = state.result()
    assert again["rows"] == first["rows"] == len(before) == 8
    pd.testing.assert_frame_equal(again["summary"], first["summary"])


def test_a_sweep_restored_on_a_new_machine_resumes_from_its_rows(tiny_run, tmp_path):
    """Rows archived, put back on a fresh root (no cache, no imitators, no demonstrations) with one cell missing and
    one written by other code: ``reuse_rows`` reads the rest back and computes those two again, to the same numbers."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    from flows.cli import main
    from flows.diagnosis import diagnosis_flow

    out, first = tiny_run
    assert main(["results", "archive", "--out", str(out), "--to", str(tmp_path / "rows")]) == 0
    fresh = tmp_path / "fresh"
    assert main(["results", "restore", "--from", str(tmp_path / "rows"), "--out", str(fresh)]) == 0
    rows = sorted((fresh / "diagnosis" / "mountaincar").glob("*.parquet"))
    assert len(rows) == 8 and not list(fresh.rglob("*.pt"))
    missing = next(p for p in rows if p.name.startswith("original-n80-seed0-"))
    missing.unlink()
    older = next(p for p in rows if p.name.startswith("confounded-n40-seed0-"))
    table = pq.read_table(older)
    pq.write_table(table.set_column(table.schema.get_field_index("code_key"), "code_key", pa.array(["other code"])), older)
    kept = {p: p.read_bytes() for p in rows if p not in (missing, older)}

    again = diagnosis_flow(**TINY, out=str(fresh), experts=str(experts_dir()), reuse_rows=True)
    assert {p: p.read_bytes() for p in kept} == kept, "a reusable row was computed again"
    assert sorted(p.name.split("-seed")[0] for p in fresh.rglob("*.pt")) == ["confounded-n40", "original-n80"]
    assert not list((fresh / "demos").rglob("train-seed1-*")), "seed 1's pool was drawn, though none of its cells ran"
    pd.testing.assert_frame_equal(again["summary"], first["summary"])
    assert pq.read_table(older).column("code_key")[0].as_py() != "other code"


@pytest.mark.slow
def test_an_atari_sweep_stopped_midway_resumes_with_its_finished_fits_cached(prefect_harness, tmp_path, monkeypatch):
    """A Pong sweep whose n=80 imitators die: the rerun trains only those, and each row states its budget."""
    from causalcore.studies import diagnosis
    from flows.diagnosis import diagnosis_flow

    # Full games are long; a budget in passes (3 over the data, at least 1 step of 16) shows in the rows.
    pong = dict(env="pong", sizes=[40, 80], seeds=1, start="standard", n_eval_episodes=1, n_test=40,
                bc={"steps": 1, "epochs": 3.0, "batch_size": 16}, out=str(tmp_path), experts=str(experts_dir()))
    real = diagnosis.clone_and_score_atari

    def dies_at_80(env, setting, train, *args, **kwargs):
        if len(train) == 80:
            raise RuntimeError("the session ended")
        return real(env, setting, train, *args, **kwargs)

    monkeypatch.setattr(diagnosis, "clone_and_score_atari", dies_at_80)
    with pytest.raises(RuntimeError, match="the session ended"):
        diagnosis_flow(**pong)
    folder = tmp_path / "diagnosis" / "pong"
    finished = {p: p.stat().st_mtime_ns for p in folder.glob("*.parquet")}
    assert sorted(p.name.split("-")[1] for p in finished) == ["n40", "n40"]

    monkeypatch.setattr(diagnosis, "clone_and_score_atari", real)
    diagnosis_flow(**pong)
    after = {p: p.stat().st_mtime_ns for p in folder.glob("*.parquet")}
    assert len(after) == 4 and all(after[p] == mtime for p, mtime in finished.items()), "a finished fit was retrained"
    df = read_table("diagnosis", folder, extra=("bc_steps", "bc_epochs")).set_index("n_demos")
    assert (df.loc[40, "bc_steps"] == 8).all() and (df.loc[80, "bc_steps"] == 15).all()  # ceil(3 * n / 16)
    assert (df.loc[40, "bc_epochs"] == 8 * 16 / 40).all() and (df.loc[80, "bc_epochs"] == 15 * 16 / 80).all()
    # The flow ends by swapping the digit on its held-out states, for each confounded imitator (flows.reliance).
    reliance = read_table("reliance", tmp_path / "reliance")
    assert sorted(zip(reliance.n_demos, reliance.seed, strict=True)) == [(40, 0), (80, 0)] and (reliance.n_states == 40).all()


@pytest.mark.slow
def test_rows_state_the_stopping_rule_and_the_steps_trained(prefect_harness, tmp_path, capsys):
    """Early stopping's rows: the budget, the steps taken and kept, the rule; `ccil results diagnosis` and the reproduce command say it."""
    import shlex

    from causalcore.studies.stored import stored_diagnosis
    from flows.cli import build_parser, main
    from flows.cli.study import bc_overrides
    from flows.diagnosis import diagnosis_flow
    from flows.results_document import Document, diagnosis_command

    bc = {"steps": 200, "validation": 0.25, "eval_every": 10, "patience": 2}
    diagnosis_flow(**{**TINY, "sizes": [80], "seeds": 1, "bc": bc}, out=str(tmp_path), experts=str(experts_dir()))
    df = stored_diagnosis(tmp_path)
    assert len(df) == 2 and (df.bc_steps == 200).all()
    assert (df.bc_best_step <= df.bc_steps_trained).all() and (df.bc_steps_trained <= 200).all() and (df.bc_steps_trained % 10 == 0).all()
    assert df.bc_validation_loss.notna().all() and (df.bc_validation_episodes == 0).all()  # 80 samples: part of one episode, its tail
    rule = "early stopping: validation 0.25 of the episodes, every 10 steps, patience 2, best weights"
    assert set(df.bc_stopping) == {rule}
    assert main(["results", "diagnosis", "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert f"BC stopping: {rule}" in out and "trained" in out and "val. loss" in out and "val. eps" in out
    command = diagnosis_command(Document(root=tmp_path, path=tmp_path / "RESULTS.md", shown_root=str(tmp_path)), "mountaincar", df, "greedy", "standard")
    assert "--bc-validation 0.25 --bc-eval-every 10 --bc-patience 2" in command
    args = build_parser().parse_args(shlex.split(command)[1:])
    assert {k: v for k, v in bc_overrides(args).items() if k in bc} == {**bc, "steps": 500}  # the stored rows show mountaincar's default steps


@pytest.mark.slow
def test_an_atari_sweep_on_max_pooled_frames_learns_plays_and_is_stored_on_them(prefect_harness, tmp_path, capsys):
    """``imitator_view="32max"``: the demonstrations store the max-pooled frames, the imitators learn from them (their
    stored losses are those of their saved weights on those states, not on the area frames), the rows and files say so,
    the digit swap runs on them, and `ccil results diagnosis` keeps them apart from a run on the imitator's own frames."""
    from causalcore.data.atari_demos import in_view, load_view
    from causalcore.data.demonstrations import load_demos
    from causalcore.imitation.bc import atari_dataset_loss
    from causalcore.imitation.serialize import load_policy
    from causalcore.studies.stored import stored_diagnosis
    from flows.cli import main
    from flows.diagnosis import diagnosis_flow

    pong = dict(env="pong", sizes=[60], seeds=1, start="standard", n_eval_episodes=1, n_test=50,
                bc={"steps": 1, "epochs": 4.0, "batch_size": 16}, out=str(tmp_path), experts=str(experts_dir()))
    result = diagnosis_flow(**pong, imitator_view="32max")
    folder = tmp_path / "diagnosis" / "pong"
    rows = sorted(folder.glob("*.parquet"))
    assert [p.name.split("-")[0] for p in rows] == ["confounded", "original"] and all("-n60-seed0-view32max-" in p.name for p in rows)
    (train,) = (tmp_path / "demos" / "pong" / "standard").glob("train-seed0-*-view32max.parquet")
    (test,) = (tmp_path / "demos" / "pong" / "standard").glob("test-*-view32max.parquet")
    df = stored_diagnosis(tmp_path)
    assert set(df.imitator_view) == {"32max"} and len(df) == 2
    for r in df.itertuples():
        (model_file,) = folder.glob(f"{r.setting}-n60-seed0-view32max-*.pt")
        model, demos = load_policy(model_file), load_demos(train, max_rows=60)
        assert atari_dataset_loss(model, in_view(demos, train, (32, "max")), r.setting) == pytest.approx(r.train_loss, rel=1e-4)
        assert atari_dataset_loss(model, demos, r.setting) != pytest.approx(r.train_loss, rel=1e-3)  # not the area frames'
        assert atari_dataset_loss(model, in_view(load_demos(test), test, (32, "max")), r.setting) == pytest.approx(r.test_loss, rel=1e-4)
    assert (load_view(train, 32, "max", max_rows=60) != load_demos(train, max_rows=60).obs).any()
    assert (tmp_path / "figures" / "fig_3_3_pong_32max.png").is_file() and not (tmp_path / "figures" / "fig_3_3_pong.png").exists()
    assert {"paired_gap", "paired_se", "seeds_lower", "confused_paired"} <= set(result["verdict"].columns)
    reliance = read_table("reliance", tmp_path / "reliance", extra=("imitator_view",))
    assert len(reliance) == 1 and (reliance.imitator_view == "32max").all() and (tmp_path / "reliance" / "pong-view32max.parquet").is_file()

    # A run on the imitator's own frames beside it: two studies, never pooled.
    diagnosis_flow(**pong)
    both = stored_diagnosis(tmp_path)
    assert len(both) == 4 and sorted(both.imitator_view) == ["", "", "32max", "32max"]
    assert main(["results", "diagnosis", "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert out.count("greedy demonstrations, standard start") == 2 and out.count(", imitator on 32x32 max frames:") == 1
