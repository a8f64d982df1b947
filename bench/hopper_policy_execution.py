"""Policy execution on real Hopper episodes: Algorithm 3, Hopper's default search and the candidate, on the study's network.

usage: python bench/hopper_policy_execution.py DEMOS.parquet [SEED] [N_DEMOS] [RUNS] [BUDGET] [N_EVAL]

Trains the study's graph-conditional network on the first N_DEMOS rows (default 2000) of a seed's
pool (as ``bench/hopper_graph_returns.py``), then runs RUNS searches (default 5, search seeds 0..RUNS-1,
each on its own intervention episodes) of BUDGET episodes (default 50) with each search (the candidate:
top-two Thompson sampling on log returns, the best on the planted bandit) and
evaluates every final answer on N_EVAL episodes (default 10, the study's evaluation seed). Prints
each answer, whether it drops all three previous-action bits, and its reward.
"""

from __future__ import annotations

import sys
import time
from dataclasses import replace

import numpy as np
import torch

from causalcore.data import seeds
from causalcore.data.demonstrations import load_demos
from causalcore.envs.environments import make_env
from causalcore.imitation.bc import train_bc
from causalcore.search.graphs import to_bits
from causalcore.search.policy_execution import (
    PolicyExecutionConfig,
    evaluate_graphs,
    make_episode_return,
    policy_execution_search,
)
from causalcore.studies.defaults import bc_config, env_defaults, study_defaults

# Measured on Hopper-v5 as registered (frame skip 4, 1,000-step episodes, sampled demonstrations).
ENV = "hopper-fs4"


def main(path: str, seed: int = 0, n_demos: int = 2000, runs: int = 5, budget: int = 50, n_eval: int = 10) -> None:
    torch.set_num_threads(1)
    demos = load_demos(path, max_rows=n_demos)
    bc = replace(bc_config(ENV, study_defaults(ENV)["graph_bc"]), graphs="uniform")
    model = train_bc(demos.states("confounded"), demos.action, discrete=False, n_actions=demos.action.shape[1], config=bc, seed=seed).model
    env = lambda: make_env(ENV, "confounded")  # noqa: E731
    candidate = PolicyExecutionConfig(sampler="top-two", log_return=True)
    for name, config in (("algorithm 3", None), ("hopper default", env_defaults(ENV).budget.policy_execution), ("candidate", candidate)):
        start = time.perf_counter()
        answers = [
            policy_execution_search(make_episode_return(env, model, seeds.intervention_seed(seed) + 100 * r), model.n_vars, budget,
                                    np.random.default_rng(r), config=config).best_graph
            for r in range(runs)
        ]
        rewards = evaluate_graphs(env, model, answers, n_eval, seeds.evaluation_seed(seed))
        dropped = sum(bool((g[-3:] == 0).all()) for g in answers)
        mean = np.mean([rewards[to_bits(g)] for g in answers])
        print(f"{name:15s} ({config}): {dropped}/{runs} answers drop all three previous-action bits; mean reward {mean:.0f}; "
              + ", ".join(f"{to_bits(g)} {rewards[to_bits(g)]:.0f}" for g in answers) + f" ({time.perf_counter() - start:.0f} s)", flush=True)


if __name__ == "__main__":
    args = sys.argv[1:]
    if not args:
        sys.exit(__doc__)
    main(args[0], *(int(a) for a in args[1:]))
