"""Recorded demonstrations end to end: the worked example (examples/braking.py) on a tiny budget, bad input
refused before any flow starts, and a recording of the built-in MountainCar pools giving the built-in table."""

from dataclasses import asdict

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from causalcore.data.paths import experts_dir
from causalcore.data.tables import read_table
from flows.cli import main

pytestmark = pytest.mark.usefixtures("one_torch_thread")

BRAKING = "gym:examples.braking:Braking-v0"
VARIABLES = "gap=0,speed=1,lead_speed=2,light=3"
NAMES = ("gap", "speed", "lead_speed", "light")


@pytest.fixture(scope="module")
def braking_file(tmp_path_factory):
    from examples.braking import record

    table, _ = record(6, seed=0)
    path = tmp_path_factory.mktemp("recording") / "braking.parquet"
    pq.write_table(table, path)
    return path


@pytest.mark.slow
def test_the_worked_example_diagnoses_and_fixes_a_recording(prefect_harness, braking_file, tmp_path, capsys):
    out = tmp_path / "results"
    common = ["--env", BRAKING, "--demos", str(braking_file), "--variables", VARIABLES, "--seeds", "1", "--eval-episodes", "2", "--out", str(out)]
    assert main(["diagnose", *common, "--suspect", "light", "--sizes", "100,300", "--bc-steps", "20"]) == 0, capsys.readouterr().err
    printed = capsys.readouterr().out
    assert "suspects (left out of the original setting): light" in printed
    rows = read_table("diagnosis", out / "recorded" / "diagnosis", extra={"suspects": "", "variables": ""})
    assert len(rows) == 4 and set(rows.setting) == {"original", "confounded"} and set(rows.suspects) == {"light"}
    assert set(rows.variables) == {"gap=0,speed=1,lead_speed=2,light=3"}
    assert rows.reward.between(-50, 200).all()  # at most 1 a step over 200 steps; a crash costs 50
    assert (out / "figures" / "fig_3_3_gym_examples.braking_Braking-v0_recorded.png").stat().st_size > 10_000

    assert main(["intervene", *common, "--budget", "2"]) == 0, capsys.readouterr().err
    printed = capsys.readouterr().out
    fixed = read_table("interventions", out / "recorded" / "interventions", extra={"kept": ""})
    assert set(fixed.method) == {"policy-execution", "dropout"} and sorted(fixed[fixed.method == "policy-execution"].n_episodes) == [0, 1, 2]
    dropout = fixed[fixed.method == "dropout"].iloc[0]
    assert dropout.graph == "1111" and dropout.kept == "gap,speed,lead_speed,light" and "gap,speed,lead_speed,light ×1" in printed
    for r in fixed.itertuples():  # each answer's kept variables are the names of its graph's 1 bits
        assert r.kept == (",".join(n for n, b in zip(NAMES, r.graph, strict=True) if b == "1") or "(none)")
    assert fixed.graph_hamming.isna().all()  # no true graph is known for a user's variables
    refits = read_table("refits", out / "recorded" / "refits", extra={"kept": ""})
    answers = fixed[fixed.n_episodes == fixed.groupby("method").n_episodes.transform("max")]
    assert set(refits.graph) == set(answers.graph) and "refit reward" in printed  # a fresh BC on every final answer's variables
    assert (refits.graph.str.len() == 4).all() and len(list((out / "recorded" / "refits").rglob("*.pt"))) == len(refits)

    assert main(["results", "markdown", "--out", str(out), "--to", str(tmp_path / "RESULTS.md")]) == 0
    document = (tmp_path / "RESULTS.md").read_text()
    assert "## Your own demonstrations" in document and f"--demos {braking_file}" in document and "light" in document
    assert "| refit reward |" in document


@pytest.mark.slow
def test_with_an_expert_model_expert_query_and_dagger_run_on_a_recording(prefect_harness, braking_file, tmp_path, capsys):
    import gymnasium as gym
    from stable_baselines3 import DQN

    import examples.braking  # noqa: F401  (registers Braking-v0)

    model = tmp_path / "driver.zip"  # an untrained network: what is checked is the path through the methods, not its skill
    DQN("MlpPolicy", gym.make("Braking-v0"), seed=0, device="cpu").save(str(model))
    out = tmp_path / "results"
    argv = ["intervene", "--env", BRAKING, "--demos", str(braking_file), "--variables", "front=0+2,speed=1,light=3", "--expert", str(model),
            "--method", "expert-query,dagger", "--budget", "10", "--seeds", "1", "--eval-episodes", "2", "--out", str(out)]
    assert main(argv) == 0, capsys.readouterr().err
    rows = read_table("interventions", out / "recorded" / "interventions", extra={"kept": "", "expert_file": ""})
    queried = rows[rows.method == "expert-query"]
    assert len(queried) and queried.n_queries.max() <= 10 and queried.graph.str.len().eq(3).all()  # one bit per named variable
    assert (rows[rows.method == "dagger"].graph == "").all() and set(rows.expert_file) == {str(model)}
    assert "variables: front, speed, light" in capsys.readouterr().out


def bad_tables() -> dict[str, pa.Table]:
    from examples.braking import record

    good, _ = record(3, seed=0)
    n = good.num_rows
    obs = np.stack(good.column("obs").to_numpy(zero_copy_only=False))
    ragged = obs.tolist()
    ragged[5] = ragged[5][:3]
    shuffled = good.column("episode").to_numpy().copy()
    shuffled[:10] = 2
    return {
        "missing column action": good.drop_columns(["action"]),
        "ragged obs": good.set_column(2, "obs", pa.array(ragged, pa.list_(pa.float32()))),
        "outside the gym:examples.braking:Braking-v0 action space": good.set_column(3, "action", pa.array(np.full(n, 3), pa.int64())),
        "obs has 3 numbers a step, the gym:examples.braking:Braking-v0 observation has 4":
            good.set_column(2, "obs", pa.FixedSizeListArray.from_arrays(pa.array(obs[:, :3].reshape(-1)), 3)),
        "episodes out of order": good.set_column(0, "episode", pa.array(shuffled, pa.int64())),
    }


PROBLEMS = ["missing column action", "ragged obs", "outside the gym:examples.braking:Braking-v0 action space",
            "obs has 3 numbers a step, the gym:examples.braking:Braking-v0 observation has 4", "episodes out of order"]


def test_the_bad_tables_are_the_problems_named():
    assert list(bad_tables()) == PROBLEMS


@pytest.mark.parametrize("problem", PROBLEMS)
def test_bad_files_exit_2_in_one_line_with_nothing_written(tmp_path, one_line_error, problem):
    path = tmp_path / "bad.parquet"
    pq.write_table(bad_tables()[problem], path)
    out = tmp_path / "results"
    for command in (["diagnose", "--suspect", "light"], ["intervene"]):
        one_line_error([*command, "--env", BRAKING, "--demos", str(path), "--variables", VARIABLES, "--out", str(out)], problem)
    assert not out.exists()


@pytest.mark.parametrize(
    "extra, match",
    [
        (["--suspect", "7"], "suspect index 7 is out of range: the state has 4 variables"),
        (["--suspect", "brakes"], "unknown variable 'brakes'"),
        (["--suspect", "light", "--variables", "gap=0,light=0"], "dimension 0 is in both 'gap' and 'light'"),
        (["--suspect", "light", "--variables", "gap:0"], "is not NAME=DIMS"),
        (["--suspect", "light", "--sizes", "100000"], "100000 samples asked"),
        ([], "--demos needs --suspect"),
        (["--suspect", "light", "--demonstrator", "greedy"], "--demonstrator and --start describe the built-in expert"),
    ],
)
def test_bad_suspects_and_variables_exit_2(tmp_path, braking_file, one_line_error, extra, match):
    out = tmp_path / "results"
    variables = [] if "--variables" in extra else ["--variables", VARIABLES]
    one_line_error(["diagnose", "--env", BRAKING, "--demos", str(braking_file), *variables, *extra, "--out", str(out)], match)
    assert not out.exists()


def test_unknown_files_flags_and_experts_exit_2(tmp_path, braking_file, one_line_error):
    out = tmp_path / "results"
    one_line_error(["diagnose", "--env", BRAKING, "--demos", str(tmp_path / "none.parquet"), "--suspect", "3", "--out", str(out)],
                   "no such demonstrations file")
    one_line_error(["diagnose", "--env", BRAKING, "--suspect", "3", "--out", str(out)], "--suspect: for recorded demonstrations only; add --demos")
    one_line_error(["intervene", "--env", BRAKING, "--demos", str(braking_file), "--method", "expert-query", "--out", str(out)],
                   "expert-query ask the expert: give --expert PATH")
    one_line_error(["intervene", "--env", BRAKING, "--demos", str(braking_file), "--method", "true-graph", "--out", str(out)],
                   "on recorded demonstrations the methods are")
    (tmp_path / "model.zip").write_text("no archive")
    one_line_error(["intervene", "--env", BRAKING, "--demos", str(braking_file), "--expert", str(tmp_path / "model.zip"), "--out", str(out)],
                   "not a stable-baselines3 model archive")
    assert not out.exists()


@pytest.mark.slow
def test_a_recording_of_the_builtin_mountaincar_pools_gives_the_builtin_table(prefect_harness, tmp_path):
    """The recorded path reproduces the built-in pools, training and rollouts exactly: same rows, to the last bit."""
    from causalcore.data.demonstrations import load_demos
    from causalcore.studies.defaults import bc_config
    from flows.diagnosis import diagnosis_flow
    from flows.recorded import recorded_diagnosis_flow

    sizes, bc = [60, 120], {"steps": 30}
    builtin = tmp_path / "builtin"
    diagnosis_flow(env="mountaincar", sizes=sizes, seeds=1, start="wide", n_eval_episodes=3, n_test=150, bc=bc, out=str(builtin),
                   experts=str(experts_dir()))
    (train_path,) = (builtin / "demos" / "mountaincar" / "wide").glob("train-seed0-n120-*.parquet")
    (test_path,) = (builtin / "demos" / "mountaincar" / "wide").glob("test-*-n150-*.parquet")
    train, test = load_demos(train_path), load_demos(test_path)
    parts = [(train, False, 0), (test, True, int(train.episode.max()) + 1)]
    obs = np.concatenate([d.states("confounded") for d, _, _ in parts])  # position, velocity, previous action
    recording = pa.table({
        "episode": np.concatenate([d.episode.astype(np.int64) + offset for d, _, offset in parts]),
        "step": np.concatenate([d.step.astype(np.int64) for d, _, _ in parts]),
        "obs": pa.FixedSizeListArray.from_arrays(pa.array(obs.reshape(-1)), 3),
        "action": np.concatenate([d.action for d, _, _ in parts]),
        "held_out": np.concatenate([np.full(len(d), held) for d, held, _ in parts]),
    })
    pq.write_table(recording, tmp_path / "mountaincar.parquet")

    mine = tmp_path / "recorded"
    recorded_diagnosis_flow(env="gym:tests.flows.recorded_mountaincar:MountainCarPreviousAction-v0", demos=str(tmp_path / "mountaincar.parquet"),
                            suspects=["2"], sizes=sizes, seeds=1, n_eval_episodes=3, bc=asdict(bc_config("mountaincar", bc)), out=str(mine))
    columns = ["setting", "n_demos", "seed", "train_loss", "test_loss", "reward", "reward_std", "bc_steps", "bc_epochs", "bc_steps_trained",
               "bc_best_step", "bc_stopping"]  # how training went, stored alike
    budget = {c: "" if c == "bc_stopping" else -1 for c in columns[7:]}  # absent reads as a value no row holds
    expected = read_table("diagnosis", builtin / "diagnosis", extra=budget)[columns].sort_values(columns[:3]).reset_index(drop=True)
    got = read_table("diagnosis", mine / "recorded" / "diagnosis", extra=budget)[columns].sort_values(columns[:3]).reset_index(drop=True)
    assert len(expected) == 4
    pd.testing.assert_frame_equal(got, expected, check_exact=True)


def test_the_reproducing_command_names_the_bc_budget_it_ran_with():
    from causalcore.data.variables import parse_variables
    from causalcore.imitation.bc import BCConfig
    from flows.recorded import diagnosis_command

    names = parse_variables(VARIABLES, 4)
    fixed = diagnosis_command(BRAKING, "f.parquet", names, ["light"], [100], 2, 5, BCConfig(steps=300), "results")
    passes = diagnosis_command(BRAKING, "f.parquet", names, ["light"], [100], 2, 5, BCConfig(steps=300, epochs=2.5), "results")
    assert "--bc-steps 300 --out" in fixed and "--bc-epochs" not in fixed
    assert "--bc-steps 300 --bc-epochs 2.5 --out" in passes
    stopped = diagnosis_command(BRAKING, "f.parquet", names, ["light"], [100], 2, 5, BCConfig(steps=300, validation=0.2, patience=3), "results")
    assert "--bc-steps 300 --bc-validation 0.2 --bc-eval-every 100 --bc-patience 3 --out" in stopped


def test_the_refit_on_an_answer_is_bc_on_the_dimensions_of_the_variables_it_keeps(braking_file, tmp_path):
    """Grouped variables: graph "101" over front=0+2, speed=1, light=3 keeps dimensions 0, 2 and 3, and the refit is
    plain BC on those columns (the same training loss as BC fitted on them directly)."""
    from causalcore.data.recorded import read_recorded
    from causalcore.imitation.bc import BCConfig, train_bc
    from causalcore.imitation.serialize import load_policy
    from tasks.recorded import refit_recorded_graph

    demos = read_recorded(str(braking_file), BRAKING)
    bc = BCConfig(steps=40, hidden=16, n_layers=2)
    row = refit_recorded_graph.fn(BRAKING, 200, 1, "101", str(braking_file), demos_sha=demos.sha256, env_source="", variables="front=0+2,speed=1,light=3",
                                  bc=bc, n_eval_episodes=1, row_path=str(tmp_path / "refit.parquet"))
    train = demos.part(False, 200)
    direct = train_bc(np.ascontiguousarray(train.obs[:, [0, 2, 3]]), train.action, discrete=True, n_actions=2, config=bc, seed=1)
    assert row["kept"] == "front,light" and row["train_loss"] == direct.train_loss
    assert load_policy(row["model_path"]).n_vars == 3
    stored = read_table("refits", tmp_path, extra={"kept": ""})
    assert list(stored.graph) == ["101"] and stored.reward.iloc[0] == row["reward"]
