"""Core subcommands: demo, diagnose, expert train|snapshot|eval, results."""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

from flows.api_server import prefect_api
from flows.cli import (
    CHECKPOINTS,
    DEMONSTRATOR,
    EXPERTS,
    OUT,
    START,
    STUDY,
    UsageError,
    _Parser,
    check_results_root,
    positive_int,
    positive_int_list,
)
from flows.report import print_diagnosis, print_expert_score, print_stored_interventions
from flows.runners import check_task_runner


def register(sub: argparse._SubParsersAction) -> None:
    demo = sub.add_parser("demo", parents=STUDY, help="MountainCar: the diagnosis and the intervention study, on the embedded default (what `make demo` runs)")
    demo.set_defaults(handler=run_demo)

    diag = sub.add_parser("diagnose", parents=[*STUDY, START, DEMONSTRATOR], help="the diagnosis sweep (Fig 3.3) for one environment")
    diag.add_argument("--env", default="mountaincar", help="mountaincar, hopper, pong, enduro, upndown or gym:ENV_ID")
    diag.add_argument("--sizes", type=positive_int_list, default=None, help="comma-separated dataset sizes (samples)")
    diag.add_argument("--seeds", type=int, default=None, help="number of seeds (default per environment)")
    diag.add_argument("--eval-episodes", type=positive_int, default=50, help="evaluation episodes per imitator")
    diag.add_argument("--bc-steps", type=positive_int, default=None, help="gradient steps of behavioural cloning")
    diag.set_defaults(handler=run_diagnose)

    expert = sub.add_parser("expert", help="train or evaluate an expert")
    expert_sub = expert.add_subparsers(dest="expert_command", required=True, parser_class=_Parser)
    train = expert_sub.add_parser("train", parents=[EXPERTS, CHECKPOINTS], help="train an expert with the thesis's algorithm (resumes from checkpoints)")
    train.add_argument("--env", required=True)
    train.add_argument("--algo", choices=["dqn", "ppo", "trpo", "sac"], default=None)
    train.add_argument("--steps", type=positive_int, default=None)
    train.add_argument("--seed", type=int, default=0)
    train.add_argument("--n-envs", type=positive_int, default=None, help="parallel environments (more on a big machine)")
    train.add_argument("--device", default="auto", help="torch device: auto, cpu, cuda")
    train.set_defaults(handler=run_expert_train)
    snapshot = expert_sub.add_parser(
        "snapshot", parents=[EXPERTS, CHECKPOINTS], help="write the newest checkpoint's policy, optimizer and step count to experts/ENV/resume.pt.xz (commit it; train resumes from it)"
    )
    snapshot.add_argument("--env", required=True)
    snapshot.add_argument("--algo", choices=["ppo", "trpo"], default=None)
    snapshot.set_defaults(handler=run_expert_snapshot)
    evaluate = expert_sub.add_parser("eval", parents=[EXPERTS, START], help="evaluate a shipped expert (checksum verified first)")
    evaluate.add_argument("--env", required=True)
    evaluate.add_argument("--episodes", type=positive_int, default=None)
    evaluate.set_defaults(handler=run_expert_eval)

    results = sub.add_parser("results", parents=[OUT], help="print the stored tables (mean ± standard error)")
    results.add_argument("table", choices=["diagnosis", "interventions", "mdp", "probes", "markdown"],
                         help="markdown: every stored study as one document (RESULTS.md), its figures copied to docs/figures/ beside it")
    results.add_argument("--env", default=None)
    results.add_argument("--to", default=None, help="markdown: the document to write (default: RESULTS.md of this checkout)")
    results.set_defaults(handler=run_results)


def _diagnosis_params(args, **overrides) -> dict:
    from causalcore.data.collection import check_demonstrator
    from causalcore.data.experts import verify_expert
    from causalcore.data.paths import experts_dir, results_root
    from causalcore.envs.environments import get_spec
    from causalcore.studies.diagnosis import DiagnosisConfig

    params = {**overrides}
    spec = get_spec(params["env"])
    if spec.state == "image" and params["start"] != "standard":
        raise UsageError(f"{spec.name}: Atari games start with random no-ops only; use --start standard")
    # Checked where the sweep's config is built (the flow builds the same one), before any flow starts.
    DiagnosisConfig(env=params["env"], sizes=tuple(params["sizes"]), seeds=params["seeds"], start=params["start"], n_eval_episodes=params["n_eval_episodes"])
    if params.get("demonstrator"):
        check_demonstrator(params["demonstrator"], spec.name)
    verify_expert(params["env"], experts_dir(args.experts))
    root = check_results_root(results_root(args.out))
    params["out"] = str(root)
    params["experts"] = str(experts_dir(args.experts))
    return params


def _run_diagnosis(args, params: dict) -> int:
    from flows.diagnosis import diagnosis_flow
    from flows.runners import make_task_runner

    check_task_runner(args.task_runner)
    started = time.perf_counter()
    with prefect_api():
        result = diagnosis_flow.with_options(task_runner=make_task_runner(args.task_runner))(**params)
    print_diagnosis(result["summary"], result["verdict"])
    print_expert_score(result["expert_score"])
    from causalcore.data.paths import safe_name

    print(f"\nfigure: {result['figure']}\ntable:  {Path(params['out']) / 'diagnosis' / safe_name(params['env'])}")
    print(f"wall time: {time.perf_counter() - started:.1f} s")
    return 0


def run_demo(args) -> int:
    from flows.demo import DIAGNOSIS, demo_flow
    from flows.report import print_interventions

    check_task_runner(args.task_runner)
    params = _diagnosis_params(args, **DIAGNOSIS)
    started = time.perf_counter()
    with prefect_api():
        result = demo_flow(out=params["out"], experts=params["experts"], task_runner=args.task_runner)
    diagnosed, intervened = result["diagnosis"], result["intervention"]
    print("\n== Diagnosis: behavioural cloning in the original and confounded settings (Fig 3.3) ==")
    print_diagnosis(diagnosed["summary"], diagnosed["verdict"])
    print_expert_score(diagnosed["expert_score"])
    print("\n== The fix: targeted intervention on the confounded setting (chapter 4) ==")
    print_interventions({**intervened, "curve": thinned(intervened["curve"], 6)})  # `ccil results interventions` prints all
    print(f"\nfigures: {', '.join([str(diagnosed['figure']), *intervened['figures']])}")
    print(f"tables:  {Path(params['out']) / 'diagnosis' / 'mountaincar'}, {Path(params['out']) / 'interventions' / 'mountaincar'}")
    print(f"wall time: {time.perf_counter() - started:.1f} s")
    return 0


def thinned(curve, rows_per_method: int):
    """Each method's curve at most ``rows_per_method`` evenly spaced budgets, its first and last among them."""
    import numpy as np

    keep = []
    for _, c in curve.groupby("method", sort=False):
        picks = np.unique(np.round(np.linspace(0, len(c) - 1, min(len(c), rows_per_method))).astype(int))
        keep.extend(c.index[picks])
    return curve.loc[keep]


def run_diagnose(args) -> int:
    # Atari: a CPU-sized subset; the thesis's sizes via --sizes 1000,10000,200000,250000,800000 (Fig 3.3).
    defaults = {
        "mountaincar": dict(sizes=[300, 1000, 3000], seeds=5),
        # Fig 3.3 spans 100..300,000 samples: pass --sizes 100,500,1000,5000,20000,100000,300000 for all of it.
        # Ten seeds: a Hopper imitator either falls or hops, so rewards spread widely between seeds.
        "hopper": dict(sizes=[1000, 2000, 5000, 20000], seeds=10),
        **{game: dict(sizes=[1000, 5000, 20000], seeds=5) for game in ("pong", "enduro", "upndown")},
    }.get(args.env, dict(sizes=[1000, 5000, 20000], seeds=5))
    params = dict(
        env=args.env,
        sizes=args.sizes or defaults["sizes"],
        seeds=defaults["seeds"] if args.seeds is None else args.seeds,
        start=args.start,
        n_eval_episodes=args.eval_episodes,
    )
    if args.bc_steps:
        params["bc"] = {"steps": args.bc_steps}
    if args.demonstrator:
        params["demonstrator"] = args.demonstrator
    return _run_diagnosis(args, _diagnosis_params(args, **params))






def run_expert_train(args) -> int:
    from causalcore.data.expert_configs import expert_config
    from causalcore.data.expert_score import score_expert
    from causalcore.data.experts import expert_folder, register_expert
    from causalcore.data.paths import PROJECT_ROOT, experts_dir, safe_name
    from causalcore.envs.environments import get_spec
    from tasks.experts import train_expert

    spec = get_spec(args.env)
    config = expert_config(args.env, args.algo, args.steps)  # validates algorithm and steps
    folder = experts_dir(args.experts)
    checkpoints = Path(args.checkpoints) if args.checkpoints else PROJECT_ROOT / "checkpoints" / safe_name(spec.name)
    from prefect import flow

    @flow(name="train-expert", flow_run_name=f"train-expert-{spec.name}")
    def train_flow() -> dict:
        return train_expert(spec.name, str(expert_folder(folder, spec.name)), args.seed, args.algo, args.steps, str(checkpoints), args.n_envs, args.device)

    print(f"{spec.name}: {config.algo} for {config.steps} steps, hyperparameters: {config.source}")
    with prefect_api():
        entry = train_flow()
    register_expert(folder, entry)
    print(json.dumps({k: entry[k] for k in ("env", "algo", "steps", "seed", "hyperparams_source", "eval_return_mean", "eval_return_std")}, indent=2))
    print_expert_score(score_expert(spec.name, entry["eval_return_mean"], entry["random_return_mean"]))
    return 0


def run_expert_snapshot(args) -> int:
    from causalcore.data.experts import expert_folder, take_snapshot
    from causalcore.data.paths import PROJECT_ROOT, experts_dir, safe_name
    from causalcore.data.resume_snapshot import SNAPSHOT_FILE
    from causalcore.envs.environments import get_spec

    spec = get_spec(args.env)
    checkpoints = Path(args.checkpoints) if args.checkpoints else PROJECT_ROOT / "checkpoints" / safe_name(spec.name)
    path = expert_folder(experts_dir(args.experts), spec.name) / SNAPSHOT_FILE
    snap = take_snapshot(spec.name, checkpoints, path, args.algo)
    print(f"{spec.name}: {checkpoints / snap.source} -> {path} ({snap.num_timesteps} steps, {path.stat().st_size / 1e6:.1f} MB); "
          f"commit it so that `ccil expert train --env {spec.name}` resumes from it on another machine")
    return 0


def run_expert_eval(args) -> int:
    from causalcore.data.expert_configs import EXPERT_CONFIGS
    from causalcore.data.expert_score import random_policy_return, score_expert
    from causalcore.data.experts import evaluate_expert, load_expert
    from causalcore.data.paths import experts_dir

    expert = load_expert(args.env, experts_dir(args.experts))
    n = args.episodes or (EXPERT_CONFIGS[args.env].eval_episodes if args.env in EXPERT_CONFIGS else 30)
    from tasks.progress import progress_bar

    with progress_bar(n, f"expert {args.env}") as progress:
        episodes = evaluate_expert(expert, n_episodes=n, seed=10_000, start=args.start, progress=progress)
    print(f"{args.env} expert ({args.start} start): return {episodes.returns.mean():.1f} ± {episodes.returns.std():.1f} (std over {n} episodes)")
    # The same episodes (seed, start states, step cap) played by a uniformly random policy.
    print_expert_score(score_expert(args.env, episodes.returns.mean(), random_policy_return(args.env, n, seed=10_000, start=args.start)))
    return 0


def run_results(args) -> int:
    from causalcore.data.paths import results_root
    from causalcore.studies.diagnosis import confusion_verdict, diagnosis_summary
    from causalcore.studies.stored import stored_diagnosis

    # Only the interventions and probes tables write (their comparison figures).
    root = check_results_root(results_root(args.out), must_exist=True, writable=args.table in ("interventions", "probes"))
    if args.to is not None and args.table != "markdown":
        raise UsageError(f"--to names the markdown document; `ccil results {args.table}` prints to the terminal")
    if args.table == "markdown":
        from flows.results_document import run_markdown

        return run_markdown(root, args.to, args.env)
    if args.table == "diagnosis":
        df = stored_diagnosis(root, args.env)  # the newest run of each seed, demonstrators apart
        if df.empty:
            raise UsageError(f"no diagnosis rows under {root}; run `ccil diagnose` first")
        if df.attrs["stale_files"]:
            print(f"(left out: {df.attrs['stale_files']} files of earlier runs of the same seeds)")
        for (demonstrator, start), part in df.groupby(["demonstrator", "start"]):
            summary = diagnosis_summary(part)
            print(f"\n{demonstrator} demonstrations, {start} start:")
            print_diagnosis(summary, confusion_verdict(summary))
        return 0
    if args.table == "mdp":
        from flows.report import print_mdp_results

        print_mdp_results(root)
        return 0
    if args.table == "probes":
        from flows.probe_commands import print_stored_probes

        return print_stored_probes(root, args.env)
    return print_stored_interventions(root, args.env)


