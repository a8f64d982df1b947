"""What the CLI prints: the studies' tables (mean ± standard error over seeds) and one-line verdicts, in one place."""

from __future__ import annotations

import sys
from pathlib import Path

from flows.cli import (
    UsageError,
)


def print_diagnosis(summary, verdict) -> None:
    w = max([12, *(len(e) + 2 for e in summary.env)])  # gym:ENV_ID names are long
    print(f"\n{'env':<{w}}{'setting':<12}{'n_demos':>8}{'seeds':>6}  {'train loss':>15}  {'held-out loss':>15}  {'reward':>15}")
    for r in summary.itertuples():
        print(
            f"{r.env:<{w}}{r.setting:<12}{int(r.n_demos):>8}{int(r.n_seeds):>6}  "
            f"{r.train_loss_mean:>7.3g} ± {r.train_loss_se:<5.2g}  {r.test_loss_mean:>7.3g} ± {r.test_loss_se:<5.2g}  "
            f"{r.reward_mean:>7.1f} ± {r.reward_se:<5.1f}"
        )
    if len(verdict):
        print("\ncausal confusion (confounded reward more than 2 standard errors below original):")
        for v in verdict.itertuples():
            print(f"  n={int(v.n_demos):>6}: gap {v.reward_gap:6.1f} ± {v.gap_se:4.1f}  {'YES' if v.confused else 'no'}"
                  f"{'' if v.test_loss_no_worse else '  (but its held-out loss is worse)'}")


def print_expert_score(score) -> None:
    """The expert's normalized score against a random policy; a weak expert gets a one-line warning (stderr)."""
    print(f"\n{score.report()}")
    if score.warning():
        print(score.warning(), file=sys.stderr)


def print_stored_interventions(root: Path, env: str | None) -> int:
    """Reward per method and budget, mean ± standard error over seeds, from the stored rows."""
    from causalcore.data.paths import safe_name
    from causalcore.plots.figures import prior_figure, save_figure
    from causalcore.studies.curves import curves, paired_by_prior
    from causalcore.studies.stored import reference_levels, stored_diagnosis, stored_interventions
    from flows.intervention import true_graph_text

    df = stored_interventions(root, env)  # the newest run of each seed; runs of different q(G) apart
    if df.empty:
        raise UsageError(f"no intervention rows under {root}; run `ccil intervene` first")
    refs = stored_diagnosis(root, env, folder="references")
    if df.attrs["stale_files"]:
        print(f"(left out: {df.attrs['stale_files']} files of earlier runs of the same seeds)")
    for (name, demonstrator, n_demos), part in df.groupby(["env", "demonstrator", "n_demos"]):
        levels = reference_levels(refs, name, demonstrator, n_demos)
        print(f"\n{name} ({demonstrator} demonstrations, {n_demos} samples): {', '.join(f'{k} {v:.1f}' for k, v in levels.items())}")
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
    return 0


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


def print_mdp_results(root: str | Path) -> None:
    """``ccil results mdp``: the stored grid at a few landmark imitators (nearest grid point), its worst, its confused share."""
    from causalcore.data.tables import read_table
    from causalcore.envs.confusing_mdp import CONFUSED_DEMO_MIN, CONFUSED_ROLLOUT_MAX
    from causalcore.studies.mdp_grid import confused_share, landmark_rows

    root = Path(root)
    grid = read_table("confusing_mdp", root / "confusing_mdp")
    if grid.empty:
        raise UsageError(f"no confusing_mdp grid under {root}; run `ccil mdp --out {root}` first")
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




