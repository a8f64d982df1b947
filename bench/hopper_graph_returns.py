"""What Hopper's shared graph-conditional network returns for random graphs: the bandit Algorithm 3 faces.

usage: python bench/hopper_graph_returns.py DEMOS.parquet OUT.npz [SEED] [N_DEMOS] [N_RANDOM] [N_REPEAT]

Trains the study's graph-conditional network (``bc_config("hopper-fs4")`` with the study's ``graph_bc``
overrides, uniform graphs) on the first N_DEMOS rows (default 2000) of a seed's sampled pool, then plays
N_RANDOM uniformly drawn graphs one episode each (default 200) and a few named graphs N_REPEAT episodes
each (default 10), all at the study's intervention seeds; saves every graph and return to OUT.npz. Prints the per-bit effects of a least-squares
fit of return on the graph's bits (with the three nuisance bits' interaction), its residual spread, and
the spread and shape of each named graph's returns (falls: heavy lows). The planted bandit of
``tests/causalcore/search/test_planted_bandit.py`` is sized from this output (today's protocol).
"""

from __future__ import annotations

import sys
import time
from dataclasses import replace

import numpy as np
import torch

from causalcore.data import seeds
from causalcore.data.demonstrations import load_demos
from causalcore.envs.environments import make_env, true_graph
from causalcore.envs.rollout import run_episodes
from causalcore.imitation.bc import train_bc
from causalcore.imitation.graph_conditional import GraphPolicy
from causalcore.search.graphs import to_bits
from causalcore.studies.defaults import bc_config, study_defaults

# Measured on Hopper-v5 as registered (frame skip 4, 1,000-step episodes, sampled demonstrations).
ENV = "hopper-fs4"


def main(path: str, out_path: str, seed: int = 0, n_demos: int = 2000, n_random: int = 200, n_repeat: int = 10) -> None:
    torch.set_num_threads(1)
    demos = load_demos(path, max_rows=n_demos)
    bc = replace(bc_config(ENV, study_defaults(ENV)["graph_bc"]), graphs="uniform")
    start = time.perf_counter()
    model = train_bc(demos.states("confounded"), demos.action, discrete=False, n_actions=demos.action.shape[1], config=bc, seed=seed).model
    print(f"trained {bc.steps_for(len(demos.action))} steps on {len(demos.action)} samples in {time.perf_counter() - start:.0f} s", flush=True)
    env = lambda: make_env(ENV, "confounded")  # noqa: E731
    truth = true_graph(ENV, "confounded")
    n = len(truth)
    rng = np.random.default_rng(seed)
    graphs = rng.integers(0, 2, (n_random, n)).astype(np.int8)  # [R, N]
    start = time.perf_counter()
    out = run_episodes(env, [GraphPolicy(model, g) for g in graphs], n_random, seeds.intervention_seed(seed))
    returns = out.returns  # [R]
    print(f"{n_random} random graphs, one episode each, in {time.perf_counter() - start:.0f} s; mean length {out.lengths.mean():.0f}")
    print(f"returns: mean {returns.mean():.0f} std {returns.std():.0f} quantiles 5/25/50/75/95% "
          + " ".join(f"{q:.0f}" for q in np.percentile(returns, [5, 25, 50, 75, 95])))
    nuis = graphs[:, truth == 0].astype(float)  # [R, 3]
    design = np.column_stack([np.ones(n_random), graphs, nuis.prod(axis=1), nuis.sum(axis=1) >= 1])  # [R, 1 + N + 2]
    coef, *_ = np.linalg.lstsq(design, returns, rcond=None)
    resid = returns - design @ coef
    effects = " ".join(f"{c:+.0f}" for c in coef[1 : n + 1])
    print(f"least squares: intercept {coef[0]:.0f}; per-bit {effects}; all three nuisances {coef[n + 1]:.0f}; "
          f"any nuisance {coef[n + 2]:.0f}; residual std {resid.std():.0f} (R^2 {1 - resid.var() / returns.var():.2f})")
    lin, *_ = np.linalg.lstsq(design[:, : n + 1], returns, rcond=None)
    print("linear only: per-bit " + " ".join(f"{c:+.0f}" for c in lin[1:]) + f"; residual std {(returns - design[:, : n + 1] @ lin).std():.0f}")
    named = {"true graph": truth, "all ones": np.ones(n, np.int8), "empty": np.zeros(n, np.int8)}
    for i in np.flatnonzero(truth == 0):
        g = truth.copy()
        g[i] = 1
        named[f"truth + nuisance {i}"] = g
    for i in np.flatnonzero(truth):
        g = truth.copy()
        g[i] = 0
        named[f"truth - cause {i}"] = g
    named_returns = {}
    for name, g in named.items():
        r = run_episodes(env, GraphPolicy(model, g), n_repeat, seeds.intervention_seed(seed) + 7)
        named_returns[to_bits(g)] = r.returns
        rs = np.sort(r.returns)
        print(f"{name:22s} {to_bits(g)}: mean {rs.mean():6.0f} std {rs.std():5.0f} median {np.median(rs):6.0f} "
              f"min {rs[0]:6.0f} max {rs[-1]:6.0f} lengths {int(r.lengths.min())}-{int(r.lengths.max())}", flush=True)
    np.savez(out_path, random_graphs=graphs, random_returns=returns, random_lengths=out.lengths,
             named_graphs=np.array(list(named_returns)), named_returns=np.stack(list(named_returns.values())))


if __name__ == "__main__":
    args = sys.argv[1:]
    if not args:
        sys.exit(__doc__)
    main(args[0], args[1], *(int(a) for a in args[2:]))
