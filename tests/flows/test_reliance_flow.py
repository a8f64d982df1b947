"""The digit-reliance flow over a stored (tiny, made-up) Pong diagnosis: the newest model of each size and seed, cached."""

from __future__ import annotations

import os

import numpy as np
import pytest

from causalcore.data import seeds
from causalcore.data.demonstrations import Demonstrations, load_demos, save_demos
from causalcore.data.experts import verify_expert
from causalcore.data.paths import experts_dir
from causalcore.data.tables import read_parquet
from causalcore.imitation.atari_cnn import AtariCNN
from causalcore.imitation.serialize import load_policy, save_policy
from causalcore.studies.diagnosis import DiagnosisConfig
from causalcore.studies.reliance import digit_reliance, original_accuracy
from flows.shared import demos_path, expert_sha

pytestmark = pytest.mark.skipif(not (experts_dir() / "pong" / "model.zip").exists(), reason="no shipped pong expert")


def stored_diagnosis(root):
    """A held-out pool where the diagnosis keeps it, and imitators of two sizes x one seed, one of them stored twice."""
    rng = np.random.default_rng(0)
    n = 60
    action = rng.integers(0, 6, n)
    demos = Demonstrations(obs=rng.integers(0, 255, (n, 2, 32, 32), dtype=np.uint8), prev_action=np.r_[0, action[:-1]][:, None].astype(np.float32),
                           action=action, episode=np.zeros(n, dtype=np.int64), step=np.arange(n), reward=np.zeros(n, dtype=np.float32))
    sha = expert_sha(verify_expert("pong", experts_dir()))
    test = demos_path(root, "pong", "standard", "test", seeds.HELD_OUT, DiagnosisConfig.n_test, sha)
    os.makedirs(os.path.dirname(test))
    save_demos(demos, test)
    folder = root / "diagnosis" / "pong"
    folder.mkdir(parents=True)
    for i, name in enumerate(["original-n40-seed0-aaaa", "confounded-n40-seed0-aaaa", "original-n80-seed0-aaaa",
                              "confounded-n80-seed0-aaaa", "confounded-n80-seed0-bbbb"]):
        torch_seed(i)
        save_policy(AtariCNN(6), folder / f"{name}.pt")
        os.utime(folder / f"{name}.pt", (1e9 + i, 1e9 + i))  # bbbb written last: the newest n=80 confounded imitator
    (folder / "notes.pt").write_bytes(b"not an imitator")  # a file of another name is no imitator
    save_policy(AtariCNN(6), folder / "confounded-n80-seed0-view32max-cccc.pt")  # newest, but on other frames: another study
    return test, folder


def torch_seed(i: int) -> None:
    import torch

    torch.manual_seed(i)


def test_the_flow_scores_the_newest_confounded_imitator_of_each_size_against_its_twin(prefect_harness, tmp_path):
    from flows.reliance import reliance_flow

    test, folder = stored_diagnosis(tmp_path)
    rows = reliance_flow(env="pong", n_states=50, out=str(tmp_path))
    assert [(r["n_demos"], r["seed"]) for r in rows] == [(40, 0), (80, 0)]
    demos = load_demos(test, max_rows=50)
    prev, action = demos.prev_action[:, 0].astype(np.int64), demos.action
    for r, (original, confounded) in zip(rows, [("original-n40-seed0-aaaa", "confounded-n40-seed0-aaaa"), ("original-n80-seed0-aaaa", "confounded-n80-seed0-bbbb")], strict=True):
        expected = digit_reliance(load_policy(folder / f"{confounded}.pt"), demos.obs, prev, action, 6)
        assert {k: r[k] for k in expected} == pytest.approx(expected)
        assert r["original_accuracy"] == pytest.approx(original_accuracy(load_policy(folder / f"{original}.pt"), demos.obs, action))
    assert read_parquet(tmp_path / "reliance" / "pong.parquet").to_pylist() == rows
    # Cached on the models' contents: a rerun gives the same rows; a model rewritten under its name is scored again.
    assert reliance_flow(env="pong", n_states=50, out=str(tmp_path)) == rows
    torch_seed(99)
    save_policy(AtariCNN(6), folder / "confounded-n40-seed0-aaaa.pt")
    again = reliance_flow(env="pong", n_states=50, out=str(tmp_path))
    fresh = digit_reliance(load_policy(folder / "confounded-n40-seed0-aaaa.pt"), demos.obs, prev, action, 6)
    assert {k: again[0][k] for k in fresh} == pytest.approx(fresh) and again[1] == rows[1]


def test_bad_input_is_one_line_before_any_flow_starts(tmp_path, capsys):
    from flows.cli import main

    assert main(["reliance", "--env", "mountaincar", "--out", str(tmp_path)]) == 2
    assert "swaps the drawn previous action of an Atari game's frames" in capsys.readouterr().err
    assert main(["reliance", "--env", "pong", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip()
    assert "no held-out demonstrations of this expert; run `ccil diagnose --env pong` first" in err and len(err.splitlines()) == 1
    assert main(["reliance", "--env", "pong", "--imitator-view", "32max", "--out", str(tmp_path)]) == 2
    assert "run `ccil diagnose --env pong --imitator-view 32max` first" in capsys.readouterr().err
    assert not (tmp_path / "reliance").exists()
