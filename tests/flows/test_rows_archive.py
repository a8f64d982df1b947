"""`ccil results archive` / `restore`: the row tables alone, byte for byte, with the times the readers order runs by."""

from __future__ import annotations

import json
import os

import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from causalcore.data.tables import read_table, write_rows
from flows.cli import main
from flows.rows_archive import MANIFEST

ROWS = [  # what RESULTS.md's readers open
    "diagnosis/mountaincar/original-n40-seed0-t.parquet",
    "references/mountaincar/confounded-n40-seed0-t.parquet",
    "latent_references_pool90/pong/original-n60-pool90-seed0-t.parquet",  # a study on the first samples of longer draws
    "interventions/mountaincar/dropout-uniform-n40-seed0-t.parquet",
    "refits/mountaincar/n40-seed0-110-t.parquet",
    "confusing_mdp/grid.parquet",
    "recorded/diagnosis/gym_x/original-n40-seed0-t.parquet",
]
NOT_ROWS = [  # demonstrations, models, figures, the Prefect cache, a temporary of an atomic write, tables no reader opens
    "demos/mountaincar/standard/train-seed0-n40-t.parquet",
    "diagnosis/mountaincar/original-n40-seed0-t.pt",
    "models/mountaincar/graph-policy-n40-seed0-t.pt",
    "recorded/models/gym_x/graph-policy.pt",
    "figures/fig_3_3_mountaincar.png",
    ".prefect/0123abcd",
    "diagnosis/mountaincar/.original-n40-seed1-t.parquet.k2j3.parquet",
    "comparison/mountaincar.parquet",
    "references_pooled/mountaincar/original-n40-seed0-t.parquet",  # no reader's folder: the pattern is references_pool<N>
    "braking.parquet",
]


def parquet(path, value: float) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    pq.write_table(pa.table({"x": [value, value + 1]}), path)


@pytest.fixture
def root(tmp_path):
    root = tmp_path / "results"
    for i, name in enumerate(ROWS + NOT_ROWS):
        path = root / name
        if name.endswith(".parquet"):
            parquet(path, float(i))
        else:
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_bytes(bytes([i]) * 50)
        os.utime(path, ns=(10**18 + i * 10**9, 10**18 + i * 10**9))
    return root


def files(folder) -> dict[str, bytes]:
    return {p.relative_to(folder).as_posix(): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


def test_archive_then_restore_gives_the_row_files_back_byte_for_byte_with_their_times(root, tmp_path, capsys):
    archive, restored = tmp_path / "results-rows", tmp_path / "fresh"
    assert main(["results", "archive", "--out", str(root), "--to", str(archive)]) == 0
    kept = files(archive)
    assert sorted(kept) == sorted(ROWS + [MANIFEST])  # the non-row files stay behind
    assert all(kept[name] == (root / name).read_bytes() for name in ROWS)
    manifest = json.loads(kept[MANIFEST])["files"]
    assert {n: e["bytes"] for n, e in manifest.items()} == {n: (root / n).stat().st_size for n in ROWS}
    for path in archive.rglob("*.parquet"):  # a git checkout gives every file the time of the checkout
        os.utime(path, ns=(2 * 10**18, 2 * 10**18))
    capsys.readouterr()
    assert main(["results", "restore", "--from", str(archive), "--out", str(restored)]) == 0
    assert f"restored {len(ROWS)} row files" in capsys.readouterr().out
    assert files(restored) == {name: (root / name).read_bytes() for name in ROWS}
    assert all((restored / n).stat().st_mtime_ns == (root / n).stat().st_mtime_ns for n in ROWS)


def test_restore_leaves_files_already_there_as_they_are(root, tmp_path, capsys):
    archive, target = tmp_path / "rows", tmp_path / "target"
    assert main(["results", "archive", "--out", str(root), "--to", str(archive)]) == 0
    present = target / ROWS[0]
    parquet(present, 99.0)
    mine = present.read_bytes()
    capsys.readouterr()
    assert main(["results", "restore", "--from", str(archive), "--out", str(target)]) == 0
    out = capsys.readouterr().out
    assert f"restored {len(ROWS) - 1} row files" in out and "skipped 1 already there" in out and f"skipped {ROWS[0]}" in out
    assert present.read_bytes() == mine
    assert all((target / n).read_bytes() == (root / n).read_bytes() for n in ROWS[1:])


def test_archiving_again_copies_what_changed_and_removes_what_is_gone(root, tmp_path, capsys):
    archive = tmp_path / "rows"
    assert main(["results", "archive", "--out", str(root), "--to", str(archive)]) == 0
    (root / ROWS[1]).unlink()
    parquet(root / ROWS[2], 42.0)
    capsys.readouterr()
    assert main(["results", "archive", "--out", str(root), "--to", str(archive)]) == 0
    assert f"(1 copied, {len(ROWS) - 2} unchanged, 1 removed" in capsys.readouterr().out
    assert sorted(files(archive)) == sorted(set(ROWS + [MANIFEST]) - {ROWS[1]})
    assert (archive / ROWS[2]).read_bytes() == (root / ROWS[2]).read_bytes()


def test_the_newest_run_of_a_seed_is_still_the_newest_after_a_restore(tmp_path):
    """Readers keep the newest file of a key by its time: two runs of one seed, archived, their times lost, restored."""
    root, archive, restored = tmp_path / "r", tmp_path / "rows", tmp_path / "back"
    row = dict(env="mountaincar", setting="original", n_demos=40, seed=0, train_loss=0.1, test_loss=0.2, reward=-150.0, expert_reward=-104.0,
               reward_std=1.0, n_eval_episodes=5, start="standard")
    for tag, reward, when in (("old", -190.0, 10**18), ("new", -120.0, 10**18 + 10**9)):
        path = write_rows("diagnosis", [{**row, "reward": reward}], root / "diagnosis" / "mountaincar" / f"original-n40-seed0-{tag}.parquet")
        os.utime(path, ns=(when, when))
    assert main(["results", "archive", "--out", str(root), "--to", str(archive)]) == 0
    os.utime(archive / "diagnosis" / "mountaincar" / "original-n40-seed0-old.parquet", ns=(3 * 10**18, 3 * 10**18))
    assert main(["results", "restore", "--from", str(archive), "--out", str(restored)]) == 0
    df = read_table("diagnosis", restored / "diagnosis", latest=("env", "setting", "n_demos", "seed"))
    assert df.reward.tolist() == [-120.0] and df.attrs["stale_files"] == 1


def test_bad_input_is_one_line_and_writes_nothing(one_line_error, root, tmp_path):
    one_line_error(["results", "archive", "--out", str(tmp_path / "nosuch"), "--to", str(tmp_path / "a")], "results root")
    one_line_error(["results", "restore", "--from", str(tmp_path / "nosuch"), "--out", str(tmp_path / "b")], "rows archive")
    (tmp_path / "plain").mkdir()
    one_line_error(["results", "restore", "--from", str(tmp_path / "plain"), "--out", str(tmp_path / "b")], f"has no {MANIFEST}")
    one_line_error(["results", "archive", "--out", str(root), "--to", str(root)], "holds the results root")
    one_line_error(["results", "restore", "--from", str(tmp_path / "plain"), "--to", str(tmp_path / "b")], "--to names the folder")
    one_line_error(["results", "diagnosis", "--out", str(root), "--from", str(tmp_path / "plain")], "--from names the rows folder")
    assert not (tmp_path / "a").exists() and not (tmp_path / "b").exists()


def test_an_archive_that_is_not_what_its_manifest_lists_is_refused_before_anything_is_copied(one_line_error, root, tmp_path):
    archive, target = tmp_path / "rows", tmp_path / "target"
    assert main(["results", "archive", "--out", str(root), "--to", str(archive)]) == 0
    parquet(archive / ROWS[3], 7.0)  # edited by hand
    one_line_error(["results", "restore", "--from", str(archive), "--out", str(target)], "SHA-256 differs")
    parquet(archive / "diagnosis" / "extra.parquet", 1.0)
    one_line_error(["results", "restore", "--from", str(archive), "--out", str(target)], f"diagnosis/extra.parquet is not in {MANIFEST}")
    assert not target.exists()


def test_a_truncated_row_file_stops_the_archive_before_anything_is_written(one_line_error, root, tmp_path):
    broken = root / ROWS[0]
    broken.write_bytes(broken.read_bytes()[:-30])
    one_line_error(["results", "archive", "--out", str(root), "--to", str(tmp_path / "a")], "original-n40-seed0-t.parquet")
    assert not (tmp_path / "a").exists()
