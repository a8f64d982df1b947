"""A protocol (hopper-fs1) through the studies: its rows, file names and cache tags, its expert's and R_random's evaluation."""

from __future__ import annotations

import os

import gymnasium as gym
import pyarrow as pa
import pytest

from causalcore.data.experts import read_manifest
from causalcore.data.paths import experts_dir
from flows.cli import main


def test_file_names_and_cache_tags_differ_between_protocols():
    from flows.shared import demos_path, recorded_tag

    assert recorded_tag("greedy", "hopper-fs1") == ("fs1-h2000",) and recorded_tag("sampled", "hopper-fs1") == ("sampled", "fs1-h2000")
    assert recorded_tag("greedy", "mountaincar") == () and recorded_tag("sampled") == ("sampled",)  # names as before protocols
    a = demos_path("r", "hopper-fs1", "standard", "train", 0, 100, "0123456789ab")
    assert a == "r/demos/hopper-fs1/standard/train-seed0-n100-0123456789-fs1-h2000.parquet"
    assert demos_path("r", "mountaincar", "standard", "train", 0, 100, "0123456789ab") == "r/demos/mountaincar/standard/train-seed0-n100-0123456789.parquet"


@pytest.mark.slow
@pytest.mark.skipif("hopper" not in read_manifest(experts_dir()), reason="no Hopper expert in experts/manifest.json")
def test_diagnosis_under_a_protocol_scores_its_own_rollouts(prefect_harness, tmp_path):
    from causalcore.data.experts import evaluate_expert, load_expert
    from causalcore.data.tables import read_table
    from causalcore.envs.environments import make_env
    from causalcore.envs.rollout import random_policy, run_episodes
    from causalcore.studies.stored import stored_diagnosis
    from flows.diagnosis import HELD_OUT_SEED, diagnosis_flow

    result = diagnosis_flow(env="hopper-fs1", sizes=[40], seeds=1, n_eval_episodes=1, n_test=60, bc={"steps": 5, "hidden": 16}, out=str(tmp_path))
    rows = stored_diagnosis(tmp_path, env="hopper-fs1")
    assert len(rows) == 2 and set(rows.protocol) == {"fs1-h2000"} and set(rows.demonstrator) == {"greedy"}  # the protocol's own demonstrator
    # The expert's reward and R_random, measured independently on Hopper-v5 made with the protocol's arguments.
    raw = lambda: gym.make("Hopper-v5", frame_skip=1, max_episode_steps=2000)  # noqa: E731
    expert = run_episodes(raw, load_expert("hopper", experts_dir()).act, 1, HELD_OUT_SEED).mean_return
    random = run_episodes(raw, random_policy(make_env("hopper").action_space, HELD_OUT_SEED), 1, HELD_OUT_SEED).mean_return
    score = result["expert_score"]
    assert score.expert == pytest.approx(expert) and score.random == pytest.approx(random)
    assert set(rows.expert_reward) == {score.expert}
    assert evaluate_expert(load_expert("hopper-fs4", experts_dir()), n_episodes=1, seed=HELD_OUT_SEED).mean_return != pytest.approx(expert)
    # Every file the run wrote names the protocol: another protocol's run never reads or replaces it.
    written = [p for p in (tmp_path / "diagnosis").rglob("*.parquet")] + [p for p in (tmp_path / "demos").rglob("*.parquet")]
    assert len(written) == 4 and all(p.stem.endswith("fs1-h2000") or "hopper-fs1" in p.parts for p in written)
    assert all(p.name.endswith("-fs1-h2000.parquet") for p in (tmp_path / "demos").rglob("*.parquet"))
    assert len(read_table("diagnosis", tmp_path / "diagnosis", env="hopper")) == 0


def test_stored_rows_of_two_protocols_under_one_name_are_printed_apart(capsys, tmp_path):
    from causalcore.data.tables import write_rows

    def rows(reward, **extra):
        return [dict(env="hopper", setting=setting, n_demos=100, seed=seed, train_loss=0.1, test_loss=0.2, reward=reward + seed,
                     expert_reward=3000.0, reward_std=0.0, n_eval_episodes=5, start="standard", demonstrator="greedy", **extra) for setting in ("original", "confounded") for seed in range(2)]

    folder = tmp_path / "diagnosis" / "hopper"
    # Written before protocols existed (no column): Hopper-v5 as registered.
    write_rows("diagnosis", rows(1000.0), folder / "old.parquet", extra={"demonstrator": pa.string()})
    write_rows("diagnosis", rows(5000.0, protocol="fs1-h2000"), folder / "new.parquet", extra={"demonstrator": pa.string(), "protocol": pa.string()})
    os.utime(folder / "old.parquet", (1_000_000, 1_000_000))  # older, yet not replaced by the newer run: another protocol
    assert main(["results", "diagnosis", "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "greedy demonstrations, standard start:" in out and "greedy demonstrations, standard start, protocol fs1-h2000:" in out
    assert "1000.5 ±" in out and "5000.5 ±" in out and "3000.5" not in out  # each protocol's own mean, never pooled
    assert "left out" not in out


def test_unknown_protocol_names_the_known_ones(one_line_error, tmp_path):
    err = one_line_error(["diagnose", "--env", "hopper-fs2", "--out", str(tmp_path / "r")], "unknown environment 'hopper-fs2'")
    assert "hopper-fs1" in err
    assert not (tmp_path / "r").exists()


@pytest.mark.parametrize("command", ["train", "snapshot"])
def test_a_protocol_trains_no_expert_of_its_own(one_line_error, tmp_path, command):
    argv = ["expert", command, "--env", "hopper-fs1", "--experts", str(tmp_path / "experts"), "--checkpoints", str(tmp_path / "ckpt")]
    one_line_error(argv, "hopper-fs1 is a protocol of hopper and acts with its expert")
    assert not (tmp_path / "experts").exists() and not (tmp_path / "ckpt").exists()


def test_the_comparison_reads_the_rows_of_the_protocol_its_environment_has_now(tmp_path):
    """An older default protocol's rows under the same name never fill in seeds of the current one."""
    from causalcore.data.tables import write_rows
    from causalcore.studies.comparison import stored_comparison

    def bc_rows(reward, seeds, **extra):
        return [dict(env="hopper-fs1", setting=setting, n_demos=100, seed=seed, train_loss=0.1, test_loss=0.2, reward=reward + seed,
                     reward_std=0.0, expert_reward=3000.0, n_eval_episodes=5, start="standard", **extra)
                for setting in ("original", "confounded") for seed in seeds]

    folder = tmp_path / "references" / "hopper-fs1"
    write_rows("diagnosis", bc_rows(500.0, [0, 1], protocol="fs1-h2000"), folder / "now.parquet", extra={"protocol": pa.string()})
    write_rows("diagnosis", bc_rows(100.0, [0, 1, 2, 3]), folder / "before.parquet")  # no protocol column: as registered
    os.utime(folder / "now.parquet", (1_000_000, 1_000_000))  # older file, yet the only rows of the current protocol
    table = stored_comparison("hopper-fs1", tmp_path).set_index("method")
    original = table.loc["BC original"]
    assert original.n_seeds == 2 and original.reward_mean == pytest.approx(500.5)


def test_rows_of_an_earlier_default_protocol_are_reproduced_by_that_protocols_name_now(tmp_path):
    from causalcore.data.tables import write_rows
    from causalcore.envs.environments import name_for_protocol

    assert name_for_protocol("hopper", "") == "hopper-fs4" and name_for_protocol("hopper", "fs1-h2000") == "hopper"
    assert name_for_protocol("mountaincar", "") == "mountaincar"
    rows = [dict(env="hopper", setting=setting, n_demos=100, seed=seed, train_loss=0.1, test_loss=0.2, reward=1000.0, expert_reward=3000.0,
                 reward_std=0.0, n_eval_episodes=5, start="standard", demonstrator="sampled") for setting in ("original", "confounded") for seed in range(2)]
    write_rows("diagnosis", rows, tmp_path / "diagnosis" / "hopper" / "old.parquet", extra={"demonstrator": pa.string()})
    doc = tmp_path / "RESULTS.md"
    assert main(["results", "markdown", "--out", str(tmp_path), "--to", str(doc)]) == 0
    text = doc.read_text()
    assert "ccil diagnose --env hopper-fs4 --sizes 100 --seeds 2" in text and "ccil diagnose --env hopper --sizes 100 " not in text


def test_an_intervention_command_takes_the_evaluation_of_its_own_protocols_bc_references(tmp_path):
    """Two protocols' BC references under one name: the command of the new protocol's rows names its own
    evaluation episodes (10), not the older protocol's (5)."""
    import pandas as pd

    from flows.results_document import Document, intervention_command

    refs = pd.DataFrame([dict(env="hopper", demonstrator="greedy", n_demos=4000, protocol=protocol, start="standard", n_eval_episodes=episodes)
                         for protocol, episodes in (("", 5), ("fs1-h2000", 10))])
    rows = pd.DataFrame([dict(method="dropout", seed=seed, n_episodes=0, protocol="fs1-h2000") for seed in (0, 1)])
    doc = Document(root=tmp_path, path=tmp_path / "RESULTS.md", shown_root=str(tmp_path))
    command = intervention_command(doc, "hopper", rows, refs[::-1].reset_index(drop=True), "greedy", 4000, "uniform")
    assert "--eval-episodes 10" in command and "--seeds 2" in command
    command = intervention_command(doc, "hopper", rows.assign(protocol=""), refs, "greedy", 4000, "uniform")
    assert "--eval-episodes 5" in command
