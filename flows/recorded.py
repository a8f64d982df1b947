"""The diagnosis and the fix on a user's own recorded demonstrations, as Prefect flows.

recorded file (checked, hashed) -> behavioural cloning on all variables (confounded) and on all but the
suspects (original) per size x seed -> diagnosis table and Fig 3.3; and -> the graph-conditional policy
over the user's variables -> policy execution and dropout (and, given an expert model, expert query and
DAgger) -> interventions table, each answer naming the variables its graph keeps.

Everything is stored under ``ROOT/recorded/``, apart from the built-in studies' tables (never pooled).
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path

import pandas as pd
from prefect import flow
from prefect.artifacts import create_markdown_artifact, create_table_artifact
from prefect.futures import as_completed

from causalcore.data.experts import load_model_file, sha256
from causalcore.data.paths import safe_name
from causalcore.data.recorded import read_recorded
from causalcore.data.tables import SCHEMAS
from causalcore.data.variables import Variables, parse_variables
from causalcore.envs.environments import SETTINGS, env_source_digest, get_spec
from causalcore.imitation.bc import BCConfig
from causalcore.plots.figures import diagnosis_figure, save_figure
from causalcore.studies.defaults import bc_config, study_defaults
from causalcore.studies.diagnosis import confusion_verdict, diagnosis_summary
from causalcore.studies.final_answers import final_answers, final_rows, refit_summary
from causalcore.studies.methods import BY_NAME
from causalcore.studies.statistics import summarize
from flows.shared import artifact_key, bc_flags, figure_markdown
from tasks.cache import short_hash, under
from tasks.recorded import (
    clone_and_score_recorded_task,
    refit_recorded_graph,
    train_recorded_graph_policy,
)
from tasks.recorded_rows import recorded_intervention_rows

# What runs on a recording: the methods that need no expert, and with --expert those that query it.
WITHOUT_EXPERT = ("policy-execution", "dropout")
WITH_EXPERT = ("expert-query", "dagger")
RECORDED_METHODS = WITHOUT_EXPERT + WITH_EXPERT


@dataclass(frozen=True)
class Recording:
    """A checked recording: the file, its hash, its variables, how many training samples it holds."""

    path: str
    sha: str
    variables: Variables
    n_train: int
    env_source: str


def check_recording(env: str, demos: str, variables: str | None) -> Recording:
    """The file read and checked against ``env`` (the one place: ``causalcore.data.recorded``), its variables parsed."""
    if get_spec(env).state != "vector":
        raise ValueError(f"--demos: {env} has image states; recorded demonstrations are vector observations (gym:ENV_ID or gym:MODULE:ENV_ID)")
    recording = read_recorded(demos, env)
    names = parse_variables(variables, recording.obs.shape[1])
    return Recording(str(demos), recording.sha256, names, recording.n_train, env_source_digest(env))


def recorded_diagnosis_config(env: str, demos: str, variables: str | None, suspects, sizes=None) -> tuple[Recording, tuple[int, ...], list[int]]:
    """The recording, the suspects' indices and the sizes, checked once, here (``ccil diagnose`` calls it before any flow starts)."""
    recording = check_recording(env, demos, variables)
    if suspects is None:
        raise ValueError("--demos needs --suspect: the variables you suspect are effects of the expert's actions (names or indices)")
    chosen = recording.variables.suspects(suspects if isinstance(suspects, str) else [str(s) for s in suspects])
    sizes = [int(n) for n in sizes] if sizes else default_sizes(recording.n_train)
    if any(n <= 0 for n in sizes):
        raise ValueError(f"dataset sizes must be positive integers, got {sizes}")
    if max(sizes) > recording.n_train:
        raise ValueError(f"--sizes: {max(sizes)} samples asked, {demos} holds {recording.n_train} training samples (outside held_out)")
    return recording, chosen, sizes


def default_sizes(n_train: int) -> list[int]:
    return sorted({max(1, n_train // 10), max(1, n_train // 3), n_train})


@flow(name="recorded-diagnosis", flow_run_name="diagnosis-recorded-{env}", log_prints=True)
def recorded_diagnosis_flow(
    env: str, demos: str, suspects: list[str], variables: str | None = None, sizes: list[int] | None = None, seeds: int = 3,
    n_eval_episodes: int = 50, bc: dict | None = None, out: str = "results",
) -> dict:
    """Clone imitators on all variables (confounded) and on all but ``suspects`` (original); write the table and Fig 3.3."""
    recording, chosen, sizes = recorded_diagnosis_config(env, demos, variables, suspects, sizes)
    if seeds <= 0 or n_eval_episodes <= 0:
        raise ValueError("seeds and n_eval_episodes must be positive")
    config, root = bc_config(env, bc), Path(out)
    (clone_task,) = under(root, clone_and_score_recorded_task)
    tag = short_hash(config, n_eval_episodes, recording.sha, recording.variables.spec(), list(chosen), recording.env_source)
    folder = root / "recorded" / "diagnosis" / safe_name(env)
    futures = [
        clone_task.submit(
            env, setting, n, seed, recording.path, demos_sha=recording.sha, env_source=recording.env_source,
            variables=recording.variables.spec(), suspects=list(chosen), bc=config, n_eval_episodes=n_eval_episodes,
            row_path=str(folder / f"{setting}-n{n}-seed{seed}-{tag}.parquet"),
        )
        for seed in range(seeds) for n in sizes for setting in SETTINGS
    ]
    df = pd.DataFrame([f.result() for f in as_completed(futures)]).sort_values(["setting", "n_demos", "seed"]).reset_index(drop=True)
    summary, names = diagnosis_summary(df), [recording.variables.names[i] for i in chosen]
    verdict = confusion_verdict(summary)
    figure = save_figure(diagnosis_figure(df, title=f"{env}: suspects {', '.join(names)}"), root / "figures" / f"fig_3_3_{safe_name(env)}_recorded.png")
    command = diagnosis_command(env, demos, recording.variables, names, sizes, seeds, n_eval_episodes, config, root)
    create_table_artifact(summary.round(4).to_dict("records"), key=artifact_key("recorded-diagnosis", env),
                          description=f"Diagnosis of {env} on {Path(demos).name}: mean and standard error over seeds")
    create_markdown_artifact(f"# Diagnosis: {env}, recorded demonstrations\n\nSuspects: {', '.join(names)}\n\n"
                             f"{figure_markdown(figure, 'Fig 3.3')}Reproduce: `{command}`\n", key=artifact_key("recorded-diagnosis", env, "report"))
    return {"rows": len(df), "summary": summary, "verdict": verdict, "figure": str(figure), "table": str(folder), "suspects": names,
            "command": command}


def diagnosis_command(env, demos, variables: Variables, suspects, sizes, seeds, n_eval, bc: BCConfig, root) -> str:
    named = "" if variables.unnamed() else f' --variables "{variables.spec()}"'
    return (f"ccil diagnose --env {env} --demos {demos}{named} --suspect {','.join(suspects)} --sizes {','.join(map(str, sizes))} "
            f"--seeds {seeds} --eval-episodes {n_eval}{bc_flags(env, bc)} --out {root}")


def check_recorded_study(env: str, demos: str, variables: str | None, methods: list[str], expert: str | None,
                         n_demos: int | None = None) -> tuple[Recording, int, str | None]:
    """The recording, the training samples and the expert model's hash, checked once, here (``ccil intervene`` calls it first)."""
    recording = check_recording(env, demos, variables)
    unknown = [m for m in methods if m not in RECORDED_METHODS]
    if unknown:
        raise ValueError(f"on recorded demonstrations the methods are {', '.join(RECORDED_METHODS)} (the last two with --expert), not {', '.join(unknown)}")
    needing = [m for m in methods if BY_NAME[m].needs_expert]
    if needing and expert is None:
        raise ValueError(f"{', '.join(needing)} ask the expert: give --expert PATH (a stable-baselines3 model of {env}), or use {', '.join(WITHOUT_EXPERT)}")
    expert_sha = None
    if expert is not None:
        load_model_file(expert, env)
        expert_sha = sha256(expert)
    n = recording.n_train if n_demos is None else int(n_demos)
    if not 0 < n <= recording.n_train:
        raise ValueError(f"--n-demos: {n} samples asked, {demos} holds {recording.n_train} training samples (outside held_out)")
    if len(recording.variables.names) > 14 and "expert-query" in methods:
        raise ValueError("expert query over a recording enumerates the graphs: at most 14 variables (group dimensions with --variables)")
    return recording, n, expert_sha


@flow(name="recorded-interventions", flow_run_name="interventions-recorded-{env}", log_prints=True)
def recorded_intervention_flow(
    env: str, demos: str, variables: str | None = None, methods: list[str] = WITHOUT_EXPERT, seeds: int = 3, budget: int | None = None,
    n_demos: int | None = None, n_eval_episodes: int = 20, expert: str | None = None, out: str = "results",
) -> dict:
    """The graph-conditional policy over the user's variables, and each method's answer: its reward and the variables it keeps."""
    recording, n_demos, expert_sha = check_recorded_study(env, demos, variables, list(methods), expert, n_demos)
    if seeds <= 0 or n_eval_episodes <= 0 or not methods:
        raise ValueError("seeds and n_eval_episodes must be positive, and at least one method given")
    defaults, root = study_defaults(env, budget), Path(out)
    bc = bc_config(env)
    graph_bc = replace(bc, **defaults["graph_bc"])  # every graph at once needs more capacity and steps
    policy_task, rows_task, refit_task = under(root, train_recorded_graph_policy, recorded_intervention_rows, refit_recorded_graph)
    spec, common = recording.variables.spec(), dict(demos_sha=recording.sha, env_source=recording.env_source)
    model_tag = short_hash(graph_bc, recording.sha, spec, recording.env_source)
    tag = short_hash(bc, graph_bc, defaults["budget"], n_eval_episodes, recording.sha, spec, recording.env_source, expert_sha)
    futures = []
    for seed in range(seeds):
        model_path = root / "recorded" / "models" / safe_name(env) / f"graph-policy-n{n_demos}-seed{seed}-{model_tag}.pt"
        policy = policy_task.submit(env, n_demos, seed, recording.path, **common, variables=spec, bc=graph_bc, model_path=str(model_path))
        futures += [
            rows_task.submit(env, method, seed, n_demos, policy, recording.path, **common, variables=spec, expert_path=expert,
                             expert_sha=expert_sha, budget=defaults["budget"], bc=bc, n_eval_episodes=n_eval_episodes,
                             row_path=str(root / "recorded" / "interventions" / safe_name(env) / f"{method}-n{n_demos}-seed{seed}-{tag}.parquet"))
            for method in methods
        ]
    df = pd.DataFrame([row for f in as_completed(futures) for row in f.result()])
    refit_tag = short_hash(bc, n_eval_episodes, recording.sha, spec, recording.env_source)  # no budget, no graph network
    refit_futures = [  # the imitator a user keeps: a fresh BC on each seed's final answer
        refit_task.submit(env, n_demos, int(a.seed), a.graph, recording.path, **common, variables=spec, bc=bc, n_eval_episodes=n_eval_episodes,
                          row_path=str(root / "recorded" / "refits" / safe_name(env) / f"n{n_demos}-seed{int(a.seed)}-{a.graph}-{refit_tag}.parquet"))
        for a in final_answers(df)[["seed", "graph"]].drop_duplicates().itertuples()
    ]
    refits = pd.DataFrame([f.result() for f in refit_futures], columns=[*SCHEMAS["refits"].names, "kept", "model_path"])
    answers = answer_summary(df, refits)
    command = intervention_command(env, demos, recording.variables, list(methods), seeds, budget, n_demos, n_eval_episodes, expert, root)
    create_table_artifact(answers.to_dict("records"), key=artifact_key("recorded-interventions", env),
                          description=f"Interventions on {env} from {Path(demos).name}: each method's final answer over seeds")
    create_markdown_artifact(f"# Interventions: {env}, recorded demonstrations\n\nReproduce: `{command}`\n", key=artifact_key("recorded-interventions", env, "report"))
    return {"rows": len(df), "answers": answers, "table": str(root / "recorded" / "interventions" / safe_name(env)), "command": command,
            "variables": list(recording.variables.names), "refits": refits}


def answer_summary(df: pd.DataFrame, refits: pd.DataFrame | None = None) -> pd.DataFrame:
    """Per method: the reward of its answer at its final budget (mean, standard error over seeds), the variables
    kept, by seed count, and with ``refits`` (the refits rows) the refit's reward on those answers (NaN where
    the answer is a policy, or a seed's refit is missing)."""
    last = final_rows(df)
    summary = summarize(last, ["method"], ["reward"])
    kept = last.groupby("method").kept.agg(lambda k: "; ".join(f"{v or '(a policy)'} ×{c}" for v, c in k.value_counts().items()))
    budget = last.groupby("method").apply(lambda p: int(max(p.n_episodes.max(), p.n_queries.max())), include_groups=False)
    summary = summary.assign(kept=summary.method.map(kept), budget=summary.method.map(budget), refit_mean=float("nan"), refit_se=float("nan"))
    if refits is not None:
        refit = refit_summary(df, refits).set_index("method")
        summary = summary.assign(refit_mean=summary.method.map(refit.refit_mean), refit_se=summary.method.map(refit.refit_se))
    return summary[["method", "budget", "n_seeds", "reward_mean", "reward_se", "refit_mean", "refit_se", "kept"]]


def intervention_command(env, demos, variables: Variables, methods, seeds, budget, n_demos, n_eval, expert, root) -> str:
    named = "" if variables.unnamed() else f' --variables "{variables.spec()}"'
    extra = (f" --budget {budget}" if budget else "") + (f" --expert {expert}" if expert else "")
    return (f"ccil intervene --env {env} --demos {demos}{named} --method {','.join(methods)} --seeds {seeds} --n-demos {n_demos} "
            f"--eval-episodes {n_eval}{extra} --out {root}")
