"""What the CLI prints: the studies' tables (mean ± standard error over seeds) and one-line verdicts, in one place."""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path


def print_diagnosis(summary, verdict) -> None:
    w = max([12, *(len(e) + 2 for e in summary.env)])  # gym:ENV_ID names are long
    budget = "bc_epochs_mean" in summary.columns  # the BC budget, where the rows record it: steps and passes
    trained = "bc_steps_trained_mean" in summary.columns  # the steps it took (early stopping: fewer) and whose weights it kept
    validation = "bc_validation_loss_mean" in summary.columns
    print(f"\n{'env':<{w}}{'setting':<12}{'n_demos':>8}{'seeds':>6}  {'train loss':>15}  {'held-out loss':>15}  {'reward':>15}"
          + (f"  {'BC steps':>9}{'epochs':>8}" if budget else "") + (f"{'trained':>9}{'best':>8}" if trained else "")
          + (f"  {'val. loss':>9}{'val. eps':>9}" if validation else ""))
    for r in summary.itertuples():
        print(
            f"{r.env:<{w}}{r.setting:<12}{int(r.n_demos):>8}{int(r.n_seeds):>6}  "
            f"{r.train_loss_mean:>7.3g} ± {r.train_loss_se:<5.2g}  {r.test_loss_mean:>7.3g} ± {r.test_loss_se:<5.2g}  "
            f"{r.reward_mean:>7.1f} ± {r.reward_se:<5.1f}"
            + (f"  {r.bc_steps_mean:>9.0f}{r.bc_epochs_mean:>8.1f}" if budget else "")
            + (f"{r.bc_steps_trained_mean:>9.0f}{r.bc_best_step_mean:>8.0f}" if trained else "")
            + (f"  {r.bc_validation_loss_mean:>9.3g}{r.bc_validation_episodes_mean:>9.1f}" if validation else "")
        )
    if "bc_stopping" in summary.columns:
        print(f"BC stopping: {' | '.join(sorted(set(summary.bc_stopping)))}" + ("  (BC steps: the most; trained: taken; best: kept)" if trained else "")
              + ("; val. eps: whole training episodes held out to stop on, 0 where a contiguous tail was" if validation else ""))
    if len(verdict):
        paired = "paired_gap" in verdict.columns
        print("\ncausal confusion (confounded reward more than 2 standard errors below original; standard errors combined"
              + ("; and the gap paired by seed, with the seeds that score lower confounded):" if paired else "):"))
        for v in verdict.itertuples():
            print(f"  n={int(v.n_demos):>6}: gap {v.reward_gap:6.1f} ± {v.gap_se:4.1f}  {'YES' if v.confused else 'no '}"
                  + (f"   paired {v.paired_gap:6.1f} ± {v.paired_se:4.1f}  {'YES' if v.confused_paired else 'no '}  "
                     f"lower on {v.seeds_lower:.0f} of {v.paired_seeds:.0f} seeds" if paired and v.paired_seeds == v.paired_seeds else "")
                  + ("" if v.test_loss_no_worse else "  (but its held-out loss is worse)"))


def print_expert_score(score) -> None:
    """The expert's normalized score against a random policy; a weak expert gets a one-line warning (stderr)."""
    print(f"\n{score.report()}")
    if score.warning():
        print(score.warning(), file=sys.stderr)


def print_stored_interventions(root: Path, df, refs) -> None:
    """Reward per method and budget, mean ± standard error over seeds, from the stored rows (``df``: interventions,
    ``refs``: their BC references); where a study ran under two priors, their figure on the seeds both ran."""
    from causalcore.data.paths import safe_name
    from causalcore.plots.figures import prior_figure, save_figure
    from causalcore.studies.curves import curves, paired_by_prior
    from causalcore.studies.stored import STUDY_COLUMNS, study_levels
    from flows.intervention import true_graph_text
    from flows.shared import protocol_text, suspects_text

    print_stale(df, "runs of the same seeds")
    for (name, demonstrator, protocol, n_demos, suspects, answer, representation, pool), part in df.groupby(["env", *STUDY_COLUMNS]):
        levels = study_levels(root, refs, name, demonstrator, n_demos, protocol, representation, int(pool))
        drawn = f", the first of {int(pool)}-sample draws" if pool else ""
        print(f"\n{name} ({demonstrator} demonstrations{protocol_text(protocol)}, {n_demos} samples{drawn}{suspects_text(suspects, answer)}): "
              f"{', '.join(f'{k} {v:.1f}' for k, v in levels.items())}")
        width = max(9, part.prior.str.len().max() + 2)
        print(f"{'method':<18}{'prior':<{width}}{'budget':>8}{'seeds':>6}  {'reward':>16}  true graph")
        for r in curves(part, random=float("nan"), expert=float("nan")).itertuples():
            print(f"{r.method:<18}{r.prior:<{width}}{r.budget:>8.0f}{int(r.n_seeds):>6}  {r.reward_mean:>8.1f} ± {r.reward_se:<5.1f}  {true_graph_text(r.true_graph):>6}")
        for learned in sorted(set(part.prior) - {"uniform"}):
            paired = paired_by_prior(part, learned)
            if len(paired):  # unif- vs disc-intervention on the seeds both ran
                fig = prior_figure(curves(paired, random=float("nan"), expert=float("nan")), levels, title=name)
                label = learned.partition(":")[2]
                path = save_figure(fig, root / "figures" / f"priors_{safe_name(name)}_{demonstrator}_n{n_demos}{'_' + label if label else ''}.png")
                print(f"uniform vs {learned} prior on the same seeds: {path}")


def print_stale(df, what: str) -> None:
    """The count of files that a newer run of the same key replaced (``read_table(latest=...)``)."""
    if df.attrs["stale_files"]:
        print(f"(left out: {df.attrs['stale_files']} files of earlier {what})")


def print_stored_diagnosis(df) -> None:
    """``ccil results diagnosis``: one table per demonstrator, start distribution, protocol and imitator view, never pooled."""
    from causalcore.studies.diagnosis import confusion_verdict, diagnosis_summary
    from causalcore.studies.stored import DIAGNOSIS_STUDY
    from flows.shared import imitator_view_text, protocol_text

    print_stale(df, "runs of the same seeds")
    for (demonstrator, start, protocol, view), part in df.groupby(DIAGNOSIS_STUDY):
        summary = diagnosis_summary(part)
        print(f"\n{demonstrator} demonstrations, {start} start{protocol_text(protocol)}{imitator_view_text(view)}:")
        print_diagnosis(summary, confusion_verdict(summary, part))


def print_interventions(result: dict) -> None:
    from flows.intervention import true_graph_text  # "—" over Atari latents and for DAgger, GAIL

    levels = result["levels"]
    print("\nreference levels: " + ", ".join(f"{k} {v:.1f}" for k, v in levels.items()))
    print(f"\n{'method':<18}{'budget':>7}{'seeds':>6}  {'reward':>16}  {'normalized':>13}  true graph")
    for r in result["curve"].itertuples():
        print(f"{r.method:<18}{int(r.budget):>7}{int(r.n_seeds):>6}  {r.reward_mean:>8.1f} ± {r.reward_se:<5.1f}  "
              f"{r.normalized_mean:>5.2f} ± {r.normalized_se:<4.2f}  {true_graph_text(r.true_graph):>7}")
    print(f"\nbudget to reach 95% of original BC's normalized score ({result['target']:.2f}) with the true graph:")
    for method, b in result["reach"].items():
        unit = " environment steps" if method.startswith("gail") else ""
        print(f"  {method:<18} {'not within the budget' if b != b else f'{int(b)}{unit}'}")
    refit = result.get("refit")
    if refit is not None and len(refit):
        print("\nfinal answers: the shared network's reward (above) and a fresh BC refitted on each seed's graph:")
        for r in refit.itertuples():
            print(f"  {r.method:<18} shared {r.reward_mean:>8.1f} ± {r.reward_se:<6.1f} refit {r.refit_mean:>8.1f} ± {r.refit_se:.1f}")
    if result.get("discovery"):
        print("\nvariational causal discovery (mean ± standard error over seeds):")
        for line in result["discovery"]:
            print(f"  {line}")


def print_one_imitator(mdp, alpha: float, beta: float) -> int:
    from causalcore.envs.confusing_mdp import evaluate

    metrics = evaluate(mdp, alpha, beta)
    print(f"imitator sigmoid({alpha:g} P + {beta:g} L), flip probability {mdp.flip_prob:g}, exact stationary values:")
    print(f"  demo accuracy      {100 * float(metrics.demo_accuracy):.4f}%")
    print(f"  roll-out accuracy  {100 * float(metrics.rollout_accuracy):.4f}%")
    print(f"  reward per step    {float(metrics.reward):.4f}")
    return 0


def print_mdp_results(grid) -> None:
    """``ccil results mdp``: the stored grid at a few landmark imitators (nearest grid point), its worst, its confused share."""
    from causalcore.envs.confusing_mdp import CONFUSED_DEMO_MIN, CONFUSED_ROLLOUT_MAX
    from causalcore.studies.mdp_grid import confused_share, landmark_rows

    n_alpha, n_beta = grid.alpha.nunique(), grid.beta.nunique()
    print(f"confusing MDP grid: {len(grid)} imitators ({n_alpha} x {n_beta}), "
          f"alpha in [{grid.alpha.min():g}, {grid.alpha.max():g}], beta in [{grid.beta.min():g}, {grid.beta.max():g}]")
    print(f"\n{'imitator':<26}{'alpha':>8}{'beta':>8}{'demo acc.':>11}{'roll-out acc.':>15}{'reward/step':>13}")
    for r in landmark_rows(grid).itertuples():
        print(f"{r.imitator:<26}{r.alpha:>8.2f}{r.beta:>8.2f}{100 * r.demo_accuracy:>10.2f}%{100 * r.rollout_accuracy:>14.2f}%{r.reward:>13.3f}")
    print(f"\ncausally confused (demo accuracy >= {100 * CONFUSED_DEMO_MIN:g}%, roll-out accuracy <= "
          f"{100 * CONFUSED_ROLLOUT_MAX:g}%): {100 * confused_share(grid):.1f}% of the grid")


def print_mi_table(env: str, rows: list[dict]) -> None:
    from causalcore.representation.mutual_information import THESIS_TABLE_4_1

    thesis = env == "mountaincar"
    header = f"\n{'variable':<16}{'cause':<8}{'I(X;A) bits':>13}{'I(X;A|S_t-1,A_t-1) bits':>26}"
    print(header + (f"{'thesis I(X;A)':>16}{'thesis cond.':>14}" if thesis else ""))
    for r in rows:
        mi, cmi = (round(v, 3) + 0.0 for v in (r["mi"], r["conditional_mi"]))  # + 0.0: no "-0.000"
        line = f"{r['variable']:<16}{'yes' if r['is_cause'] else 'no':<8}{mi:>13.3f}{cmi:>26.3f}"
        if thesis and r["variable"] in THESIS_TABLE_4_1:
            thesis_mi, thesis_cmi = THESIS_TABLE_4_1[r["variable"]]
            line += f"{thesis_mi:>16.3f}{thesis_cmi:>14.3f}"
        print(line)


def print_stored_probes(root: Path, df) -> None:
    """``ccil results probes``: one line per probed representation (newest file per key), and one figure per game comparing them."""
    from causalcore.data.paths import safe_name
    from causalcore.plots.figures import save_figure
    from causalcore.plots.probes import probe_figure
    from causalcore.representation.probes import probe_summary, summary_text

    print_stale(df, "probes of the same representations")
    for name, part in df.groupby("env"):
        print(f"\n{name}:")
        for line in probe_summary(part).to_dict(orient="records"):
            print(f"- {summary_text(line)}")
        path = save_figure(probe_figure(part, title=name), root / "figures" / f"probes_{safe_name(name)}_compared.png")
        print(f"figure: {path}")


def print_markdown_written(written: Path) -> None:
    """``ccil results markdown``: what the document holds, and figures beside it that it no longer shows."""
    import re

    from flows.results_document import FIGURES

    folder = written.parent / FIGURES
    shown = set(re.findall(r"\]\(" + re.escape(FIGURES.as_posix()) + r"/([^)]+)\)", written.read_text()))
    print(f"{written}: {len(written.read_text().splitlines())} lines, {len(shown)} figures in {folder}")
    unused = sorted(p.name for p in folder.glob("*.png") if p.name not in shown)
    if unused:  # left by an earlier document; removing files is the user's call
        print(f"not shown by the document (delete them if no longer wanted): {', '.join(unused)}")


def print_rows_copied(action: str, source: Path, target: Path, done) -> None:
    """``ccil results archive`` / ``restore``: what was copied from ``source`` to ``target``, and what was not (``flows.rows_archive.Copied``)."""
    if action == "archive":
        print(f"archived the row tables of {source} in {target}: {len(done.copied) + len(done.unchanged)} files, {done.bytes:,} bytes "
              f"({len(done.copied)} copied, {len(done.unchanged)} unchanged, {len(done.removed)} removed: gone from {source})")
        print_some("removed", done.removed)
        return
    print(f"restored {len(done.copied)} row files ({done.bytes:,} bytes) from {source} into {target}; "
          f"skipped {len(done.skipped)} already there (left as they are)")
    print_some("skipped", done.skipped)


def print_some(verb: str, names: list[str], shown: int = 10) -> None:
    """The first ``shown`` of ``names``, one a line, and how many more."""
    for name in names[:shown]:
        print(f"  {verb} {name}")
    if len(names) > shown:
        print(f"  ... and {len(names) - shown} more")


def print_wall_time(seconds: float) -> None:
    print(f"wall time: {seconds:.1f} s")


def print_diagnosis_run(result: dict, out: str, env: str, seconds: float) -> None:
    """``ccil diagnose``: the summary, its verdict, the expert's score, where the figure and the table are."""
    from causalcore.data.paths import safe_name

    print_diagnosis(result["summary"], result["verdict"])
    print_expert_score(result["expert_score"])
    print(f"\nfigure: {result['figure']}\ntable:  {Path(out) / 'diagnosis' / safe_name(env)}")
    print_wall_time(seconds)


def print_recorded_diagnosis(result: dict, seconds: float) -> None:
    """``ccil diagnose --demos``: the summary over the recording, its verdict, where the figure and the table are."""
    print(f"suspects (left out of the original setting): {', '.join(result['suspects'])}")
    print_diagnosis(result["summary"], result["verdict"])
    print(f"\nfigure: {result['figure']}\ntable:  {result['table']}")
    print_wall_time(seconds)


def print_recorded_interventions(result: dict, seconds: float) -> None:
    """``ccil intervene --demos``: each method's final answer, its reward and the variables its graph keeps, by name."""
    print(f"variables: {', '.join(result['variables'])}")
    print(f"{'method':<18}{'budget':>7}{'seeds':>6}  {'reward':>16}  {'refit reward':>16}  variables kept (seeds)")
    for r in result["answers"].itertuples():
        refit = "—" if math.isnan(r.refit_mean) else f"{r.refit_mean:.1f} ± {r.refit_se:<6.1f}"
        print(f"{r.method:<18}{r.budget:>7}{r.n_seeds:>6}  {r.reward_mean:>8.1f} ± {r.reward_se:<6.1f}  {refit:>16}  {r.kept}")
    print("\nreward: the graph-conditional policy acting with the answer; refit reward: a fresh BC on the variables it keeps")
    if len(result["refits"]):  # the imitators to keep: a policy (.pt) per seed and answer, beside its row
        print(f"refits: {Path(result['refits'].model_path.iloc[0]).parent}")
    print(f"table:  {result['table']}")
    print_wall_time(seconds)


def print_demo(result: dict, out: str, seconds: float) -> None:
    """``ccil demo``: the diagnosis, then the intervention study's curve (thinned: `ccil results interventions` prints all)."""
    diagnosed, intervened = result["diagnosis"], result["intervention"]
    print("\n== Diagnosis: behavioural cloning in the original and confounded settings (Fig 3.3) ==")
    print_diagnosis(diagnosed["summary"], diagnosed["verdict"])
    print_expert_score(diagnosed["expert_score"])
    print("\n== The fix: targeted intervention on the confounded setting (chapter 4) ==")
    print_interventions({**intervened, "curve": thinned(intervened["curve"], 6)})
    print(f"\nfigures: {', '.join([str(diagnosed['figure']), *intervened['figures']])}")
    print(f"tables:  {Path(out) / 'diagnosis' / 'mountaincar'}, {Path(out) / 'interventions' / 'mountaincar'}")
    print_wall_time(seconds)


def thinned(curve, rows_per_method: int):
    """Each method's curve at most ``rows_per_method`` evenly spaced budgets, its first and last among them."""
    import numpy as np

    keep = []
    for _, c in curve.groupby("method", sort=False):
        picks = np.unique(np.round(np.linspace(0, len(c) - 1, min(len(c), rows_per_method))).astype(int))
        keep.extend(c.index[picks])
    return curve.loc[keep]


def print_intervention_run(result: dict, seconds: float) -> None:
    print_interventions(result)
    print(f"\nfigures: {', '.join(result['figures'])}")
    print_wall_time(seconds)


def print_mdp_run(result: dict, seconds: float) -> None:
    """``ccil mdp``: the landmark imitators of the grid, where its table and figures are."""
    print(f"\n{'imitator':<22}{'demo accuracy':>15}{'roll-out accuracy':>19}{'reward/step':>13}")
    for r in result["summary"]:
        print(f"{r['imitator']:<22}{100 * r['demo_accuracy']:>14.2f}%{100 * r['rollout_accuracy']:>18.2f}%{r['reward']:>13.3f}")
    print(f"\ntable:   {result['grid']} ({result['rows']} imitators)")
    for figure in result["figures"]:
        print(f"figure:  {figure}")
    print_wall_time(seconds)


def print_mi_run(env: str, demonstrator: str, n_samples: int, k: int, rows: list[dict], table: Path, seconds: float) -> None:
    counted = rows[0].get("k") is None  # an Atari game's previous action: counted, not estimated by k-NN
    print(f"\n{env}, {demonstrator} demonstrations ({n_samples} samples{', counted' if counted else f', k = {k}'}):")
    print_mi_table(env, rows)
    for r in rows if counted else ():
        print(f"\nH(A) {r['action_entropy']:.3f} bits; the action repeats the previous one at {r['repeat']:.3f} of steps; "
              f"the previous action alone is right {r['prev_accuracy']:.3f} of the time, the most frequent action {r['prior_accuracy']:.3f}")
    print(f"\ntable:  {table}")
    print_wall_time(seconds)


def print_reliance_run(env: str, rows: list[dict], table: Path, seconds: float) -> None:
    """One line per confounded imitator: its held-out accuracy with the true and a swapped digit, and how it follows."""
    print(f"\n{env}: each confounded imitator's greedy action with the previous action's digit swapped on held-out states")
    print(f"{'samples':>8} {'seed':>4} {'original acc':>12} {'acc, true digit':>15} {'acc, swapped':>12} {'follows swapped':>15} "
          f"{'expert does':>11} {'flips':>6}")
    for r in sorted(rows, key=lambda r: (r["n_demos"], r["seed"])):
        print(f"{r['n_demos']:>8,} {r['seed']:>4} {r['original_accuracy']:>12.3f} {r['accuracy']:>15.3f} {r['accuracy_swapped']:>12.3f} "
              f"{r['follows_swapped']:>15.3f} {r['expert_follows_swapped']:>11.3f} {r['flips']:>6.3f}")
    print(f"\ntable:  {table}")
    print_wall_time(seconds)


def print_comparison(result: dict, seconds: float) -> None:
    print()
    print(result["markdown"])
    print(f"\n{result['found']} of {result['methods']} methods found; table: {result['parquet']}, {result['markdown_path']}")
    print_wall_time(seconds)


def print_training_plan(env: str, config) -> None:
    print(f"{env}: {config.algo} for {config.steps} steps, hyperparameters: {config.source}")


def print_expert_trained(entry: dict) -> None:
    keys = ("env", "algo", "steps", "seed", "hyperparams_source", "eval_return_mean", "eval_return_std")
    print(json.dumps({k: entry[k] for k in keys}, indent=2))


def print_snapshot(env: str, source: Path, path: Path, num_timesteps: int) -> None:
    print(f"{env}: {source} -> {path} ({num_timesteps} steps, {path.stat().st_size / 1e6:.1f} MB); "
          f"commit it so that `ccil expert train --env {env}` resumes from it on another machine")


def print_expert_eval(env: str, start: str, returns, n: int) -> None:
    print(f"{env} expert ({start} start): return {returns.mean():.1f} ± {returns.std():.1f} (std over {n} episodes)")


def print_server_banner(host: str, port: int) -> None:
    print(f"Prefect UI and API on http://{host}:{port}; in another shell:\n"
          f"  export PREFECT_API_URL=http://{host}:{port}/api\n  ccil serve", flush=True)


def print_serving(deployments: list, url: str) -> None:
    names = ", ".join(d.name for d in deployments)
    print(f"serving {len(deployments)} deployments against {url}: {names} (Ctrl-C stops; schedules pause on shutdown)", flush=True)


def warn(message: str) -> None:
    """A line on stderr that does not stop the command."""
    print(message, file=sys.stderr)


def print_error(message: str) -> None:
    """The one line of a refused command (exit 2) or an interrupted one."""
    print(f"ccil: {message}", file=sys.stderr)
