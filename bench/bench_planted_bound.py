"""How well could any search do on the planted Hopper-like bandit? An oracle's answer, and the information bound (issue 16, item 2).

usage: python bench/bench_planted_bound.py [RUNS] [BUDGETS]    (defaults 100, 50,100,200,300)

The oracle knows what a search may not: which bits are the nuisances, and the family of
``FallingBandit``'s mean, log R = b + <e, c> (1 - eta * a) with c the cause bits and a = 1 when any
nuisance is in the graph (the nuisance-times-causes interaction). It does not know e or eta: it
plays a fixed design, fits b, e and eta by least squares on the log returns (eta profiled over a
grid, e and b linear given it) and answers with the graph the fit ranks best (cause i kept iff
e_i > 0, the nuisances dropped iff eta > 0). Designs: every bit on with probability 1/2 (balanced
random graphs); causes balanced, one random nuisance in a quarter of the episodes (so that eta
is measured without the nuisances hiding one another). Each run uses search seed s and episode
stream 1000 + s, as ``tests/causalcore/search/test_planted_bandit.py`` does. Prints per design and
budget the acceptable answers and their expected return as a share of the best graph's, then
``FallingBandit.sign_rule_bound``: the most a search that keeps a bit by the sign of its
estimate can reach with the best design. Takes about a minute.
"""

from __future__ import annotations

import sys

import numpy as np

from causalcore.search.bandits import FallingBandit

ETAS = np.linspace(-1.0, 2.0, 301)  # the profiled grid of eta (the truth: harm / sum(effects) = 0.13)


def oracle_answer(bandit: FallingBandit, design: str, budget: int, episode, rng: np.random.Generator) -> np.ndarray:
    n_c, n_n = len(bandit.effects), bandit.n_nuisances
    causes = (rng.random((budget, n_c)) < 0.5).astype(np.float64)  # [n, C]
    if design == "balanced":
        nuisances = (rng.random((budget, n_n)) < 0.5).astype(np.float64)  # [n, M]
    else:  # one random nuisance in a quarter of the episodes
        nuisances = np.zeros((budget, n_n))
        on = rng.random(budget) < 0.25
        nuisances[on, rng.integers(0, n_n, int(on.sum()))] = 1.0
    graphs = np.hstack([causes, nuisances]).astype(np.int8)  # [n, N]
    y = np.log(np.maximum([episode(g) for g in graphs], 1.0))  # [n]
    any_nuisance = nuisances.max(axis=1)  # [n]
    best_rss, best_eta, best_e = np.inf, 0.0, np.zeros(n_c)
    for eta in ETAS:
        x = np.hstack([causes * (1 - eta * any_nuisance)[:, None], np.ones((budget, 1))])  # [n, C + 1]
        coef = np.linalg.lstsq(x, y, rcond=None)[0]
        rss = float(((y - x @ coef) ** 2).sum())
        if rss < best_rss:
            best_rss, best_eta, best_e = rss, float(eta), coef[:n_c]
    return np.r_[(best_e > 0).astype(np.int8), np.full(n_n, 0 if best_eta > 0 else 1, dtype=np.int8)]


def main(runs: int = 100, budgets: str = "50,100,200,300") -> None:
    bandit = FallingBandit()
    best = float(bandit.expected_return(bandit.best_graph()[None])[0])
    sizes = [int(b) for b in budgets.split(",")]
    print(f"{bandit}\n{runs} runs per budget: acceptable answers (share of the best graph's expected return)")
    print(f"{'':44s} " + " ".join(f"{b:>12d}" for b in sizes))
    for design, name in (("balanced", "oracle, balanced random graphs"), ("quarter", "oracle, one nuisance in 1/4 of the episodes")):
        cells = []
        for budget in sizes:
            answers = [oracle_answer(bandit, design, budget, bandit.episode_return(1000 + s), np.random.default_rng(s)) for s in range(runs)]
            hits = sum(bandit.acceptable(g) for g in answers)
            share = float(np.mean(bandit.expected_return(np.stack(answers)))) / best
            cells.append(f"{hits:>5d} ({share:.2f})")
        print(f"{name:44s} " + " ".join(cells), flush=True)
    for gamma, name in ((False, "bound, least squares on log R"), (True, "bound, gamma likelihood")):
        cells = []
        for budget in sizes:
            smallest, every = bandit.sign_rule_bound(budget, gamma_likelihood=gamma)
            cells.append(f"{every * runs:>5.0f} ({smallest:.2f})")
        print(f"{name:44s} " + " ".join(cells) + "   (of RUNS: every cause kept; in brackets: the smallest cause kept)")


if __name__ == "__main__":
    args = sys.argv[1:]
    main(int(args[0]) if args else 100, *args[1:])
