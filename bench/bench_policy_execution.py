"""Policy execution's levers side by side on the planted Hopper-like bandit (issue 16, item 2).

usage: python bench/bench_policy_execution.py [RUNS] [BUDGETS] [BANDIT]    (defaults 20, 50,100,200,300, falling)

Each lever runs RUNS searches (search seed s, episode stream 1000 + s) per budget (a comma list of
episode counts) on a planted bandit: ``falling``, ``causalcore.search.bandits.FallingBandit()``
(returns shaped like Hopper's, as measured: see its docstring), or ``linear``, the scratch check's
R(G) = 500 + 200 per cause - 300 per nuisance + N(0, 600^2). Prints per budget: how many answers
are acceptable (all three nuisances dropped, every cause that matters kept; ``linear``: all
causes) and how many are the best graph; then the episodes needed (the smallest budget with at
least 18 of 20 acceptable, scaled to RUNS) and, at the first budget, the answer's expected return
as a share of the best graph's. Takes a minute or two. ``bench/bench_planted_bound.py`` has what
an oracle and the information bound allow on the same bandit.
"""

from __future__ import annotations

import sys
import time
from dataclasses import dataclass

import numpy as np

from causalcore.search.bandits import FallingBandit
from causalcore.search.graphs import NaiveBayes
from causalcore.search.linear_model import GaussianPrior
from causalcore.search.policy_execution import PolicyExecutionConfig, policy_execution_search

# A learned q(G) as variational discovery might give it (the disc prior), hypothetical: right, and wrong on the nuisances.
Q_RIGHT = [0.7] * 11 + [0.3] * 3
Q_WRONG = [0.5] * 11 + [0.7] * 3

KEEP = [0.7] * 14  # keep by default: every variable at 0.7, nuisances not singled out

LEVERS: dict[str, tuple[PolicyExecutionConfig, list[float] | None]] = {
    "algorithm 3 (thesis: T 0.5, 1 episode/graph)": (PolicyExecutionConfig(), None),
    "2 episodes/graph": (PolicyExecutionConfig(episodes_per_graph=2), None),
    "5 episodes/graph": (PolicyExecutionConfig(episodes_per_graph=5), None),
    "T 0.25": (PolicyExecutionConfig(temperature=0.25), None),
    "T 2 -> 0.1 (geometric)": (PolicyExecutionConfig(temperature=2.0, temperature_end=0.1), None),
    "T 1 -> 0.05 (geometric)": (PolicyExecutionConfig(temperature=1.0, temperature_end=0.05), None),
    "thompson": (PolicyExecutionConfig(sampler="thompson"), None),
    "thompson, answer = last draw": (PolicyExecutionConfig(sampler="thompson", answer="draw"), None),
    "thompson, 2 episodes/graph": (PolicyExecutionConfig(sampler="thompson", episodes_per_graph=2), None),
    "thompson, ridge 0.3": (PolicyExecutionConfig(sampler="thompson", ridge=0.3), None),
    "thompson, ridge 3": (PolicyExecutionConfig(sampler="thompson", ridge=3.0), None),
    "thompson, log return": (PolicyExecutionConfig(sampler="thompson", log_return=True), None),
    "top-two thompson": (PolicyExecutionConfig(sampler="top-two"), None),
    "top-two thompson, log return": (PolicyExecutionConfig(sampler="top-two", log_return=True), None),
    "algorithm 3, keep-by-default prior (all 0.7)": (PolicyExecutionConfig(), KEEP),
    "thompson, keep-by-default prior (all 0.7)": (PolicyExecutionConfig(sampler="thompson"), KEEP),
    "T 2 -> 0.1, keep-by-default prior (all 0.7)": (PolicyExecutionConfig(temperature=2.0, temperature_end=0.1), KEEP),
    "algorithm 3, disc prior (q right)": (PolicyExecutionConfig(), Q_RIGHT),
    "thompson, disc prior (q right)": (PolicyExecutionConfig(sampler="thompson"), Q_RIGHT),
    "thompson, disc prior (q wrong)": (PolicyExecutionConfig(sampler="thompson"), Q_WRONG),
}


@dataclass(frozen=True)
class LinearBandit:
    """The scratch check's bandit: 500 + <w, G> + N(0, noise^2), w = 200 per cause, -300 per nuisance."""

    weights: tuple[float, ...] = (200.0,) * 11 + (-300.0,) * 3
    noise: float = 600.0

    @property
    def n_vars(self) -> int:
        return len(self.weights)

    def best_graph(self) -> np.ndarray:
        return (np.asarray(self.weights) > 0).astype(np.int8)

    def expected_return(self, graphs) -> np.ndarray:
        return 500.0 + np.atleast_2d(graphs) @ np.asarray(self.weights)

    def acceptable(self, graph) -> bool:
        return bool((np.asarray(graph) == self.best_graph()).all())

    def episode_return(self, seed: int):
        rng = np.random.default_rng(seed)
        return lambda g: float(500.0 + np.asarray(self.weights) @ g + self.noise * rng.standard_normal())


def run_lever(bandit, config: PolicyExecutionConfig, q, runs: int, budget: int) -> dict:
    best = bandit.best_graph()
    best_value = float(bandit.expected_return(best[None])[0])
    prior = None if q is None else GaussianPrior.from_distribution(NaiveBayes.from_marginals(q), config.temperature, config.ridge)
    hits = exact = 0
    share = []
    for s in range(runs):
        h = policy_execution_search(bandit.episode_return(1000 + s), bandit.n_vars, budget, np.random.default_rng(s), config=config, prior=prior)
        hits += bandit.acceptable(h.best_graph)
        exact += bool((h.best_graph == best).all())
        share.append(float(bandit.expected_return(h.best_graph[None])[0]) / best_value)
    return dict(hits=hits, exact=exact, share=float(np.mean(share)))


def main(runs: int = 20, budgets: str = "50,100,200,300", which: str = "falling") -> None:
    bandit = {"falling": FallingBandit, "linear": LinearBandit}[which]()
    sizes = [int(b) for b in budgets.split(",")]
    print(f"{bandit}\n{runs} runs per budget; per budget: acceptable/best graph (of {runs})")
    print(f"{'lever':48s} " + " ".join(f"{b:>9d}" for b in sizes) + f" {'needed':>7s} {'return':>7s}")
    for name, (config, q) in LEVERS.items():
        start = time.perf_counter()
        results = [run_lever(bandit, config, q, runs, b) for b in sizes]
        needed = next((str(b) for b, r in zip(sizes, results, strict=True) if r["hits"] >= 0.9 * runs), f">{sizes[-1]}")
        print(f"{name:48s} " + " ".join(f"{r['hits']:>4d}/{r['exact']:<4d}" for r in results)
              + f" {needed:>7s} {results[0]['share']:>7.2f}  ({time.perf_counter() - start:.0f} s)", flush=True)


if __name__ == "__main__":
    args = sys.argv[1:]
    main(int(args[0]) if args else 20, *args[1:])
