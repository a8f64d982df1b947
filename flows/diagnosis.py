"""The diagnosis study (thesis chapter 3, Fig 3.3) as a Prefect flow.

expert -> demonstrations (one pool per seed, one held-out set) -> behavioural
cloning per setting x size x seed -> diagnosis table -> figure and artifacts.
"""

from __future__ import annotations

from pathlib import Path

from prefect import flow
from prefect.artifacts import (
    create_markdown_artifact,
    create_progress_artifact,
    create_table_artifact,
    update_progress_artifact,
)
from prefect.futures import as_completed
from tqdm import tqdm

from causalcore.data import seeds
from causalcore.data.collection import check_demonstrator
from causalcore.data.expert_score import ExpertScore, score_expert
from causalcore.data.paths import experts_dir as default_experts_dir
from causalcore.data.paths import safe_name
from causalcore.envs.environments import SETTINGS, get_spec
from causalcore.plots.figures import diagnosis_figure, save_figure
from causalcore.studies.defaults import bc_config, default_demonstrator
from causalcore.studies.diagnosis import (
    DiagnosisConfig,
    confusion_verdict,
    diagnosis_summary,
    imitator_view_name,
)
from flows.reliance import STATES as RELIANCE_STATES
from flows.reliance import reliance_flow
from flows.shared import (
    artifact_key,
    bc_flags,
    demos_path,
    expert_sha,
    figure_markdown,
    imitator_view_text,
    recorded_tag,
    view_tag,
)
from tasks.bc import clone_and_score_task, reusable_row
from tasks.cache import short_hash, under
from tasks.demos import generate_demos
from tasks.experts import evaluate_expert, evaluate_random, verify_expert

HELD_OUT_SEED = seeds.HELD_OUT  # the held-out demonstrations come from their own episodes


def run_name() -> str:
    """What a run is: diagnosis-mountaincar-standard-n300-1000-3000-5seeds."""
    from prefect.runtime import flow_run

    p = flow_run.parameters
    sizes = "-".join(str(n) for n in p.get("sizes", (300, 1000, 3000)))
    return f"diagnosis-{p.get('env', 'mountaincar')}-{p.get('start', 'standard')}-n{sizes}-{p.get('seeds', 5)}seeds"


@flow(name="diagnosis", flow_run_name=run_name, log_prints=True)
def diagnosis_flow(
    env: str = "mountaincar",
    sizes: list[int] = (300, 1000, 3000),
    seeds: int = 5,
    start: str = "standard",
    n_eval_episodes: int = 50,
    n_test: int = 5000,
    bc: dict | None = None,
    out: str = "results",
    experts: str | None = None,
    demonstrator: str | None = None,
    imitator_view: str | None = None,
    reuse_rows: bool = False,
) -> dict:
    """Clone imitators from the expert in the original and confounded settings; write the table and Fig 3.3.

    ``demonstrator``: "greedy" or "sampled" expert actions in the demonstrations (default per env, causalcore.data.collection).
    ``imitator_view`` (Atari): the frames the imitators learn from and play on, "32max" for max-pooled 32x32 frames
    (default: their own, area-averaged; causalcore.envs.frame_views). The demonstrations store them beside their own.
    ``reuse_rows``: a cell whose row is already under ``out``, written by this code with this config, is read back,
    not recomputed (tasks.bc.reusable_row): a sweep resumes on a new machine from rows put back by
    ``ccil results restore``. Its imitator is not archived, so the reliance study covers the cells computed here.
    """
    config, demonstrator = diagnosis_config(env, sizes, seeds, start, n_eval_episodes, n_test, bc, demonstrator)
    view = imitator_view_name(env, imitator_view)
    stored_view = view or None  # what the demonstration files store beside the imitator's own frames
    root = Path(out)
    experts_path = str(default_experts_dir(experts))
    demos_task, expert_eval_task, random_eval_task, clone_task = under(root, generate_demos, evaluate_expert, evaluate_random, clone_and_score_task)

    # 1. The expert, verified against its checksum, its reward under the same evaluation, and
    #    its normalized score against a random policy on the same episodes (a weak expert is said so).
    entry = verify_expert(env, experts_path)
    sha = expert_sha(entry)
    expert_reward = expert_eval_task(env, experts_path, sha, n_eval_episodes, HELD_OUT_SEED, start)["mean"]
    expert_score = score_expert(env, expert_reward, random_eval_task(env, n_eval_episodes, HELD_OUT_SEED, start))

    # 2. Demonstrations: a held-out set and one training pool per seed (sizes are nested prefixes).
    def demonstrations(role: str, seed: int, n: int):
        path = demos_path(root, env, start, role, seed, n, sha, demonstrator, view=stored_view)
        return demos_task.submit(env, role, n, seed, start, experts_path, sha, path, demonstrator, view=stored_view)

    test_future = demonstrations("test", HELD_OUT_SEED, n_test)
    pools = {}  # a seed's pool is only drawn for the cells that run

    # 3. One imitator per setting, size and seed; each writes its own row.
    config_hash = short_hash(config.bc, n_eval_episodes, n_test, start, sha, *recorded_tag(demonstrator, env), *((view,) if view else ()))
    futures, rows = [], []
    for seed in range(seeds):
        for n in config.sizes:
            for setting in SETTINGS:
                row_path = root / "diagnosis" / safe_name(env) / f"{setting}-n{n}-seed{seed}{view_tag(view)}-{config_hash}.parquet"
                if reuse_rows and (row := reusable_row(row_path)) is not None:
                    rows.append(row)
                    continue
                if seed not in pools:
                    pools[seed] = demonstrations("train", seed, max(config.sizes))
                futures.append(
                    clone_task.submit(
                        env, setting, n, seed, pools[seed], test_future, bc=config.bc, n_eval_episodes=n_eval_episodes, start=start,
                        expert_reward=expert_reward, row_path=str(row_path), demonstrator=demonstrator, imitator_view=view,
                    )
                )
    if rows:
        print(f"diagnosis {env}: {len(rows)} of {len(rows) + len(futures)} cells read back from their stored rows (reuse_rows)")
    rows += finished_rows(env, futures)

    # 4. The table, read back from Parquet, its summary and its figure.
    import pandas as pd

    df = pd.DataFrame(rows).sort_values(["setting", "n_demos", "seed"]).reset_index(drop=True)
    summary = diagnosis_summary(df)
    verdict = confusion_verdict(summary, df)
    figure = save_figure(diagnosis_figure(df, title=env + imitator_view_text(view)), root / "figures" / diagnosis_figure_name(env, view))
    publish(env, summary, verdict, figure, config, root, demonstrator, expert_score, view)
    if get_spec(env).state == "image":
        # Does the confounded imitator act on the digit? Over every stored imitator of the game in these frames (these included).
        reliance_flow(env=env, n_states=min(n_test, RELIANCE_STATES), out=out, experts=experts, test_path=test_future.result(), imitator_view=view)
    return {"rows": len(df), "figure": str(figure), "summary": summary, "verdict": verdict, "expert_score": expert_score}


def finished_rows(env: str, futures: list) -> list[dict]:
    """The rows of the imitators trained here, as they finish: in the UI a progress artifact, in a terminal a bar
    (tqdm draws nothing when stderr is not a terminal)."""
    progress = create_progress_artifact(0.0, key=artifact_key("diagnosis", env, "progress"), description=f"diagnosis {env}: imitators trained")
    rows = []
    with tqdm(total=len(futures), desc=f"diagnosis {env}", unit="imitator", disable=None) as bar:
        for done, future in enumerate(as_completed(futures), start=1):
            rows.append(future.result())
            update_progress_artifact(progress, 100.0 * done / len(futures))
            bar.update()
    if not futures:  # every cell read back from its row
        update_progress_artifact(progress, 100.0)
    return rows


def diagnosis_figure_name(env: str, view: str = "") -> str:
    """Fig 3.3's file for one game and imitator view (fig_3_3_pong.png, fig_3_3_pong_32max.png)."""
    return f"fig_3_3_{safe_name(env)}{'_' + view if view else ''}.png"


def diagnosis_config(
    env: str, sizes, seeds: int, start: str, n_eval_episodes: int, n_test: int = DiagnosisConfig.n_test,
    bc: dict | None = None, demonstrator: str | None = None,
) -> tuple[DiagnosisConfig, str]:
    """The sweep's config and its demonstrator, checked once, here: the flow builds them with it, and
    ``ccil diagnose`` calls it before any flow starts."""
    spec = get_spec(env)
    if spec.state == "image" and start != "standard":
        raise ValueError(f"{spec.name}: Atari games start with random no-ops only; use --start standard")
    config = DiagnosisConfig(
        env=env, sizes=tuple(int(n) for n in sizes), seeds=seeds, start=start,
        n_eval_episodes=n_eval_episodes, n_test=n_test, bc=bc_config(env, bc),
    )
    return config, check_demonstrator(demonstrator or default_demonstrator(env), env)


def publish(
    env: str, summary, verdict, figure: Path, config: DiagnosisConfig, root: Path, demonstrator: str, expert_score: ExpertScore,
    view: str = "",
) -> None:
    """The summary as a table artifact, the figure and the command as markdown (``view``: the imitators' frames, "" their own)."""
    table = [
        {
            "setting": r.setting,
            "n_demos": int(r.n_demos),
            "seeds": int(r.n_seeds),
            "train_loss": f"{r.train_loss_mean:.3f} ± {r.train_loss_se:.3f}",
            "test_loss": f"{r.test_loss_mean:.3f} ± {r.test_loss_se:.3f}",
            "reward": f"{r.reward_mean:.1f} ± {r.reward_se:.1f}",
            **({"bc_budget": f"{r.bc_steps_mean:.0f} steps, {r.bc_epochs_mean:.1f} epochs"} if "bc_epochs_mean" in summary.columns else {}),
            **({"bc_trained": f"{r.bc_steps_trained_mean:.0f} steps, best {r.bc_best_step_mean:.0f}"} if "bc_steps_trained_mean" in summary.columns else {}),
            **({"bc_stopping": r.bc_stopping} if "bc_stopping" in summary.columns else {}),
        }
        for r in summary.itertuples()
    ]
    frames = imitator_view_text(view)
    key = (env, view) if view else (env,)
    create_table_artifact(table, key=artifact_key("diagnosis", *key), description=f"Diagnosis of {env}{frames}: mean ± standard error over seeds")
    confused = ", ".join(str(int(v.n_demos)) for v in verdict.itertuples() if v.confused) or "none"
    paired = ", ".join(str(int(v.n_demos)) for v in verdict.itertuples() if v.confused_paired) or "none"
    create_markdown_artifact(
        f"# Diagnosis: {env} ({demonstrator} demonstrations{frames})\n\n{figure_markdown(figure, 'Fig 3.3')}"
        f"Table: `{root / 'diagnosis' / safe_name(env)}`\n\n"
        f"Sizes where the confounded reward is more than two standard errors below the original: **{confused}** "
        f"(paired by seed: **{paired}**)\n\n"
        f"{expert_score.report()}\n\n{'**' + expert_score.warning() + '**' if expert_score.warning() else ''}\n\n"
        f"Reproduce: `{reproduce_command(env, config, root, demonstrator, view)}`\n",
        key=artifact_key("diagnosis", *key, "report"),
    )


def reproduce_command(env: str, config: DiagnosisConfig, root: Path, demonstrator: str = "greedy", view: str = "") -> str:
    """The ``ccil diagnose`` command of this run, or the flow call where the CLI has no flag for a setting."""
    sizes = ",".join(str(n) for n in config.sizes)
    bc = config.bc
    flagged = ("steps", "epochs", "validation", "eval_every", "patience")  # what `ccil diagnose`'s --bc-* flags set
    default_bc = bc_config(env, {name: getattr(bc, name) for name in flagged})
    if config.n_test == DiagnosisConfig.n_test and bc == default_bc and (bc.epochs or not bc_config(env).epochs):
        return (f"ccil diagnose --env {env} --sizes {sizes} --seeds {config.seeds} --start {config.start} "
                f"--eval-episodes {config.n_eval_episodes}{bc_flags(env, bc)} --demonstrator {demonstrator}"
                f"{' --imitator-view ' + view if view else ''} --out {root}")
    return (f"python -c \"from flows.diagnosis import diagnosis_flow; diagnosis_flow(env={env!r}, sizes={list(config.sizes)}, "
            f"seeds={config.seeds}, start={config.start!r}, n_eval_episodes={config.n_eval_episodes}, n_test={config.n_test}, "
            f"bc={bc.to_dict()!r}, out={str(root)!r}, demonstrator={demonstrator!r}{f', imitator_view={view!r}' if view else ''})\"")

