"""Policy execution (Algorithm 3) acting with a BC refitted per candidate graph, against the shared network (issue 16, item 2).

usage: OMP_NUM_THREADS=1 python bench/hopper_pe_refits.py STUDY_ROOT CACHE_DIR SEEDS [SAMPLERS] [ARMS]
       python bench/hopper_pe_refits.py --summary STUDY_ROOT CACHE_DIR SEEDS   (the table over seeds, from the cache)
       python bench/hopper_pe_refits.py --export STUDY_ROOT CACHE_DIR SEEDS OUT.json   (every candidate's evaluation returns)

    STUDY_ROOT: the results of `ccil intervene --env hopper --seeds 10` (read only: its pools, its refits, its shared
    network); CACHE_DIR: where the refits this bench trains, their evaluations and the searches' records go (e.g.
    /tmp/pe-refits; a rerun reads them back); SEEDS: "0,1,2"; SAMPLERS: any of "boltzmann,thompson,cyclic-simplest,
    thompson-simplest" (``CONFIGS``; default boltzmann, the study's Algorithm 3 on hopper); ARMS: "refits,shared" (default both).

The search space is the study's: the 8 subsets of the three previous-action bits (``--suspect previous-action``), the
11 state variables kept. Per seed, each candidate graph gets a plain BC refitted on the columns it keeps
(``causalcore.studies.refit.refit_demos``, the study's BC config and seed: the study's own refit file is loaded where
it exists, else the refit is trained and cached), evaluated on the study's 20 evaluation episodes. Then Algorithm 3
runs for 50 episodes on the study's intervention episodes (``episode_seed(intervention_seed(seed), j)``, the search's
rng ``default_rng(seed)``, as ``policy_execution_rows``), once with pi_G the refit of G ("refits") and once with pi_G
the study's shared graph-conditional network ("shared", which with boltzmann repeats the study's own rows). It prints
each candidate refit's evaluation return, and for each arm and sampler the answer after 10, 20 and 50 episodes,
whether the answer drops all three previous-action bits, and the answer's reward as that arm acts with it (refits:
the candidate's refit; shared: the shared network, 20 evaluation episodes).

Measured (seeds 0-9, the study at 8,000 samples, its 0.95 line 0.9112 of normalized score; load 3-10 on 2 cores, about
190 s a seed with 6 refits trained): the shared arm with boltzmann repeats the study's rows (5798.6, the true graph on 2
of 10). Refits: reward 6416.7 (s.e. 37.4; normalized 0.9865) with boltzmann and 6440.1 (s.e. 39.9; 0.9902) with
Thompson, every seed above the line (shared: 5798.6 and 5798.1, 0.8898, 7 seeds above); all three previous-action
bits dropped after 10/20/50 episodes on 4/5/5 seeds (boltzmann) and 5/3/3 (Thompson), shared 3/3/2 and 4/4/4. The
refits' own table caps the second target: the true graph's refit (BC original) is the best of the 8 on 4 seeds only;
on seed 0 it is the second worst (4083 against 6558 for 011), elsewhere other candidates act within 100 of it or
above, so no search by returns drops all three bits on 8 of 10 seeds here.
"""

from __future__ import annotations

import json
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import pandas as pd
import torch

from causalcore.data import seeds as study_seeds
from causalcore.data.demonstrations import load_demos
from causalcore.data.paths import experts_dir
from causalcore.envs.environments import make_env, state_dims
from causalcore.envs.rollout import episode_seed, run_episodes
from causalcore.imitation.graph_conditional import GraphPolicy
from causalcore.imitation.serialize import load_policy, save_policy
from causalcore.search.graphs import to_bits
from causalcore.search.policy_execution import PolicyExecutionConfig, policy_execution_search
from causalcore.search.suspects import SuspectSubsets
from causalcore.studies.defaults import bc_config, env_defaults, env_suspects, study_defaults
from causalcore.studies.refit import Refit, refit_demos
from causalcore.studies.statistics import standard_error

ENV = "hopper"
N_EVAL = 20
CHECKPOINTS = (10, 20, 50)
CONFIGS = {"boltzmann": PolicyExecutionConfig(), "thompson": PolicyExecutionConfig(sampler="thompson"),
           "cyclic-simplest": PolicyExecutionConfig(sampler="cyclic", answer="simplest"),
           "thompson-simplest": PolicyExecutionConfig(sampler="thompson", answer="simplest")}


def one(paths: list[Path], what: str) -> Path:
    if len(paths) != 1:
        raise SystemExit(f"expected one {what}, found {[str(p) for p in paths]}")
    return paths[0]


def load_json(path: Path) -> dict | None:
    return json.loads(path.read_text()) if path.exists() else None


def evaluation_returns(act, seed: int) -> np.ndarray:
    """The returns of ``act`` on the study's ``N_EVAL`` evaluation episodes of ``seed`` (those its rows are scored on)."""
    return run_episodes(lambda: make_env(ENV, "confounded"), act, N_EVAL, study_seeds.evaluation_seed(seed)).returns


def candidate_refits(root: Path, cache: Path, seed: int, n_demos: int, space: SuspectSubsets) -> dict[str, dict]:
    """Each candidate's refit (``Refit``) and its evaluation: the study's own file where it has one, else trained here and cached."""
    pool = one(sorted((root / "demos" / ENV / "standard").glob(f"train-seed{seed}-n{n_demos}-*.parquet")), f"pool of seed {seed}")
    demos, out = None, {}
    for g in space.graphs():
        bits = to_bits(g)
        study = sorted((root / "refits" / ENV).glob(f"n{n_demos}-seed{seed}-{bits}-*.pt"))
        path = study[0] if study else cache / "refits" / f"n{n_demos}-seed{seed}-{bits}.pt"
        record = load_json(cache / "refits" / f"n{n_demos}-seed{seed}-{bits}.json")
        if not path.exists():
            demos = load_demos(pool, max_rows=n_demos) if demos is None else demos
            start = time.perf_counter()
            refit = refit_demos(demos, g, n_actions=demos.action.shape[1], bc=bc_config(ENV), seed=seed)
            path.parent.mkdir(parents=True, exist_ok=True)
            save_policy(refit.model, path)
            record = {"train_loss": refit.train_loss, "train_s": time.perf_counter() - start}
        refit = Refit(model=load_policy(path), graph=g, train_loss=float("nan"))
        if record is None or "reward" not in record:
            record = record or {}
            if study:  # the study's refits row: the same refit, the same evaluation episodes
                record.update(reward=float(pd.read_parquet(study[0].with_suffix(".parquet")).reward.iloc[0]), source="study")
            else:
                returns = evaluation_returns(refit.act, seed)
                record.update(reward=float(returns.mean()), eval_returns=returns.tolist(), source="bench")
            (cache / "refits").mkdir(parents=True, exist_ok=True)
            (cache / "refits" / f"n{n_demos}-seed{seed}-{bits}.json").write_text(json.dumps(record))
        out[bits] = {"refit": refit, **record}
    return out


def search(act_for, space: SuspectSubsets, seed: int, budget: int, config: PolicyExecutionConfig) -> dict:
    """Algorithm 3 over the suspects' bits, pi_G acting by ``act_for(graph [N]) -> act``; the study's intervention episodes and rng."""
    calls = 0
    make = lambda: make_env(ENV, "confounded")  # noqa: E731

    def episode_return(sub: np.ndarray) -> float:
        nonlocal calls
        ret = run_episodes(make, act_for(space.expand(sub)), 1, seed=episode_seed(study_seeds.intervention_seed(seed), calls)).returns[0]
        calls += 1
        return float(ret)

    history = policy_execution_search(episode_return, space.k, budget, np.random.default_rng(seed), config=config)
    return {"graphs": [to_bits(space.expand(g)) for g in history.graphs], "returns": history.values.tolist(),
            "answers": [to_bits(space.expand(np.array([int(c) for c in b]))) for b in history.best_graphs]}


def shared_network(root: Path, seed: int, n_demos: int):
    """The study's shared network of ``seed``: its file named as the flow names it (``StudyRun.per_seed``: the tag of
    the graph BC over the previous action's 8 subsets); other studies' networks (``--suspect all``) lie beside it."""
    from flows.shared import expert_sha, recorded_tag
    from tasks.cache import short_hash
    from tasks.experts import verify_expert

    space = SuspectSubsets(state_dims(ENV, "confounded")[0], env_suspects(ENV))
    graph_bc = replace(bc_config(ENV), **study_defaults(ENV)["graph_bc"], graphs="listed", listed=space.bit_strings(), keep=None)
    sha = expert_sha(verify_expert.fn(ENV, str(experts_dir(None))))
    tag = short_hash(graph_bc, "standard", sha, *recorded_tag(env_defaults(ENV).demonstrator, ENV))
    return load_policy(root / "models" / ENV / f"graph-policy-n{n_demos}-seed{seed}-{tag}.pt")


def shared_rewards(model, graphs, seed: int, known: dict) -> dict:
    """The shared network's evaluation return for each graph (cached in ``known``)."""
    for bits in graphs:
        if bits not in known:
            g = np.array([int(c) for c in bits], dtype=np.int8)
            known[bits] = float(evaluation_returns(GraphPolicy(model, g), seed).mean())
    return known


def run_seed(root: Path, cache: Path, seed: int, samplers: list[str], arms: list[str]) -> dict:
    n_demos, budget = env_defaults(ENV).n_demos, env_defaults(ENV).budget.episodes
    space = SuspectSubsets(state_dims(ENV, "confounded")[0], env_suspects(ENV))
    path = cache / f"seed{seed}.json"
    record = load_json(path) or {"seed": seed, "searches": {}, "shared_rewards": {}}
    start = time.perf_counter()
    refits = candidate_refits(root, cache, seed, n_demos, space)
    record["candidates"] = {b: {k: v for k, v in r.items() if k != "refit"} for b, r in refits.items()}
    shared = None
    for arm in arms:
        for sampler in samplers:
            key = f"{arm}/{sampler}"
            if key in record["searches"]:
                continue
            if arm == "refits":
                found = search(lambda g: refits[to_bits(g)]["refit"].act, space, seed, budget, CONFIGS[sampler])
            else:
                shared = shared or shared_network(root, seed, n_demos)
                found = search(lambda g, net=shared: GraphPolicy(net, g), space, seed, budget, CONFIGS[sampler])
                shared_rewards(shared, {found["answers"][c - 1] for c in CHECKPOINTS}, seed, record["shared_rewards"])
            record["searches"][key] = found
            path.write_text(json.dumps(record))
    record["seconds"] = time.perf_counter() - start
    path.write_text(json.dumps(record))
    return record


def report(record: dict) -> None:
    seed, cands = record["seed"], record["candidates"]
    print(f"seed {seed}: candidate refits (last 3 bits: eval return over {N_EVAL}) "
          + ", ".join(f"{b[-3:]} {c['reward']:.0f}" for b, c in cands.items()) + f"  ({record['seconds']:.0f} s)")
    for key, found in record["searches"].items():
        arm = key.split("/")[0]
        reward = (lambda b: cands[b]["reward"]) if arm == "refits" else (lambda b: record["shared_rewards"][b])
        answers = [found["answers"][c - 1] for c in CHECKPOINTS]
        print(f"  {key:18s} answers after {'/'.join(map(str, CHECKPOINTS))}: " + " ".join(a[-3:] for a in answers)
              + f"; dropped all 3: {answers[-1][-3:] == '000'}; reward {reward(answers[-1]):.0f}")


# The study's two ends of the normalized score (`ccil intervene --env hopper --seeds 10`, 20 evaluation episodes).
EXPERT, RANDOM = 6502.9, 110.1


def normalized(r: float) -> float:
    return (r - RANDOM) / (EXPERT - RANDOM)


def summary(root: Path, cache: Path, seeds: list[int]) -> None:
    """Per arm and sampler over ``seeds``: answers dropping all three bits after 10/20/50 episodes, the mean reward and
    normalized score of the answer after 50, and how many seeds reach 0.95 of BC original's normalized score."""
    refs = [float(pd.read_parquet(p).reward.iloc[0]) for p in (root / "references" / ENV).glob(f"original-n{env_defaults(ENV).n_demos}-seed*-*.parquet")]
    line = 0.95 * normalized(float(np.mean(refs)))  # the study's BC original, over all its seeds
    records = [json.loads((cache / f"seed{s}.json").read_text()) for s in seeds]
    print(f"BC original over the study's {len(refs)} seeds: {np.mean(refs):.1f} (normalized {normalized(np.mean(refs)):.4f}); the 0.95 line {line:.4f}")
    best = [max(r["candidates"].values(), key=lambda c: c["reward"])["reward"] for r in records]
    print(f"best candidate refit per seed, mean {np.mean(best):.1f}; the true graph's refit the best on "
          f"{sum(max(r['candidates'], key=lambda b: r['candidates'][b]['reward'])[-3:] == '000' for r in records)} seeds")
    for key in records[0]["searches"]:
        arm, dropped, rewards = key.split("/")[0], {c: 0 for c in CHECKPOINTS}, []
        for r in records:
            found = r["searches"][key]
            for c in CHECKPOINTS:
                dropped[c] += found["answers"][c - 1][-3:] == "000"
            last = found["answers"][-1]
            rewards.append(r["candidates"][last]["reward"] if arm == "refits" else r["shared_rewards"][last])
        scores = [normalized(x) for x in rewards]
        print(f"{key:18s} all three dropped after {'/'.join(map(str, CHECKPOINTS))}: {'/'.join(str(dropped[c]) for c in CHECKPOINTS)} of {len(records)}; "
              f"reward after 50 {np.mean(rewards):.1f} (s.e. {standard_error(pd.Series(rewards)):.1f}), normalized {np.mean(scores):.4f} "
              f"({'above' if np.mean(scores) >= line else 'below'} the line); seeds above the line {sum(x >= line for x in scores)}")


def export_returns(root: Path, cache: Path, seeds: list[int], out: Path) -> None:
    """Every candidate refit's ``N_EVAL`` evaluation returns per seed, as JSON {seed: {suspect bits: [returns]}}: the
    measured bandit of ``causalcore.search.bandits.MeasuredBandit``. A study's refit (its row holds only the mean) is
    played again on the same evaluation episodes, and its mean must reproduce the row's."""
    torch.set_num_threads(1)
    n_demos = env_defaults(ENV).n_demos
    space = SuspectSubsets(state_dims(ENV, "confounded")[0], env_suspects(ENV))
    table = {}
    for seed in seeds:
        refits = candidate_refits(root, cache, seed, n_demos, space)
        table[str(seed)] = {}
        for bits, r in refits.items():
            if "eval_returns" not in r:
                returns = evaluation_returns(r["refit"].act, seed)
                if not np.isclose(returns.mean(), r["reward"], rtol=1e-6):
                    raise SystemExit(f"seed {seed} graph {bits}: replayed mean {returns.mean():.3f}, the study's row {r['reward']:.3f}")
                r["eval_returns"] = returns.tolist()
                record = {k: v for k, v in r.items() if k != "refit"}
                (cache / "refits" / f"n{n_demos}-seed{seed}-{bits}.json").write_text(json.dumps(record))
            table[str(seed)][bits[-space.k:]] = [round(float(x), 1) for x in r["eval_returns"]]
        print(f"seed {seed}: " + ", ".join(f"{b} {np.mean(v):.0f} (sd {np.std(v):.0f})" for b, v in table[str(seed)].items()))
        sys.stdout.flush()
    out.write_text(json.dumps({"env": ENV, "n_demos": n_demos, "episodes_per_graph": N_EVAL, "returns": table}, indent=None) + "\n")


def main(root: Path, cache: Path, seeds: list[int], samplers: list[str], arms: list[str]) -> None:
    torch.set_num_threads(1)
    for seed in seeds:
        report(run_seed(root, cache, seed, samplers, arms))
        sys.stdout.flush()


if __name__ == "__main__":
    if len(sys.argv) == 5 and sys.argv[1] == "--summary":
        sys.exit(summary(Path(sys.argv[2]), Path(sys.argv[3]), [int(s) for s in sys.argv[4].split(",")]))
    if len(sys.argv) == 6 and sys.argv[1] == "--export":
        sys.exit(export_returns(Path(sys.argv[2]), Path(sys.argv[3]), [int(s) for s in sys.argv[4].split(",")], Path(sys.argv[5])))
    if len(sys.argv) not in (4, 5, 6):
        sys.exit(__doc__)
    main(Path(sys.argv[1]), Path(sys.argv[2]), [int(s) for s in sys.argv[3].split(",")],
         sys.argv[4].split(",") if len(sys.argv) > 4 else ["boltzmann"], sys.argv[5].split(",") if len(sys.argv) > 5 else ["refits", "shared"])
