"""``ccil expert train|snapshot|eval``: the experts that every study imitates."""

from __future__ import annotations

import argparse
from pathlib import Path

from flows.cli.common import CHECKPOINTS, EXPERT_ENV, EXPERTS, START, Parser, positive_int
from flows.report import (
    print_expert_eval,
    print_expert_score,
    print_expert_trained,
    print_snapshot,
    print_training_plan,
)


def register(sub: argparse._SubParsersAction) -> None:
    expert = sub.add_parser("expert", help="train or evaluate an expert")
    expert_sub = expert.add_subparsers(dest="expert_command", required=True, parser_class=Parser)
    train = expert_sub.add_parser("train", parents=[EXPERTS, CHECKPOINTS, EXPERT_ENV], help="train an expert with the thesis's algorithm (resumes from checkpoints)")
    train.add_argument("--algo", choices=["dqn", "ppo", "trpo", "sac"], default=None)
    train.add_argument("--steps", type=positive_int, default=None)
    train.add_argument("--seed", type=int, default=0)
    train.add_argument("--n-envs", type=positive_int, default=None, help="parallel environments (more on a big machine)")
    train.add_argument("--device", default="auto", help="torch device: auto, cpu, cuda")
    train.set_defaults(handler=run_expert_train)
    snapshot = expert_sub.add_parser(
        "snapshot", parents=[EXPERTS, CHECKPOINTS, EXPERT_ENV], help="write the newest checkpoint's policy, optimizer and step count to experts/ENV/resume.pt.xz (commit it; train resumes from it)"
    )
    snapshot.add_argument("--algo", choices=["ppo", "trpo"], default=None)
    snapshot.set_defaults(handler=run_expert_snapshot)
    evaluate = expert_sub.add_parser("eval", parents=[EXPERTS, START, EXPERT_ENV], help="evaluate a shipped expert (checksum verified first)")
    evaluate.add_argument("--episodes", type=positive_int, default=None)
    evaluate.set_defaults(handler=run_expert_eval)


def checkpoint_folder(args, name: str) -> Path:
    from causalcore.data.paths import PROJECT_ROOT, safe_name

    return Path(args.checkpoints) if args.checkpoints else PROJECT_ROOT / "checkpoints" / safe_name(name)


def run_expert_train(args) -> int:
    from prefect import flow

    from causalcore.data.expert_configs import expert_config
    from causalcore.data.expert_score import score_expert
    from causalcore.data.experts import check_own_expert, expert_folder, register_expert
    from causalcore.data.paths import experts_dir
    from flows.api_server import prefect_api
    from tasks.experts import train_expert

    spec = check_own_expert(args.env)
    config = expert_config(args.env, args.algo, args.steps)  # validates algorithm and steps
    folder = experts_dir(args.experts)
    checkpoints = checkpoint_folder(args, spec.name)

    @flow(name="train-expert", flow_run_name=f"train-expert-{spec.name}")
    def train_flow() -> dict:
        return train_expert(spec.name, str(expert_folder(folder, spec.name)), args.seed, args.algo, args.steps, str(checkpoints), args.n_envs, args.device)

    print_training_plan(spec.name, config)
    with prefect_api():
        entry = train_flow()
    register_expert(folder, entry)
    print_expert_trained(entry)
    print_expert_score(score_expert(spec.name, entry["eval_return_mean"], entry["random_return_mean"]))
    return 0


def run_expert_snapshot(args) -> int:
    from causalcore.data.experts import check_own_expert, expert_folder, take_snapshot
    from causalcore.data.paths import experts_dir
    from causalcore.data.resume_snapshot import SNAPSHOT_FILE

    spec = check_own_expert(args.env)
    checkpoints = checkpoint_folder(args, spec.name)
    path = expert_folder(experts_dir(args.experts), spec.name) / SNAPSHOT_FILE
    snap = take_snapshot(spec.name, checkpoints, path, args.algo)
    print_snapshot(spec.name, checkpoints / snap.source, path, snap.num_timesteps)
    return 0


def run_expert_eval(args) -> int:
    from causalcore.data.expert_configs import EXPERT_CONFIGS
    from causalcore.data.expert_score import random_policy_return, score_expert
    from causalcore.data.experts import evaluate_expert, load_expert
    from causalcore.data.paths import experts_dir
    from tasks.progress import progress_bar

    expert = load_expert(args.env, experts_dir(args.experts))
    n = args.episodes or (EXPERT_CONFIGS[args.env].eval_episodes if args.env in EXPERT_CONFIGS else 30)
    with progress_bar(n, f"expert {args.env}") as progress:
        episodes = evaluate_expert(expert, n_episodes=n, seed=10_000, start=args.start, progress=progress)
    print_expert_eval(args.env, args.start, episodes.returns, n)
    # The same episodes (seed, start states, step cap) played by a uniformly random policy.
    print_expert_score(score_expert(args.env, episodes.returns.mean(), random_policy_return(args.env, n, seed=10_000, start=args.start)))
    return 0
