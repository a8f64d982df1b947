"""Expert query on Hopper, per graph: each graph's loss on the expert's labels, under the thesis's state choice and the study's.

For each seed's cached graph-conditional network (``ccil intervene --env hopper`` leaves it under
``RESULTS/models/hopper/``) this collects the pi_mix states of ``StudyContext.disputed_labels`` twice, as
the thesis chooses them (the most disputed of all visited states) and as the study now does (pi_mix with
random-action interventions, only states near the demonstrations: ``ExpertQueryConfig``), and prints, after
each label count: the mean squared error of the true graph, of all ones and of the argmin over all 2^14
graphs (Algorithm 1's answer); how far the queried states lie from the demonstrations (standardized
nearest-neighbour distance of the original variables); and the linear model of the loss over all 2^14
graphs (least squares on the full design: each variable's loss change when kept; the prior is flat, so this
is also Algorithm 2's model with every graph evaluated). Negative = keeping the variable lowers the loss.

Run (about 3-6 minutes per seed and choice on one shared core):
  .venv/bin/python bench/hopper_expert_query.py --results RESULTS --seeds 0,1 [--counts 10,100,500]
"""

from __future__ import annotations

import argparse
import glob
import time

import numpy as np
import torch

from causalcore.data.demonstrations import load_demos
from causalcore.data.experts import load_expert
from causalcore.data.paths import experts_dir
from causalcore.envs.environments import true_graph
from causalcore.imitation.serialize import load_policy
from causalcore.search.expert_query import expert_query_exact_incremental
from causalcore.search.graphs import Uniform, all_graphs, to_bits
from causalcore.search.support import DemonstrationSupport
from causalcore.studies.defaults import study_defaults
from causalcore.studies.interventions import StudyContext


def _one(pattern: str) -> str:
    found = sorted(glob.glob(pattern))
    if not found:
        raise SystemExit(f"nothing matches {pattern}: run ccil intervene --env hopper --out RESULTS first")
    return found[-1]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--results", required=True)
    parser.add_argument("--seeds", default="0")
    parser.add_argument("--counts", default="10,100,500")
    parser.add_argument("--n-demos", type=int, default=4000)
    parser.add_argument("--threads", type=int, default=1)
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    counts = [int(c) for c in args.counts.split(",")]
    budget = study_defaults("hopper")["budget"]
    config = budget.expert_query
    truth = true_graph("hopper", "confounded")
    graphs = all_graphs(len(truth))  # [16384, 14]
    design = np.c_[graphs.astype(np.float64), np.ones(len(graphs))]  # [K, N + 1]
    expert = load_expert("hopper", experts_dir())
    for seed in (int(s) for s in args.seeds.split(",")):
        model = load_policy(_one(f"{args.results}/models/hopper/graph-policy-n{args.n_demos}-seed{seed}-*.pt"))
        demos = load_demos(_one(f"{args.results}/demos/hopper/standard/train-seed{seed}-n{args.n_demos}-*.parquet"), max_rows=args.n_demos)
        support = DemonstrationSupport(demos.states("original"), config.support_radius)
        ctx = StudyContext(env="hopper", seed=seed, n_demos=args.n_demos)
        choices = {
            "thesis (most disputed of all, no interventions)": dict(action_noise=0.0, support=None, episodes=10),
            f"study (random action p={config.action_noise}, support radius {config.support_radius})":
                dict(action_noise=config.action_noise, support=support, episodes=budget.mix_episodes),
        }
        for name, choice in choices.items():
            start = time.perf_counter()
            states, labels = ctx.disputed_labels(model, Uniform(len(truth)), choice["episodes"], max(counts), expert.act,
                                                 np.random.default_rng(seed), action_noise=choice["action_noise"], support=choice["support"])
            have = [c for c in counts if c <= len(states)] or [len(states)]
            steps = expert_query_exact_incremental(model, states, labels, have)
            dist = support.distance(states[:, : len(truth) - 3])
            print(f"seed {seed}, {name}: {choice['episodes']} pi_mix episodes, {len(states)} states queried "
                  f"({time.perf_counter() - start:.0f} s)")
            for s in steps:
                d = np.quantile(dist[: s.n_queries], [0.5, 0.9])
                coef = np.linalg.lstsq(design, s.losses, rcond=None)[0][:-1]  # [N]
                print(f"  {s.n_queries:>5} labels: argmin {s.best_bits} {s.best_loss:.4f} | true {to_bits(truth)} {s.loss_of(truth):.4f} "
                      f"| all ones {s.loss_of(np.ones(len(truth))):.4f} | prev-action bits dropped: {s.best_bits.endswith('000')} "
                      f"| distance median {d[0]:.2f}, 90% {d[1]:.2f}")
                print(f"         loss change when kept, per variable: {' '.join(f'{c:+.3f}' for c in coef)}")


if __name__ == "__main__":
    main()
