"""Hopper's search over the previous action alone (issue 16): the shared network trained on the 8 subsets of the three
previous-action bits, every state variable kept (bench/hopper_shared_levers.py's listed-suspect-subsets), searched
over those 8 graphs.

usage: OMP_NUM_THREADS=1 python bench/hopper_suspects.py NETWORKS_DIR RESULTS_ROOT SEEDS [EVAL_EPISODES]

    NETWORKS_DIR: where hopper_shared_levers.py wrote listed-suspect-subsets-seedS.pt; RESULTS_ROOT: the study's pools
    (as that bench reads them); SEEDS: "0,1,2".

Per seed: each graph's mean return over EVAL_EPISODES (default 10) at the study's evaluation seed (what policy
execution's returns can tell), and expert query's answer (Algorithm 1 over the 8 candidates) after 50, 100, 200 and
500 labels: pi_mix over the 8 graphs for 20 episodes with 30% random actions, only states within a standardized
distance 1 of the demonstrations (the study's Hopper settings, HOPPER_THESIS), the most disputed first, labelled by
the shipped expert; then every candidate's loss on all the labels. Measured (seeds 0-9): the true graph after 50
labels on 9 seeds, after 100, 200 and 500 on all 10. The search space is not the study's (which is all
2^14 graphs): it assumes the previous action is named as the suspect.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from causalcore.data.demonstrations import load_demos
from causalcore.data.experts import load_expert
from causalcore.data.paths import experts_dir
from causalcore.envs.environments import make_env
from causalcore.envs.rollout import run_episodes
from causalcore.imitation.graph_conditional import GraphPolicy
from causalcore.imitation.serialize import load_policy
from causalcore.search.disagreement import collect_pi_mix_states, most_disputed
from causalcore.search.expert_query import expert_on_original_states, expert_query_exact
from causalcore.search.graphs import Categorical, graph_index
from causalcore.search.support import DemonstrationSupport
from causalcore.studies.defaults import study_defaults
from causalcore.studies.diagnosis import eval_seed

sys.path.insert(0, str(Path(__file__).parent))
from hopper_shared_levers import ENV, pool_path  # noqa: E402

N_STATE = 11
CANDIDATES = np.array([[1] * N_STATE + [a, b, c] for a in (0, 1) for b in (0, 1) for c in (0, 1)], dtype=np.int8)  # [8, 14]
QUERIES = (50, 100, 200, 500)


def candidates() -> Categorical:
    """pi_mix's graph distribution: the 8 candidates, equally likely."""
    probs = np.zeros(2 ** CANDIDATES.shape[1])
    probs[graph_index(CANDIDATES)] = 1.0
    return Categorical.from_probs(probs)


def main(networks: Path, root: Path, seeds: list[int], n_episodes: int) -> None:
    expert = load_expert(ENV, experts_dir())
    n_demos = study_defaults(ENV)["n_demos"]
    for seed in seeds:
        model = load_policy(networks / f"listed-suspect-subsets-seed{seed}.pt")
        returns = [run_episodes(lambda: make_env(ENV, "confounded"), GraphPolicy(model, g.astype(np.float32)), n_episodes, eval_seed(seed)).returns.mean()
                   for g in CANDIDATES]
        rng = np.random.default_rng(seed)
        states = collect_pi_mix_states(lambda: make_env(ENV, "confounded"), model, candidates(), 20, seed, rng, action_noise=0.3)
        support = DemonstrationSupport(load_demos(pool_path(root, n_demos, seed), max_rows=n_demos).states("original"), 1.0)
        eligible = support.contains(states[:, :N_STATE])
        order = most_disputed(model, states, min(max(QUERIES), int(eligible.sum())), candidates(), rng, eligible=eligible)
        labels = expert_on_original_states(expert.act, N_STATE)(states[order])
        answers = [expert_query_exact(model, states[order[:q]], labels[:q], graphs=CANDIDATES).best_bits[-3:] for q in QUERIES if q <= len(order)]
        losses = expert_query_exact(model, states[order], labels, graphs=CANDIDATES).losses
        bits = [f"{a}{b}{c}" for a, b, c in CANDIDATES[:, N_STATE:]]
        print(f"seed {seed}: returns " + ", ".join(f"{b} {r:.0f}" for b, r in zip(bits, returns, strict=True)))
        print(f"  expert query ({len(states)} pi_mix states, {int(eligible.sum())} within the support): answers after "
              + ", ".join(f"{q} {a}" for q, a in zip(QUERIES, answers, strict=False)) + "; losses " + ", ".join(f"{b} {x:.4f}" for b, x in zip(bits, losses, strict=True)), flush=True)


if __name__ == "__main__":
    if len(sys.argv) not in (4, 5):
        sys.exit(__doc__)
    main(Path(sys.argv[1]), Path(sys.argv[2]), [int(s) for s in sys.argv[3].split(",")], int(sys.argv[4]) if len(sys.argv) == 5 else 10)
