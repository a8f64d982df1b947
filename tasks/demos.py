"""Task: collect expert demonstrations into a Parquet file."""

from __future__ import annotations

from pathlib import Path

from prefect import task

from causalcore.data import experts as core_experts
from causalcore.data.atari_demos import write_atari_demos
from causalcore.data.collection import collect_demos, demonstrator_policy
from causalcore.data.demonstrations import save_demos
from causalcore.envs.environments import get_spec
from causalcore.envs.frame_views import parse_view
from tasks.cache import cached


@task(name="generate-demos", task_run_name="demos-{env}-{role}-seed{seed}-n{n_samples}", **cached("path"))
def generate_demos(
    env: str, role: str, n_samples: int, seed: int, start: str, experts_dir: str, expert_sha: str, path: str, demonstrator: str = "greedy",
    view: str | None = None,
) -> str:
    """``role`` is "train" or "test" (held-out); the path names the expert's checksum.

    ``demonstrator``: the expert acting greedily or sampling its policy (causalcore.data.collection).
    ``view`` (Atari, a ``causalcore.envs.frame_views.view_name``): each state's frames in that view stored beside them.
    """
    expert = core_experts.load_expert(env, experts_dir)
    act = demonstrator_policy(expert, demonstrator, seed)
    if get_spec(env).state == "image":  # frames streamed to Parquet game by game
        write_atari_demos(env, act, n_samples, seed=seed, path=path, start=start, view=None if view is None else parse_view(view))
        return path
    demos = collect_demos(env, act, n_samples, seed=seed, start=start)
    save_demos(demos, Path(path))
    return path
