"""Tasks around experts: verification, evaluation, training."""

from __future__ import annotations

from prefect import task

from causalcore.data import experts as core
from causalcore.data.expert_score import random_policy_return
from tasks.cache import CACHED
from tasks.progress import progress_bar


@task(name="verify-expert")
def verify_expert(env: str, experts_dir: str) -> dict:
    """The manifest entry, after the checksums match (never cached: files can change)."""
    return core.verify_expert(env, experts_dir)


@task(name="evaluate-expert", task_run_name="evaluate-expert-{env}-{start}", **CACHED)
def evaluate_expert(env: str, experts_dir: str, expert_sha: str, n_episodes: int, seed: int, start: str) -> dict:
    expert = core.load_expert(env, experts_dir)
    with progress_bar(n_episodes, f"expert {env}") as progress:
        episodes = core.evaluate_expert(expert, n_episodes=n_episodes, seed=seed, start=start, progress=progress)
    return {"mean": float(episodes.returns.mean()), "std": float(episodes.returns.std()), "n_episodes": n_episodes}


@task(name="evaluate-random", task_run_name="evaluate-random-{env}-{start}", **CACHED)
def evaluate_random(env: str, n_episodes: int, seed: int, start: str) -> float:
    """R_random under the expert's evaluation (same episodes and seed): the zero of its normalized score."""
    return random_policy_return(env, n_episodes, seed, start)


@task(name="train-expert", task_run_name="train-expert-{env}")
def train_expert(env: str, out_dir: str, seed: int, algo: str | None, steps: int | None, checkpoint_dir: str, n_envs: int | None, device: str) -> dict:
    """Not cached: training resumes from its own checkpoints instead."""
    return core.train_expert(
        env, out_dir, seed=seed, algo=algo, steps=steps, checkpoint_dir=checkpoint_dir, n_envs=n_envs, device=device, progress_bar=True
    )
