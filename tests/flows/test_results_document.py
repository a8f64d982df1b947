"""`ccil results markdown`: the results document from a tiny stored study, its numbers checked against the rows."""

from __future__ import annotations

import json

import numpy as np
import pyarrow as pa
import pyarrow.parquet  # noqa: F401 (pa.parquet)
import pytest

from causalcore.data.paths import experts_dir
from causalcore.data.tables import write_rows
from causalcore.envs.confusing_mdp import CONFUSED_DEMO_MIN, CONFUSED_ROLLOUT_MAX
from flows.cli import main

SIZES, SEEDS = (40, 80), 3
PNG = b"\x89PNG\r\n\x1a\n" + bytes(range(256))  # any bytes: the document copies figures, it does not read them


def mean_se(values) -> str:
    values = np.asarray(values, dtype=float)
    return f"{values.mean():.1f} ± {values.std(ddof=1) / np.sqrt(len(values)):.1f}"


@pytest.fixture
def study(tmp_path):
    """A tiny stored study: the diagnosis, an intervention study with its references, Table 4.1, the MDP grid."""
    root, rng = tmp_path / "results", np.random.default_rng(7)
    diagnosis = []
    for setting in ("original", "confounded"):
        for n in SIZES:
            for seed in range(SEEDS):
                row = dict(env="mountaincar", setting=setting, n_demos=n, seed=seed, train_loss=float(rng.uniform(0.01, 0.1)),
                           test_loss=float(rng.uniform(0.05, 0.5)), reward=float(rng.uniform(-200, -100) - (30 if setting == "confounded" else 0)),
                           reward_std=1.0, expert_reward=-104.25, n_eval_episodes=5, start="standard", demonstrator="greedy")
                diagnosis.append(row)
                write_rows("diagnosis", [row], root / "diagnosis" / "mountaincar" / f"{setting}-n{n}-seed{seed}-t.parquet", extra={"demonstrator": pa.string()})
                if n == 80:
                    write_rows("diagnosis", [{**row, "reward": row["reward"] + 1}], root / "references" / "mountaincar" / f"{setting}-n80-seed{seed}-t.parquet",
                               extra={"demonstrator": pa.string()})
    interventions = []
    for seed in range(SEEDS):
        rows = [dict(env="mountaincar", method="dropout", prior="uniform", seed=seed, n_demos=80, n_episodes=0, n_queries=0,
                     reward=float(rng.uniform(-150, -100)), graph="111", graph_hamming=1, demonstrator="greedy", discovery="")]
        rows += [dict(env="mountaincar", method="policy-execution", prior="uniform", seed=seed, n_demos=80, n_episodes=e, n_queries=0,
                      reward=float(rng.uniform(-200, -100)), graph="110" if e == 2 or seed else "011", graph_hamming=0 if e == 2 or seed else 2,
                      demonstrator="greedy", discovery="") for e in range(3)]
        interventions += rows
        for method in ("dropout", "policy-execution"):
            write_rows("interventions", [r for r in rows if r["method"] == method], root / "interventions" / "mountaincar" / f"{method}-uniform-n80-seed{seed}-t.parquet",
                       extra={"demonstrator": pa.string(), "discovery": pa.string()})
    mi = [dict(env="mountaincar", variable=v, is_cause=v != "prev_action", mi=float(rng.uniform(0, 1)), conditional_mi=float(rng.uniform(-0.01, 0.01)),
               demonstrator="greedy", n_samples=600, k=3) for v in ("position", "velocity", "prev_action")]
    write_rows("mutual_information", mi, root / "mutual_information" / "mountaincar.parquet",
               extra={"demonstrator": pa.string(), "n_samples": pa.int64(), "k": pa.int64()})
    grid = [dict(alpha=a, beta=b, demo_accuracy=float(rng.uniform(0.5, 1)), rollout_accuracy=float(rng.uniform(0, 1)), reward=float(rng.uniform(-1, 0)))
            for a in (-10.0, 0.0, 10.0) for b in (-10.0, 0.0, 10.0)]
    write_rows("confusing_mdp", grid, root / "confusing_mdp" / "grid.parquet")
    probes = pa.Table.from_pylist([dict(env="pong", representation="vae-30", target="ball_x", r2=float(rng.uniform(0, 1)), seed=s) for s in range(2)])
    (root / "probes" / "pong").mkdir(parents=True)
    pa.parquet.write_table(probes, root / "probes" / "pong" / "vae.parquet")
    (root / "figures").mkdir()
    (root / "figures" / "fig_3_3_mountaincar.png").write_bytes(PNG)
    return root, diagnosis, interventions, mi, grid, probes.to_pylist()


def test_the_document_holds_every_stored_study_computed_from_its_rows(study, tmp_path):
    root, diagnosis, interventions, mi, grid, probes = study
    doc = tmp_path / "RESULTS.md"
    assert main(["results", "markdown", "--out", str(root), "--to", str(doc)]) == 0
    text = doc.read_text()

    # The diagnosis: mean ± standard error over seeds per setting and size, and the verdict per size.
    for setting in ("original", "confounded"):
        for n in SIZES:
            rewards = [r["reward"] for r in diagnosis if r["setting"] == setting and r["n_demos"] == n]
            assert f"| {setting} | {n} | {SEEDS} |" in text and f"| {mean_se(rewards)} |" in text
    for n in SIZES:
        o, c = ([r["reward"] for r in diagnosis if r["setting"] == s and r["n_demos"] == n] for s in ("original", "confounded"))
        se = np.hypot(np.std(o, ddof=1) / np.sqrt(SEEDS), np.std(c, ddof=1) / np.sqrt(SEEDS))
        gap = np.mean(o) - np.mean(c)
        assert f"| {n} | {gap:.1f} ± {se:.1f} | {'yes' if gap > 2 * se else 'no'} |" in text
    assert "ccil diagnose --env mountaincar --sizes 40,80 --seeds 3 --start standard --eval-episodes 5 --bc-steps 500 --demonstrator greedy --out results" in text
    assert "Expert, on the same evaluation: -104.2." in text  # -104.25 to one decimal (round half to even)

    # The intervention study: reward per method and budget; the share of seeds on the true graph.
    for e in range(3):
        part = [r for r in interventions if r["method"] == "policy-execution" and r["n_episodes"] == e]
        share = np.mean([r["graph_hamming"] == 0 for r in part])
        assert f"| policy-execution | uniform | {e} | {SEEDS} | {mean_se([r['reward'] for r in part])} | {share:.0%} |" in text
    refs = {s: np.mean([r["reward"] + 1 for r in diagnosis if r["setting"] == s and r["n_demos"] == 80]) for s in ("original", "confounded")}
    assert f"expert -104.2, BC original {refs['original']:.1f}, BC confounded {refs['confounded']:.1f}" in text
    assert "ccil intervene --env mountaincar --method dropout,policy-execution --seeds 3 --n-demos 80 --prior uniform --start standard --eval-episodes 5" in text
    assert "ccil compare --env mountaincar --out results" in text
    # Its figure is drawn from those rows (the study has no query budget: no query figure).
    drawn = tmp_path / "docs" / "figures" / "interventions_mountaincar_greedy_n80_n_episodes_uniform.png"
    assert f"](docs/figures/{drawn.name})" in text and drawn.read_bytes().startswith(PNG[:8])
    assert "n_queries_uniform.png" not in text

    # Table 4.1, with the thesis beside it, and the command with the stored sample count and k.
    for r in mi:
        assert f"| `{r['variable']}` | {'yes' if r['is_cause'] else 'no'} | {r['mi']:.3f} | {round(r['conditional_mi'], 3) + 0.0:.3f} |" in text
    assert "ccil mi --env mountaincar --samples 600 --k 3 --demonstrator greedy --out results" in text

    # The MDP grid: its share of confused imitators and its worst imitator.
    share = np.mean([g["demo_accuracy"] >= CONFUSED_DEMO_MIN and g["rollout_accuracy"] <= CONFUSED_ROLLOUT_MAX for g in grid])
    assert f"{100 * share:.1f}% of the grid" in text
    worst = min(grid, key=lambda g: g["reward"])
    assert f"| worst reward on the grid | {worst['alpha']:.2f} | {worst['beta']:.2f} |" in text and "ccil mdp --resolution 3 --range 10 --out results" in text

    # The probes of a representation, where stored: R² over seeds.
    r2 = np.array([p["r2"] for p in probes])
    assert f"| pong | vae-30 | `ball_x` | 2 | {r2.mean():.2f} ± {r2.std(ddof=1) / np.sqrt(2):.2f} |" in text

    # The experts, from the manifest.
    manifest = json.loads((experts_dir() / "manifest.json").read_text())
    for env, entry in manifest.items():
        assert f"| `{env}` | `{entry['gym_id']}` | {entry['algo']} | {entry['steps']:,} |" in text

    # Figures copied beside the document, linked relatively; absent studies say what produces them.
    assert "](docs/figures/fig_3_3_mountaincar.png)" in text and (tmp_path / "docs" / "figures" / "fig_3_3_mountaincar.png").read_bytes() == PNG
    assert "- hopper: `ccil diagnose --env hopper`" in text and "- pong: `ccil intervene --env pong`" in text
    assert "- hopper: `ccil mi --env hopper`" in text and "- mountaincar: `ccil mi" not in text
    assert str(tmp_path) not in text  # commands name the root relative to the document


def test_regenerating_from_the_same_rows_gives_the_identical_file(study, tmp_path):
    root = study[0]
    doc = tmp_path / "RESULTS.md"
    assert main(["results", "markdown", "--out", str(root), "--to", str(doc)]) == 0
    first = doc.read_bytes()
    assert main(["results", "markdown", "--out", str(root), "--to", str(doc)]) == 0
    assert doc.read_bytes() == first
    figure = tmp_path / "docs" / "figures" / "interventions_mountaincar_greedy_n80_n_episodes_uniform.png"
    drawn = figure.read_bytes()
    assert main(["results", "markdown", "--out", str(root), "--to", str(doc)]) == 0
    assert figure.read_bytes() == drawn


def test_a_root_restored_from_its_rows_gives_the_same_document(study, tmp_path):
    """A bare machine: the root gone, its rows restored. The flows' figures are not rows: the copies beside the document stand in."""
    import shutil

    root = study[0]
    doc = tmp_path / "RESULTS.md"
    assert main(["results", "markdown", "--out", str(root), "--to", str(doc)]) == 0
    first = doc.read_text()
    assert "(docs/figures/fig_3_3_mountaincar.png)" in first
    assert main(["results", "archive", "--out", str(root), "--to", str(tmp_path / "rows")]) == 0
    shutil.rmtree(root)
    assert main(["results", "restore", "--from", str(tmp_path / "rows"), "--out", str(root)]) == 0
    assert not (root / "figures").exists()
    assert main(["results", "markdown", "--out", str(root), "--to", str(doc)]) == 0
    assert doc.read_text() == first
    assert (tmp_path / "docs" / "figures" / "fig_3_3_mountaincar.png").read_bytes() == PNG
    elsewhere = tmp_path / "elsewhere" / "RESULTS.md"  # no copies beside this one: the flow's figure is left out
    elsewhere.parent.mkdir()
    assert main(["results", "markdown", "--out", str(root), "--to", str(elsewhere)]) == 0
    assert "fig_3_3_mountaincar.png" not in elsewhere.read_text()
    assert "interventions_mountaincar_greedy_n80_n_episodes_uniform.png" in elsewhere.read_text()  # drawn from the rows


def test_an_empty_root_names_the_command_of_every_study(tmp_path):
    (tmp_path / "results").mkdir()
    doc = tmp_path / "RESULTS.md"
    assert main(["results", "markdown", "--out", str(tmp_path / "results"), "--to", str(doc)]) == 0
    text = doc.read_text()
    for command in ("ccil mdp", "ccil diagnose --env mountaincar", "ccil mi --env mountaincar", "ccil intervene --env hopper"):
        assert f"`{command}`" in text, command
    assert "| setting |" not in text and "![" not in text


def test_an_atari_games_previous_action_row_sits_beside_what_its_frames_leave_unexplained(tmp_path):
    root = tmp_path / "results"
    counted = dict(env="pong", variable="prev_action", is_cause=False, mi=0.55, conditional_mi=0.0, demonstrator="greedy",
                   n_samples=50000, k=None, action_entropy=2.3, repeat=0.59, prev_accuracy=0.575, prior_accuracy=0.305)
    extra = {"demonstrator": pa.string(), "n_samples": pa.int64(), "k": pa.int64(), **dict.fromkeys(
        ("action_entropy", "repeat", "prev_accuracy", "prior_accuracy"), pa.float64())}
    write_rows("mutual_information", [counted], root / "mutual_information" / "pong.parquet", extra=extra)
    losses = {10000: (0.9, 1.1), 50000: (0.04, 0.05)}  # nats, two seeds each
    for n, pair in losses.items():
        for seed, loss in enumerate(pair):
            row = dict(env="pong", setting="original", n_demos=n, seed=seed, train_loss=0.01, test_loss=loss, reward=0.0, reward_std=1.0,
                       expert_reward=18.4, n_eval_episodes=2, start="standard", demonstrator="greedy")
            write_rows("diagnosis", [row], root / "diagnosis" / "pong" / f"original-n{n}-seed{seed}-t.parquet", extra={"demonstrator": pa.string()})
    doc = tmp_path / "RESULTS.md"
    assert main(["results", "markdown", "--out", str(root), "--to", str(doc)]) == 0
    text = doc.read_text()
    assert "ccil mi --env pong --samples 50000 --demonstrator greedy --out results" in text  # counted: no --k
    assert "| 2.300 | 0.550 | 0.590 | 0.575 | 0.305 |" in text
    bits = {n: np.mean(pair) / np.log(2) for n, pair in losses.items()}
    assert f"at most {bits[10000]:.3f} bits at 10,000 samples, {bits[50000]:.3f} bits at 50,000 samples" in text


def test_a_games_digit_reliance_sits_under_its_diagnosis_mean_and_se_over_seeds(tmp_path):
    root = tmp_path / "results"
    for seed, reward in enumerate((5.0, 7.0)):
        for setting in ("original", "confounded"):
            row = dict(env="pong", setting=setting, n_demos=50000, seed=seed, train_loss=0.01, test_loss=0.04, reward=reward, reward_std=1.0,
                       expert_reward=18.4, n_eval_episodes=2, start="standard", demonstrator="greedy")
            write_rows("diagnosis", [row], root / "diagnosis" / "pong" / f"{setting}-n50000-seed{seed}-t.parquet", extra={"demonstrator": pa.string()})
    rows = [dict(env="pong", n_demos=50000, seed=seed, accuracy=acc, accuracy_swapped=swapped, follows_swapped=0.2, expert_follows_swapped=0.09,
                 flips=flips, original_accuracy=0.98, n_states=2000) for seed, (acc, swapped, flips) in enumerate(((0.99, 0.70, 0.30), (0.97, 0.76, 0.20)))]
    write_rows("reliance", rows, root / "reliance" / "pong.parquet")
    doc = tmp_path / "RESULTS.md"
    assert main(["results", "markdown", "--out", str(root), "--to", str(doc)]) == 0
    text = doc.read_text()
    assert "ccil reliance --env pong --states 2000 --out results" in text
    # Two seeds: standard errors 0.01 (accuracy), 0.03 (swapped) and 0.05 (flips); one original accuracy, no spread.
    assert "| 50,000 | 2 | 0.980 ± 0.000 | 0.980 ± 0.010 | 0.730 ± 0.030 | 0.200 ± 0.000 | 0.250 ± 0.050 | 0.090 |" in text
    assert text.index("| 50,000 | 2 | 0.980 ± 0.000 |") > text.index("### pong: greedy demonstrations")  # under its diagnosis


def test_bad_input_is_one_line_and_writes_nothing(tmp_path, capsys):
    doc = tmp_path / "RESULTS.md"
    assert main(["results", "markdown", "--out", str(tmp_path / "missing"), "--to", str(doc)]) == 2
    assert main(["results", "markdown", "--out", str(tmp_path), "--to", str(doc), "--env", "hopper"]) == 2
    assert main(["results", "diagnosis", "--out", str(tmp_path), "--to", str(doc)]) == 2
    assert main(["results", "markdown", "--out", str(tmp_path), "--to", str(tmp_path)]) == 2
    errors = capsys.readouterr().err.strip().splitlines()
    assert len(errors) == 4 and all(line.startswith("ccil: error: ") for line in errors)
    assert not doc.exists() and not (tmp_path / "docs").exists()


def test_the_hand_written_docs_hold_no_measurement_and_results_md_links_resolve():
    """Measurements live in RESULTS.md, generated; the README and the protocols say how, not how much."""
    import re

    from causalcore.data.paths import PROJECT_ROOT

    for name in ("README.md", "docs/protocols.md", "docs/results_preface.md"):
        typed = re.findall(r"\d\s*±\s*\d", (PROJECT_ROOT / name).read_text())
        assert not typed, f"{name}: measurements typed by hand ({typed[:3]}); RESULTS.md is generated"
    results = PROJECT_ROOT / "RESULTS.md"
    text = results.read_text()
    assert text.startswith("# Results\n\nGenerated by `ccil results markdown --out results` ")
    for link in re.findall(r"\]\(([^)#]+)\)", text):
        assert (results.parent / link).is_file(), f"RESULTS.md links {link}, which is not in the checkout"


def test_the_readme_command_table_names_every_subcommand():
    """Every `ccil` subcommand (and every `ccil results` table) has a row in the README's table."""
    import argparse
    import re

    from causalcore.data.paths import PROJECT_ROOT
    from flows.cli import build_parser

    readme = (PROJECT_ROOT / "README.md").read_text()
    section = readme[readme.index("## The command line"):]
    rows = "\n".join(line for line in section[: section.index("\n## ", 1)].splitlines() if line.startswith("| `ccil "))
    sub = next(a for a in build_parser()._actions if isinstance(a, argparse._SubParsersAction))
    for name, parser in sub.choices.items():
        nested = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
        names = [f"{name} {child}" for child in nested[0].choices] if nested else [name]
        for command in names:
            assert re.search(rf"`ccil {command}\b", rows), f"README's command table lacks `ccil {command}`"
    results = next(a for a in sub.choices["results"]._actions if a.dest == "table")
    for table in results.choices:
        assert re.search(rf"`ccil results [^`]*\b{table}\b", rows), f"README's command table lacks `ccil results {table}`"


def test_each_search_shows_its_final_answers_shared_and_refitted():
    import pandas as pd

    from flows.results_document import refit_lines

    # Two seeds of expert query, its last budget per seed the final answer; a refit per seed and graph.
    rows = pd.DataFrame([
        dict(method="expert-query", prior="uniform", seed=0, n_demos=80, n_episodes=10, n_queries=5, graph="110", reward=-150.0),
        dict(method="expert-query", prior="uniform", seed=0, n_demos=80, n_episodes=10, n_queries=20, graph="110", reward=-120.0),
        dict(method="expert-query", prior="uniform", seed=1, n_demos=80, n_episodes=10, n_queries=20, graph="111", reward=-140.0),
        dict(method="dagger", prior="uniform", seed=0, n_demos=80, n_episodes=1, n_queries=30, graph="", reward=-105.0),
    ])
    refits = pd.DataFrame([dict(seed=0, n_demos=80, graph="110", reward=-110.0), dict(seed=1, n_demos=80, graph="111", reward=-170.0),
                           dict(seed=1, n_demos=80, graph="110", reward=-100.0)])
    lines = refit_lines(rows, refits)
    # By hand: shared -120 and -140 (mean -130, s.e. 10); refits -110 and -170 (mean -140, s.e. 30). DAgger answers with no graph.
    assert "| expert-query | uniform | 2 | -130.0 ± 10.0 | -140.0 ± 30.0 |" in lines
    assert not any("dagger" in line for line in lines)
    assert refit_lines(rows, refits.iloc[:0]) == []  # no refit stored: no table


def test_a_game_diagnosed_on_two_imitator_views_gets_two_studies_each_with_its_command_reliance_and_paired_gap(tmp_path):
    import shlex

    from flows.cli import build_parser

    root = tmp_path / "results"
    extra = {"demonstrator": pa.string(), "imitator_view": pa.string()}
    rewards = {"": ((5.0, 7.0), (5.0, 7.0)), "32max": ((10.0, 16.0), (6.0, 13.0))}  # (original, confounded) per seed
    for view, (original, confounded) in rewards.items():
        for setting, values in (("original", original), ("confounded", confounded)):
            for seed, reward in enumerate(values):
                row = dict(env="pong", setting=setting, n_demos=50000, seed=seed, train_loss=0.01, test_loss=0.04, reward=reward, reward_std=1.0,
                           expert_reward=18.4, n_eval_episodes=2, start="standard", demonstrator="greedy", imitator_view=view)
                tag = f"-view{view}" if view else ""
                write_rows("diagnosis", [row], root / "diagnosis" / "pong" / f"{setting}-n50000-seed{seed}{tag}-t.parquet", extra=extra)
        reliance = [dict(env="pong", n_demos=50000, seed=seed, accuracy=0.9, accuracy_swapped=0.8 if view else 0.5, follows_swapped=0.2,
                         expert_follows_swapped=0.09, flips=0.1, original_accuracy=0.98, n_states=2000, imitator_view=view) for seed in range(2)]
        write_rows("reliance", reliance, root / "reliance" / f"pong{'-view' + view if view else ''}.parquet", extra={"imitator_view": pa.string()})
    doc = tmp_path / "RESULTS.md"
    assert main(["results", "markdown", "--out", str(root), "--to", str(doc)]) == 0
    text = doc.read_text()
    own, pooled = text.index("### pong: greedy demonstrations, standard start\n"), text.index("### pong: greedy demonstrations, standard start, imitator on 32x32 max frames")
    assert own < pooled
    # Gaps 4 and 3 on seeds 10 and 16 apart: 3.5 with standard errors 3.0 and 3.5 combined, 0.5 paired.
    assert "| 50,000 | 3.5 ± 4.6 | no | 3.5 ± 0.5 | yes | 2 of 2 | no worse |" in text[pooled:]
    assert "| 50,000 | 0.0 ± 1.4 | no | 0.0 ± 0.0 | no | 0 of 2 | no worse |" in text[own:pooled]  # equal per seed: no spread paired
    command = next(line for line in text.splitlines() if line.startswith("ccil diagnose --env pong") and "--imitator-view 32max" in line)
    assert build_parser().parse_args(shlex.split(command)[1:]).imitator_view == "32max"
    assert "ccil reliance --env pong --states 2000 --imitator-view 32max --out results" in text
    assert "| 50,000 | 2 | 0.980 ± 0.000 | 0.900 ± 0.000 | 0.800 ± 0.000 |" in text and "| 50,000 | 2 | 0.980 ± 0.000 | 0.900 ± 0.000 | 0.500 ± 0.000 |" in text
