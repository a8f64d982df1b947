"""Smoke test: the mutual-information flow on a tiny budget, with the shipped MountainCar expert."""

from __future__ import annotations

import json

import pytest

from causalcore.data.paths import experts_dir
from causalcore.data.tables import SCHEMAS, read_parquet


def _has_expert(env: str) -> bool:
    manifest = experts_dir() / "manifest.json"
    return manifest.exists() and env in json.loads(manifest.read_text())


@pytest.mark.skipif(not _has_expert("mountaincar"), reason="experts/manifest.json has no mountaincar expert; train one with `ccil expert train --env mountaincar`")
def test_mutual_information_flow(prefect_harness, tmp_path):
    from flows.mutual_information import mutual_information_flow

    rows = mutual_information_flow(env="mountaincar", n_samples=600, k=3, out=str(tmp_path))
    assert [r["variable"] for r in rows] == ["position", "velocity", "prev_action"]
    assert [r["is_cause"] for r in rows] == [True, True, False]
    table = read_parquet(tmp_path / "mutual_information" / "mountaincar.parquet")
    schema = SCHEMAS["mutual_information"]
    assert table.select(schema.names).schema.equals(schema, check_metadata=False)
    assert table.to_pylist() == rows and {r["demonstrator"] for r in rows} == {"greedy"}
    assert {(r["n_samples"], r["k"]) for r in rows} == {(600, 3)}  # how it was estimated, for its command (ccil results markdown)
    # The demonstrations are cached: a rerun reuses them and returns the same numbers.
    demos = sorted((tmp_path / "demos").rglob("*.parquet"))
    assert len(demos) == 1
    mtime = demos[0].stat().st_mtime_ns
    assert mutual_information_flow(env="mountaincar", n_samples=600, k=3, out=str(tmp_path)) == rows
    assert demos[0].stat().st_mtime_ns == mtime


@pytest.mark.skipif(not _has_expert("hopper"), reason="experts/manifest.json has no hopper expert")
def test_hopper_mutual_information_follows_each_protocols_demonstrator(prefect_harness, tmp_path):
    from flows.mutual_information import mutual_information_flow

    rows = mutual_information_flow(env="hopper-fs4", n_samples=300, k=3, out=str(tmp_path))
    assert len(rows) == 14 and [r["is_cause"] for r in rows] == [True] * 11 + [False] * 3
    assert {r["demonstrator"] for r in rows} == {"sampled"}  # the default of Hopper-v5 as registered, as in its diagnosis
    assert read_parquet(tmp_path / "mutual_information" / "hopper-fs4-sampled.parquet").to_pylist() == rows
    (demos,) = (tmp_path / "demos").rglob("*.parquet")
    assert demos.name.endswith("-sampled.parquet")
    # Hopper's default protocol records the greedy expert, and names its protocol in its files.
    rows = mutual_information_flow(env="hopper", n_samples=300, k=3, out=str(tmp_path))
    assert {r["demonstrator"] for r in rows} == {"greedy"}
    assert read_parquet(tmp_path / "mutual_information" / "hopper-fs1-h2000.parquet").to_pylist() == rows


@pytest.mark.skipif(not _has_expert("mountaincar"), reason="experts/manifest.json has no mountaincar expert")
def test_mutual_information_publishes_its_table_report_figure_and_progress(prefect_harness, tmp_path):
    from prefect.artifacts import Artifact

    from flows.mutual_information import mutual_information_flow

    mutual_information_flow(env="mountaincar", n_samples=300, k=3, seed=4, out=str(tmp_path))
    table, report, progress = (Artifact.get(f"mutual-information-mountaincar{s}") for s in ("", "-report", "-progress"))
    assert [r["variable"] for r in (json.loads(table.data) if isinstance(table.data, str) else table.data)] == ["position", "velocity", "prev_action"]
    figure = tmp_path / "figures" / "mutual_information_mountaincar.png"
    assert figure.stat().st_size > 5_000
    assert report.data.count("](data:image/png;base64,") == 1 and str(figure) in report.data
    assert f"Reproduce: `ccil mi --env mountaincar --samples 300 --k 3 --seed 4 --start standard --demonstrator greedy --out {tmp_path}`" in report.data
    assert progress.data == 100.0


@pytest.mark.skipif(not _has_expert("pong"), reason="experts/manifest.json has no pong expert")
def test_an_atari_games_table_is_its_previous_actions_row_counted_from_the_stored_pool(prefect_harness, tmp_path, capsys):
    import numpy as np
    import pandas as pd
    import pyarrow.parquet as pq

    from flows.cli import main

    assert main(["mi", "--env", "pong", "--samples", "300", "--out", str(tmp_path)]) == 0
    (row,) = read_parquet(tmp_path / "mutual_information" / "pong.parquet").to_pylist()
    assert (row["variable"], row["is_cause"], row["n_samples"], row["k"]) == ("prev_action", False, 300, None)
    # The same numbers from the stored pool by another route: pandas' joint frequencies.
    (pool,) = (tmp_path / "demos").rglob("*.parquet")
    stored = pq.read_table(pool, columns=["prev_action", "action"]).to_pandas()
    prev, action = stored.prev_action.map(lambda v: int(v[0])), stored.action.astype(int)
    joint = pd.crosstab(prev, action, normalize=True)
    outer = np.outer(joint.sum(axis=1), joint.sum(axis=0))
    seen = joint.to_numpy() > 0
    assert row["mi"] == pytest.approx(float((joint.to_numpy()[seen] * np.log2(joint.to_numpy()[seen] / outer[seen])).sum()))
    assert row["repeat"] == pytest.approx(float((prev == action).mean()))
    assert row["prev_accuracy"] == pytest.approx(float(joint.max(axis=1).sum()))
    assert row["prior_accuracy"] == pytest.approx(float(action.value_counts(normalize=True).max()))
    assert 0.0 < row["mi"] <= row["action_entropy"] <= np.log2(6)
    printed = capsys.readouterr().out
    assert f"the previous action alone is right {row['prev_accuracy']:.3f} of the time" in printed and "counted" in printed
