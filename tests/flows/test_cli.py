"""CLI error paths: one line on stderr, exit status 2, nothing half-written."""

import os
import shutil

import pytest

from causalcore.data.paths import experts_dir
from flows.cli import main


def test_unknown_environment_names_the_known_ones(one_line_error, tmp_path):
    err = one_line_error(["diagnose", "--env", "nosuch", "--out", str(tmp_path / "r")], "unknown environment 'nosuch'")
    assert "mountaincar" in err and "hopper" in err
    assert not (tmp_path / "r").exists()


@pytest.mark.parametrize(
    "argv, match",
    [
        (["diagnose", "--sizes", "0"], "sizes must be positive"),
        (["diagnose", "--sizes", "abc"], "comma-separated positive integers"),
        (["diagnose", "--seeds", "-1"], "the number of seeds must be positive"),
        (["diagnose", "--demonstrator", "noisy"], "invalid choice: 'noisy'"),
        (["diagnose", "--env", "mountaincar", "--demonstrator", "sampled"], "needs an expert with a Gaussian policy"),
        (["diagnose", "--env", "pong", "--imitator-view", "64max"], "the CNN imitator reads 32x32 states; 64max frames do not fit it"),
        (["diagnose", "--env", "pong", "--imitator-view", "32big"], "unknown frame view '32big'"),
        (["diagnose", "--env", "mountaincar", "--imitator-view", "32max"], "this environment's states are not frames"),
        (["diagnose", "--env", "gym:CartPole-v1", "--demos", "d.parquet", "--imitator-view", "32max"], "--imitator-view chooses the frames"),
        (["diagnose", "--env", "gym:CartPole-v1", "--demos", "d.parquet", "--reuse-rows"], "--reuse-rows resumes a sweep"),
    ],
)
def test_bad_numbers_are_refused(one_line_error, tmp_path, argv, match):
    one_line_error(argv + ["--out", str(tmp_path / "r")], match)
    assert not (tmp_path / "r").exists()


def test_checksum_mismatch_is_refused(one_line_error, tmp_path):
    bad = tmp_path / "experts"
    shutil.copytree(experts_dir(), bad, ignore=shutil.ignore_patterns("hopper", "pong", "enduro", "upndown"))
    model = bad / "mountaincar" / "model.zip"
    model.write_bytes(model.read_bytes()[:-10] + b"0123456789")
    one_line_error(["diagnose", "--experts", str(bad), "--out", str(tmp_path / "r")], "checksum mismatch")
    assert not (tmp_path / "r").exists()


def test_truncated_results_file_is_refused(one_line_error, tmp_path):
    root = tmp_path / "r" / "diagnosis" / "mountaincar"
    root.mkdir(parents=True)
    (root / "broken.parquet").write_bytes(b"PAR1 not really")
    one_line_error(["diagnose", "--out", str(tmp_path / "r")], "not a readable Parquet file")
    one_line_error(["results", "diagnosis", "--out", str(tmp_path / "r")], "not a readable Parquet file")



@pytest.mark.parametrize("env", ["pong", "enduro", "upndown"])
def test_atari_interventions_need_an_expert(one_line_error, tmp_path, env):
    """Interventions over VAE latents start from the game's expert demonstrations: none trained, one line."""
    empty = tmp_path / "experts"
    empty.mkdir()
    argv = ["intervene", "--env", env, "--method", "policy-execution,expert-query,dropout", "--latent-dim", "30",
            "--experts", str(empty), "--out", str(tmp_path / "r")]
    one_line_error(argv, f"no expert for '{env}'")
    assert not (tmp_path / "r").exists()


@pytest.mark.parametrize(
    "argv, match",
    [
        (["--env", "pong", "--method", "dagger"], "dagger cannot run over Atari latents"),
        (["--env", "pong", "--method", "true-graph"], "true-graph cannot run over Atari latents"),  # a VAE's latents have no known graph
        (["--env", "pong", "--method", "policy-execution", "--prior", "disc"], "not available over Atari latents"),
        (["--env", "pong", "--method", "dropout", "--start", "wide"], "use --start standard"),
        (["--env", "mountaincar", "--latent-dim", "30"], "--latent-dim applies to Atari games"),
        (["--env", "mountaincar", "--vae", "size=64"], "--vae applies to Atari games"),
        (["--env", "pong", "--vae", "size=48"], "--vae: a frame view is 32 or 64 pixels square, got 48"),
        (["--env", "pong", "--vae", "latent_dim=50"], "--vae: the number of latents is --latent-dim"),
        (["--env", "pong", "--vae", "decoder=broadcast,beta=much"], "--vae: VAE setting beta: 'much' is not a float"),
        (["--env", "pong", "--vae", "frame_diff=true"], "--vae: the intervention study's VAE reconstructs the two frames as they are"),
        (["--env", "mountaincar", "--demonstrator", "sampled"], "needs an expert with a Gaussian policy"),
        (["--env", "mountaincar", "--representation", "objects"], "--representation applies to Atari games"),
        (["--env", "enduro", "--representation", "objects"], "objects reads Pong's frames; enduro has no reader"),
        (["--env", "upndown", "--representation", "regions"], "regions reads Pong's frames; upndown has no reader"),
        (["--env", "pong", "--representation", "regions", "--vae", "size=64"], "do not apply with --representation regions"),
        (["--env", "pong", "--representation", "regions", "--suspect", "1"], "searched over all four graphs; use --suspect all"),
        (["--env", "pong", "--representation", "objects", "--latent-dim", "8"], "--latent-dim and --vae set the VAE"),
        (["--env", "pong", "--representation", "objects", "--suspect", "paddle"], "objects by name or index"),
        (["--env", "pong", "--suspect", "3"], "VAE latents, which hold no named suspect"),
        (["--env", "mountaincar", "--pool-size", "2000"], "--pool-size applies to Atari games"),
        (["--env", "pong", "--representation", "regions", "--n-demos", "25000", "--pool-size", "20000"], "--pool-size 20000 must hold --n-demos 25000"),
        (["--env", "pong", "--pool-size", "100"], "--pool-size 100 must hold --n-demos"),  # the study's default size
    ],
)
def test_latent_interventions_refuse_what_they_cannot_run(one_line_error, tmp_path, argv, match):
    one_line_error(["intervene", *argv, "--out", str(tmp_path / "r")], match)
    assert not (tmp_path / "r").exists()


def test_stored_interventions_of_two_demonstrators_are_printed_apart(capsys, tmp_path):
    import pyarrow as pa

    from causalcore.data.tables import write_rows

    def rows(demonstrator, reward):
        return [dict(env="hopper", method="dropout", prior="uniform", seed=seed, n_demos=100, n_episodes=0, n_queries=0,
                     reward=reward + seed, graph="1" * 14, graph_hamming=3, demonstrator=demonstrator) for seed in range(2)]

    folder = tmp_path / "interventions" / "hopper"
    write_rows("interventions", rows("greedy", 1000.0), folder / "a.parquet", extra={"demonstrator": pa.string()})
    write_rows("interventions", rows("sampled", 2000.0), folder / "b.parquet", extra={"demonstrator": pa.string()})
    # an earlier run of the same sampled seeds (another config, its own file name): left out
    write_rows("interventions", rows("sampled", 9000.0), folder / "old.parquet", extra={"demonstrator": pa.string()})
    os.utime(folder / "old.parquet", (1_000_000, 1_000_000))
    assert main(["results", "interventions", "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "hopper (greedy demonstrations, 100 samples)" in out and "hopper (sampled demonstrations, 100 samples)" in out
    assert "1000.5 ±" in out and "2000.5 ±" in out  # each protocol's own mean over its two seeds, never pooled
    assert "9000" not in out and "left out: 1 files of earlier runs" in out


def test_stored_searches_under_both_priors_get_a_figure_on_their_common_seeds(capsys, tmp_path):
    from causalcore.data.tables import write_rows

    def rows(prior, seeds):
        return [dict(env="mountaincar", method="policy-execution", prior=prior, seed=seed, n_demos=100, n_episodes=e, n_queries=0,
                     reward=-150.0 + e, graph="110", graph_hamming=0) for seed in seeds for e in range(3)]

    folder = tmp_path / "interventions" / "mountaincar"
    write_rows("interventions", rows("uniform", range(3)), folder / "unif.parquet")
    assert main(["results", "interventions", "--out", str(tmp_path)]) == 0
    assert "uniform vs disc" not in capsys.readouterr().out  # one prior: nothing to pair
    write_rows("interventions", rows("disc", [1, 2, 7]), folder / "disc.parquet")
    assert main(["results", "interventions", "--out", str(tmp_path)]) == 0
    figure = tmp_path / "figures" / "priors_mountaincar_greedy_n100.png"
    assert f"uniform vs disc prior on the same seeds: {figure}" in capsys.readouterr().out
    assert figure.stat().st_size > 0
    # A run with another q(G), the same seeds: its own study (labelled, its own figure), never replacing the first.
    import pyarrow as pa

    labelled = [{**r, "reward": r["reward"] + 1000, "discovery": "latent-w5-l0.5"} for r in rows("disc", [1, 2])]
    write_rows("interventions", labelled, folder / "disc-w5.parquet", extra={"discovery": pa.string()})
    assert main(["results", "interventions", "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "policy-execution  disc" in out and "policy-execution  disc:latent-w5-l0.5" in out and "left out" not in out
    assert "850.0 ±" in out and "-150.0 ±" in out  # each run's own mean at budget 0, never pooled
    assert (tmp_path / "figures" / "priors_mountaincar_greedy_n100_latent-w5-l0.5.png").exists()


def test_stored_diagnoses_of_two_start_distributions_are_printed_apart(capsys, tmp_path):
    from causalcore.data.tables import write_rows

    def rows(start, reward):
        return [dict(env="mountaincar", setting=setting, n_demos=100, seed=seed, train_loss=0.1, test_loss=0.2, reward=reward + seed,
                     reward_std=0.0, expert_reward=-100.0, n_eval_episodes=1, start=start)
                for seed in range(2) for setting in ("original", "confounded")]

    folder = tmp_path / "diagnosis" / "mountaincar"
    write_rows("diagnosis", rows("standard", -120.0), folder / "standard.parquet")
    write_rows("diagnosis", rows("wide", -150.0), folder / "wide.parquet")  # same seeds and sizes, another start
    assert main(["results", "diagnosis", "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "greedy demonstrations, standard start:" in out and "greedy demonstrations, wide start:" in out
    assert "-119.5 ±" in out and "-149.5 ±" in out and "left out" not in out  # both kept, never pooled


def test_early_stopping_flags_set_the_bc_config_and_bad_ones_are_one_line(one_line_error, tmp_path):
    from causalcore.studies.defaults import bc_config
    from flows.cli import build_parser
    from flows.cli.study import bc_overrides

    def config(*flags: str):
        return bc_config("pong", bc_overrides(build_parser().parse_args(["diagnose", "--env", "pong", *flags])))

    assert config("--bc-validation", "0.15", "--bc-patience", "3").validation == 0.15 and config("--bc-patience", "3", "--bc-validation", "0.15").patience == 3
    assert config() == bc_config("pong") and config("--bc-validation", "0").validation is None
    one_line_error(["diagnose", "--bc-validation", "0.7", "--out", str(tmp_path)], "must be a share in [0, 0.5]")
    one_line_error(["diagnose", "--bc-patience", "3", "--out", str(tmp_path)], "set validation too")
    one_line_error(["diagnose", "--bc-validation", "0", "--bc-patience", "3", "--out", str(tmp_path)], "--bc-validation 0 turns early stopping off")


def test_stored_rows_from_before_early_stopping_read_as_their_whole_budget(capsys, tmp_path):
    from causalcore.data.tables import write_rows
    from causalcore.studies.stored import stored_diagnosis
    from tasks.bc import DIAGNOSIS_EXTRA

    before = {k: DIAGNOSIS_EXTRA[k] for k in ("demonstrator", "bc_steps", "bc_epochs")}  # the columns such rows have
    rows = [dict(env="mountaincar", setting=setting, n_demos=100, seed=seed, train_loss=0.1, test_loss=0.2, reward=-120.0 + seed,
                 reward_std=0.0, expert_reward=-100.0, n_eval_episodes=1, start="standard", demonstrator="greedy", bc_steps=7 + 2 * seed, bc_epochs=1.0)
            for seed in range(2) for setting in ("original", "confounded")]
    write_rows("diagnosis", rows, tmp_path / "diagnosis" / "mountaincar" / "old.parquet", extra=before)
    df = stored_diagnosis(tmp_path)
    assert set(df.bc_stopping) == {"fixed budget"} and df.bc_validation_loss.isna().all() and df.bc_validation_episodes.isna().all()
    assert (df.bc_steps_trained == df.bc_steps).all() and (df.bc_best_step == df.bc_steps).all()
    assert main(["results", "diagnosis", "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "BC stopping: fixed budget" in out and "val. loss" not in out
    assert [line.split()[-2:] for line in out.splitlines() if line.startswith("mountaincar")] == [["8", "8"]] * 2  # mean of 7 and 9 steps, trained and kept


# Every command that takes --out, on the cheapest arguments that would otherwise start its flow.
WRITING_COMMANDS = [
    ["demo"],
    ["diagnose", "--sizes", "40", "--seeds", "1", "--eval-episodes", "1", "--bc-steps", "1"],
    ["intervene", "--method", "dropout", "--seeds", "1", "--n-demos", "40", "--eval-episodes", "1"],
    ["mdp", "--resolution", "3"],
    ["mi", "--samples", "50"],
    ["compare"],
    ["results", "interventions"],
    ["serve"],
]


def _read_only_folder(tmp_path):
    """A folder this process cannot write: chmod 0555 (unless root, who writes anyway), else /proc/sys."""
    import tempfile

    folder = tmp_path / "read-only"
    folder.mkdir()
    folder.chmod(0o555)
    for candidate in (folder, "/proc/sys"):
        try:
            with tempfile.TemporaryFile(dir=candidate):
                pass
        except OSError:
            return candidate
    pytest.skip("no read-only folder on this machine")


@pytest.mark.parametrize("argv", WRITING_COMMANDS, ids=lambda a: a[0] + ("-" + a[1] if a[0] == "results" else ""))
@pytest.mark.parametrize("kind", ["file", "read-only folder"])
def test_a_bad_out_is_one_line_before_any_flow_starts(one_line_error, prefect_harness, capsys, tmp_path, monkeypatch, argv, kind):
    if kind == "file":
        out = tmp_path / "results.txt"
        out.write_text("not a folder")
        match = "is a file, not a directory"
    else:
        out = _read_only_folder(tmp_path)
        match = "is not writable"
    started = []
    monkeypatch.setattr("prefect.flows.Flow.__call__", lambda self, *a, **k: started.append(self.name))
    monkeypatch.setattr("prefect.serve", lambda *deployments, **k: started.append("serve"))
    try:
        one_line_error([*argv, "--out", str(out)], match)
    finally:
        if kind != "file" and str(out) != "/proc/sys":
            out.chmod(0o755)
    assert not started, f"{started} started"


def test_a_file_inside_the_out_path_is_named(one_line_error, tmp_path):
    (tmp_path / "plain").write_text("")
    one_line_error(["mdp", "--resolution", "3", "--out", str(tmp_path / "plain" / "results")], "is a file, not a directory")


def test_the_interventions_report_command_parses_back_to_the_run():
    import shlex

    from flows.cli import build_parser
    from flows.intervention import reproduce_command

    command = reproduce_command(
        env="mountaincar", methods=["dropout", "dagger"], seeds=3, budget=7, n_demos=100, prior="disc", start="wide", n_eval_episodes=4,
        out="/data/r", gail_steps=None, gail=None, discovery={"likelihood_weight": 5.0}, latent_dim=None, vae=None, demonstrator="greedy",
    )
    args = build_parser().parse_args(shlex.split(command)[1:])
    assert (args.command, args.method, args.seeds, args.budget, args.n_demos, args.prior) == ("intervene", "dropout,dagger", 3, 7, 100, "disc")
    assert (args.start, args.eval_episodes, args.likelihood_weight, args.demonstrator, args.out) == ("wide", 4, 5.0, "greedy", "/data/r")
    assert args.query_answer is None and "--query-answer" not in command
    # Expert query's answer rule where it is not the environment's own; the search over every graph as --suspect.
    study = dict(env="hopper", methods=["expert-query"], seeds=2, budget=None, n_demos=100, prior="uniform", start="standard",
                 n_eval_episodes=3, out="/r", gail_steps=None, gail=None, discovery=None, latent_dim=None, vae=None, demonstrator="greedy")
    args = build_parser().parse_args(shlex.split(reproduce_command(**study, suspects="all", query_answer="main-effects"))[1:])
    assert (args.query_answer, args.suspect) == ("main-effects", "all")
    assert "--query-answer" not in reproduce_command(**study, suspects="all", query_answer="argmin")
    # The VAE's settings as --vae, read back to the same overrides.
    from causalcore.representation.vae_training import parse_vae_settings

    vae = {"size": 64, "downsample": "max", "decoder": "broadcast", "beta": 0.1, "coord_conv": True}
    command = reproduce_command(env="pong", methods=["dropout"], seeds=2, budget=None, n_demos=100, prior="uniform", start="standard",
                                n_eval_episodes=3, out="/r", gail_steps=None, gail=None, discovery=None, latent_dim=50, vae=vae, demonstrator="greedy")
    args = build_parser().parse_args(shlex.split(command)[1:])
    assert parse_vae_settings(args.vae) == vae and args.latent_dim == 50
    # Pong's object reader as --representation (no VAE flags beside it).
    command = reproduce_command(env="pong", methods=["dropout"], seeds=2, budget=None, n_demos=100, prior="uniform", start="standard",
                                n_eval_episodes=3, out="/r", gail_steps=None, gail=None, discovery=None, latent_dim=None, vae=None,
                                demonstrator="greedy", representation="objects", suspects="score,digit")
    args = build_parser().parse_args(shlex.split(command)[1:])
    assert args.representation == "objects" and args.latent_dim is None and args.vae is None and args.suspect == "score,digit"
    # A setting the CLI has no flag for: the flow call instead.
    assert reproduce_command(env="pong", methods=["dropout"], seeds=2, budget=None, n_demos=100, prior="uniform", start="standard", n_eval_episodes=3,
                             out="/r", gail_steps=None, gail=None, discovery=None, latent_dim=30, vae={"focus_columns": (0.8, 0.9)},
                             demonstrator="greedy").startswith("python -c")
    assert reproduce_command(**{**dict(env="hopper", methods=["gail"], seeds=1, budget=None, n_demos=10, prior="uniform", start="standard",
                                       n_eval_episodes=1, out="/r", gail_steps=100, discovery=None, latent_dim=None, vae=None,
                                       demonstrator="sampled"), "gail": {"lr": 1e-3}}).startswith("python -c")


def test_ccil_intervene_prints_the_refit_beside_the_shared_network(capsys):
    import pandas as pd

    from flows.report import print_interventions

    curve = pd.DataFrame([dict(method="true-graph", prior="uniform", budget=0, n_seeds=2, reward_mean=1000.0, reward_se=50.0,
                               normalized_mean=0.3, normalized_se=0.02, true_graph=1.0)])
    refit = pd.DataFrame([dict(method="true-graph", prior="uniform", n_seeds=2, reward_mean=1000.0, reward_se=50.0,
                               refit_mean=1700.0, refit_se=80.0)])
    print_interventions(dict(levels={"expert": 3000.0}, curve=curve, target=0.5, reach={}, refit=refit))
    out = capsys.readouterr().out
    assert "true-graph         shared   1000.0 ± 50.0   refit   1700.0 ± 80.0" in out
