"""Hopper's search over all 14 bits in two stages (issue 16): rank every graph with the uniform-trained network,
then retrain the network on the few best and search among them.

usage: OMP_NUM_THREADS=1 nice -n 5 python bench/hopper_two_stage.py RESULTS_ROOT OUT_DIR SEEDS [K]

    RESULTS_ROOT: a ``ccil intervene --env hopper`` results folder, read only (its pools under demos/, its BC
    references under references/hopper); OUT_DIR: this bench's networks and one JSON per (seed, K), reused
    where they exist; SEEDS: "0,1,2"; K: the stage-1 graphs stage 2 keeps (default 8); "K+" adds two more
    candidates, stage 1's densest answer (ExpertQueryConfig answer="densest") and the union of its top K.

Per seed, on the study's pool:
  stage 1: the study's graph network (graph_bc, uniform graphs, as ``--suspect all`` trains it); pi_mix over all
    2^14 graphs for 20 episodes with 30% random actions, states within a standardized distance 1 of the
    demonstrations only (HOPPER_THESIS' ExpertQueryConfig), the most disputed first, labelled by the expert
    (as ``StudyContext.disputed_labels``); Algorithm 1 over all 2^14 graphs on the first 250 labels (and 500):
    the true graph's rank by loss, the top graphs.
  stage 2: a fresh network of the same config on graphs="listed": the top K of stage 1 (on 250 labels) and
    all ones; pi_mix over those candidates (20 episodes, same settings, its own stream), 250 new labels (500 in
    all), Algorithm 1 over the candidates -> the answer (also scored on stage 1's labels and the new ones together).
  evaluation, 10 episodes at the study's evaluation seed: the answer acting through the stage-2 network, the true
    graph through it where it is a candidate, a fresh BC refit on the answer's columns (causalcore.studies.refit;
    on the true graph that is BC original itself, on all ones BC confounded), and the study's BC references
    (their stored networks, re-run on the same 10 episodes; the rows' own 20-episode means beside).
Prints one line per seed and a summary over the seeds of OUT_DIR's JSON files with this K.
Also stage 1's main-effects graph (``main_effects``: the exact linear model of log L over all 2^14 graphs, its mode),
a one-stage answer, with its refit.

Measured (seeds 0-9, the study's pools, 10 evaluation episodes; 2 shared cores at load 5-9, 75-250 s a seed with the
networks cached under OUT_DIR, 50 s more for each network fitted; the exact pass over 2^14 graphs and 500 labels 41 s):
  stage 1 ranks the true graph 57th-683rd of 16,384 on 250 labels (62nd-706th on 500): never in the top 8 or 16.
    Each of the 16 best graphs on every seed drops all three previous-action bits, and 1-8 state variables besides
    (the argmin 2-8; on the queried states near the gait many state variables are redundant).
  K=8 (the top 8 and all ones): the answer drops the previous action on 10 of 10 seeds, never the truth, hamming 3-7;
    its return through the stage-2 network 2506 (0.43 of BC original's 5880 as a ratio of means, 0.45 the mean of
    per-seed ratios), its refit 3650 (0.62, 0.66); BC confounded 5262 (0.89, 0.92).
  K=8+ (stage 1's densest, the top 8's union and the main-effects graph added): the answer is stage 1's main-effects
    graph (on 250 labels) on 8 seeds (densest-within-noise: 10), the truth on 2 (densest: 4), hamming 0-4 (0-2), the
    previous action dropped on 10; all ones never chosen; stage-2 network
    2014 (0.34); refit 5073 (0.86, 0.88), densest's refit 5460 (0.93, 0.95).
  stage 1's main effects alone, 500 labels: the truth on 4 seeds, hamming 0-2 (0-2 on 250 labels too), the previous
    action dropped on 10; refit 5630 (0.96, 0.99). The main-effects graph carries the search; stage 2's network
    (many candidates drop state variables) acts far below the refit.
  At 8,000 samples (the study's default since; seeds 0-4, K=8+, same settings): stage 1's main-effects graph is the
    true graph on 5 of 5 seeds at 250 and at 500 labels (the argmin ranks it 49th-464th); its refit is BC original
    itself, 5991 (1.00); stage 2's answer acts at 3432 through its network (0.57), refit 5191 (0.87).
  K=16, seeds 0-2 (BC original 5942): never the truth, hamming 2-7 (densest 1-5), refit 3619 (0.61), densest's 5166
    (0.87); K=16+: hamming 2, 0, 3, stage-2 network 4375 (0.74), refit 6280 (1.06); main effects' refit 5939 (1.00).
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

from causalcore.data.demonstrations import load_demos
from causalcore.data.experts import load_expert
from causalcore.data.paths import experts_dir
from causalcore.data.seeds import disputed_seed
from causalcore.envs.environments import make_env
from causalcore.envs.rollout import run_episodes
from causalcore.imitation.bc import graph_conditional, train_bc
from causalcore.imitation.graph_conditional import GraphPolicy
from causalcore.imitation.serialize import load_policy, save_policy
from causalcore.search.disagreement import collect_pi_mix_states, most_disputed
from causalcore.search.expert_query import (
    expert_on_original_states,
    expert_query_exact,
    expert_query_exact_incremental,
)
from causalcore.search.graphs import Categorical, Uniform, from_bits, graph_index, hamming, to_bits
from causalcore.search.support import DemonstrationSupport
from causalcore.studies.defaults import bc_config, study_defaults
from causalcore.studies.diagnosis import eval_seed
from causalcore.studies.refit import refit_demos

sys.path.insert(0, str(Path(__file__).parent))
from hopper_shared_levers import ENV, ONES_BITS, TRUE_BITS, pool_path  # noqa: E402

N_STATE, N_VARS = 11, 14
Q1, Q1_MORE, Q2 = 250, 500, 250
N_EVAL, N_MIX = 10, 20
STAGE2_STREAM = 1  # stage 2's pi_mix episodes: disputed_seed(seed) + 1000 * this, apart from stage 1's


def network(demos, seed: int, config, path: Path):
    """The graph network of ``config`` on the confounded pool, trained once and kept at ``path``."""
    if path.exists():
        return load_policy(path)
    model = train_bc(demos.states("confounded"), demos.action, discrete=False, n_actions=demos.action.shape[1], config=graph_conditional(config),
                     seed=seed, episodes=demos.episode).model
    save_policy(model, path)
    return model


def disputed(model, mix, demos, expert, m: int, seed: int, rng) -> tuple[np.ndarray, np.ndarray, int]:
    """The m most disputed pi_mix states within the support (most disputed first), their labels, and how many were eligible."""
    query = study_defaults(ENV)["budget"].expert_query
    states = collect_pi_mix_states(lambda: make_env(ENV, "confounded"), model, mix, N_MIX, seed, rng, action_noise=query.action_noise)
    eligible = DemonstrationSupport(demos.states("original"), query.support_radius).contains(states[:, :N_STATE])
    order = most_disputed(model, states, min(m, int(eligible.sum())), mix, rng, eligible=eligible)
    return states[order], expert_on_original_states(expert.act, N_STATE)(states[order]), int(eligible.sum())


def graph_return(model, graph, seed: int, setting: str = "confounded") -> float:
    return float(run_episodes(lambda: make_env(ENV, setting), GraphPolicy(model, graph), N_EVAL, eval_seed(seed)).returns.mean())


def references(root: Path, seed: int) -> dict:
    """BC original / confounded of the study: its rows' means and its stored networks on our 10 episodes."""
    out = {}
    for setting in ("original", "confounded"):
        [path] = (root / "references" / ENV).glob(f"{setting}-n{study_defaults(ENV)['n_demos']}-seed{seed}-*.parquet")
        out[f"bc_{setting}_row"] = float(pd.read_parquet(path).reward.iloc[0])
        out[f"bc_{setting}"] = graph_return(load_policy(path.with_suffix(".pt")), None, seed, setting)
    return out


def stage1(model, demos, expert, seed: int) -> dict:
    rng = np.random.default_rng(seed)
    states, labels, n_eligible = disputed(model, Uniform(N_VARS), demos, expert, Q1_MORE, disputed_seed(seed), rng)
    start = time.perf_counter()
    scores = expert_query_exact_incremental(model, states, labels, sorted({min(Q1, len(states)), len(states)}), answer="densest")
    out = dict(n_eligible=n_eligible, n_labels=len(states), exact_seconds=time.perf_counter() - start)
    truth = int(graph_index(from_bits(TRUE_BITS)))
    for s in scores:
        order = np.argsort(s.losses, kind="stable")
        effects = main_effects(s.graphs, s.losses)
        out[f"q{s.n_queries}"] = dict(true_rank=int((s.losses < s.losses[truth]).sum()) + 1, true_loss=float(s.losses[truth]), densest=s.best_bits,
                                      effects=effects.round(5).tolist(), main_effects=to_bits(effects < 0),
                                      top=[[to_bits(s.graphs[i]), float(s.losses[i])] for i in order[:64]])
    out["_states"], out["_labels"] = states[:Q1], labels[:Q1]
    return out


def main_effects(graphs: np.ndarray, losses: np.ndarray) -> np.ndarray:
    """Each variable's mean log loss over the graphs that keep it less that over those that drop it: [N]. Over all
    2^N graphs this is the least-squares linear model of log L(G) (Algorithm 2's model, ``log_loss``) fitted
    exactly, and keeping the variables with a negative effect is that model's mode."""
    log_loss = np.log(np.maximum(losses, 1e-12))  # [K]
    return np.array([log_loss[graphs[:, i] == 1].mean() - log_loss[graphs[:, i] == 0].mean() for i in range(graphs.shape[1])])


def union(bit_strings: list[str]) -> str:
    """Every variable some of the graphs keep."""
    return to_bits(np.stack([from_bits(b) for b in bit_strings]).max(axis=0))


def stage2(model1_states, model1_labels, candidates: list[str], demos, expert, seed: int, path: Path) -> tuple[dict, object]:
    config = replace(bc_config(ENV, study_defaults(ENV)["graph_bc"]), graphs="listed", listed=tuple(candidates), keep=None)
    start = time.perf_counter()
    model = network(demos, seed, config, path)
    out = dict(fit_seconds=time.perf_counter() - start)
    cand = np.stack([from_bits(b) for b in candidates])
    probs = np.zeros(2**N_VARS)
    probs[graph_index(cand)] = 1.0
    rng = np.random.default_rng([seed, STAGE2_STREAM])
    states, labels, out["n_eligible"] = disputed(model, Categorical.from_probs(probs), demos, expert, Q2, disputed_seed(seed) + 1000 * STAGE2_STREAM, rng)
    [scores] = expert_query_exact_incremental(model, states, labels, [len(states)], graphs=cand, answer="densest")
    both = expert_query_exact(model, np.concatenate([model1_states, states]), np.concatenate([model1_labels, labels]), graphs=cand)
    out.update(n_labels=len(states), answer=to_bits(cand[int(np.argmin(scores.losses))]), answer_densest=scores.best_bits,
               answer_all_labels=both.best_bits, losses={b: float(x) for b, x in zip(candidates, scores.losses, strict=True)})
    return out, model


def run_seed(root: Path, out_dir: Path, seed: int, k: int, plus: bool, expert) -> dict:
    n_demos = study_defaults(ENV)["n_demos"]
    demos = load_demos(pool_path(root, n_demos, seed), max_rows=n_demos)
    t0 = time.perf_counter()
    model1 = network(demos, seed, bc_config(ENV, study_defaults(ENV)["graph_bc"]), out_dir / f"uniform-seed{seed}.pt")
    t_fit1 = time.perf_counter() - t0
    s1 = stage1(model1, demos, expert, seed)
    t_s1 = time.perf_counter() - t0 - t_fit1
    q1 = s1[f"q{min(Q1, s1['n_labels'])}"]
    ranked = [b for b, _ in q1["top"]]
    # "plus": stage 1's densest answer, the top K's union and the main-effects graph too
    extra = [q1["densest"], union(ranked[:k]), q1["main_effects"]] if plus else []
    candidates = list(dict.fromkeys(ranked[:k] + [ONES_BITS] + extra))
    s2, model2 = stage2(s1.pop("_states"), s1.pop("_labels"), candidates, demos, expert, seed, out_dir / f"stage2-{tag(k, plus)}-seed{seed}.pt")
    t_s2 = time.perf_counter() - t0 - t_fit1 - t_s1
    ev = dict(answer_return=graph_return(model2, from_bits(s2["answer"]), seed), densest_return=graph_return(model2, from_bits(s2["answer_densest"]), seed),
              true_return_stage2=graph_return(model2, from_bits(TRUE_BITS), seed) if TRUE_BITS in candidates else None, **references(root, seed))
    refits: dict[str, float] = {TRUE_BITS: ev["bc_original"], ONES_BITS: ev["bc_confounded"]}  # the refit on these is BC original / confounded itself

    def refit_return(bits: str) -> float:
        if bits not in refits:
            refit = refit_demos(demos, from_bits(bits), n_actions=demos.action.shape[1], bc=bc_config(ENV), seed=seed)
            refits[bits] = float(run_episodes(lambda: make_env(ENV, "confounded"), refit.act, N_EVAL, eval_seed(seed)).returns.mean())
        return refits[bits]

    ev.update(refit_return=refit_return(s2["answer"]), densest_refit_return=refit_return(s2["answer_densest"]),
              stage1_densest_refit_return=refit_return(s1[f"q{s1['n_labels']}"]["densest"]),
              stage1_effects_refit_return=refit_return(s1[f"q{s1['n_labels']}"]["main_effects"]))
    return dict(seed=seed, k=k, plus=plus, candidates=candidates, true_in_top_k=TRUE_BITS in ranked[:k], stage1=s1, stage2=s2, eval=ev,
                seconds=dict(fit1=t_fit1, stage1=t_s1, stage2=t_s2, total=time.perf_counter() - t0))


def tag(k: int, plus: bool) -> str:
    return f"k{k}" + ("-plus" if plus else "")


def short(bits: str) -> str:
    """A graph as its hamming to the truth and its previous-action bits: "h3/000"."""
    return f"{bits} (h{hamming(from_bits(bits), from_bits(TRUE_BITS))}/{bits[N_STATE:]})"


def line(r: dict) -> str:
    s1, s2, ev = r["stage1"], r["stage2"], r["eval"]
    q1, q5 = s1[f"q{min(Q1, s1['n_labels'])}"], s1[f"q{s1['n_labels']}"]
    true2 = ev["true_return_stage2"]
    return (f"seed {r['seed']} {tag(r['k'], r['plus'])}: stage 1 ({s1['n_labels']} of {s1['n_eligible']} eligible) true rank {q1['true_rank']} @{min(Q1, s1['n_labels'])}, "
            f"{q5['true_rank']} @{s1['n_labels']}, densest {short(q1['densest'])} / {short(q5['densest'])}; truth in top-{r['k']} {r['true_in_top_k']}, "
            f"{len(r['candidates'])} candidates\n    stage 2: argmin {short(s2['answer'])} return {ev['answer_return']:.0f}, refit {ev['refit_return']:.0f}; "
            f"densest {short(s2['answer_densest'])} return {ev['densest_return']:.0f}, refit {ev['densest_refit_return']:.0f}; on both stages' labels "
            f"{short(s2['answer_all_labels'])}; true graph via stage 2 {'-' if true2 is None else round(true2)}\n"
            f"    stage-1 densest @{s1['n_labels']} refit {ev['stage1_densest_refit_return']:.0f}; main effects {short(q1.get('main_effects', '-' * 14))} / "
            f"{short(q5.get('main_effects', '-' * 14))} refit {ev.get('stage1_effects_refit_return', float('nan')):.0f}; BC original {ev['bc_original']:.0f} "
            f"(row {ev['bc_original_row']:.0f}), confounded {ev['bc_confounded']:.0f}; {r['seconds']['total']:.0f} s")


def summary(out_dir: Path, k: int, plus: bool) -> None:
    rows = [json.loads(p.read_text()) for p in sorted(out_dir.glob(f"two-stage-{tag(k, plus)}-seed*.json"), key=lambda p: int(p.stem.rsplit("seed", 1)[1]))]
    if not rows:
        return
    ev = lambda key: np.array([r["eval"][key] for r in rows], dtype=float)  # noqa: E731
    print(f"{tag(k, plus)}, seeds {[r['seed'] for r in rows]}: truth in stage-1 top-{k} on {sum(r['true_in_top_k'] for r in rows)}")
    answers = {"stage-2 argmin": [r["stage2"]["answer"] for r in rows], "stage-2 densest": [r["stage2"]["answer_densest"] for r in rows],
               f"stage-1 densest @{Q1_MORE}": [r["stage1"][f"q{r['stage1']['n_labels']}"]["densest"] for r in rows],
               f"stage-1 densest @{Q1}": [r["stage1"][f"q{min(Q1, r['stage1']['n_labels'])}"]["densest"] for r in rows],
               f"stage-1 main effects @{Q1_MORE}": [r["stage1"][f"q{r['stage1']['n_labels']}"].get("main_effects") for r in rows],
               f"stage-1 main effects @{Q1}": [r["stage1"][f"q{min(Q1, r['stage1']['n_labels'])}"].get("main_effects") for r in rows]}
    for name, found in answers.items():
        if None in found:  # a file written before this answer was recorded
            continue
        print(f"  {name}: the truth on {sum(a == TRUE_BITS for a in found)}, all three previous-action bits dropped on "
              f"{sum(a[N_STATE:] == '000' for a in found)}, hamming {[hamming(from_bits(a), from_bits(TRUE_BITS)) for a in found]}")
    bc = ev("bc_original")
    for key in ("answer_return", "refit_return", "densest_return", "densest_refit_return", "stage1_densest_refit_return", "stage1_effects_refit_return",
                "bc_confounded"):
        if any(key not in r["eval"] for r in rows):
            continue
        print(f"  {key}: mean {ev(key).mean():.0f} against BC original {bc.mean():.0f}: ratio of means {ev(key).mean() / bc.mean():.2f}, "
              f"mean of per-seed ratios {np.mean(ev(key) / bc):.2f}")


def main(root: Path, out_dir: Path, seeds: list[int], k: int, plus: bool) -> None:
    torch.set_num_threads(1)
    out_dir.mkdir(parents=True, exist_ok=True)
    expert = load_expert(ENV, experts_dir())
    for seed in seeds:
        path = out_dir / f"two-stage-{tag(k, plus)}-seed{seed}.json"
        if not path.exists():
            tmp = path.with_suffix(".tmp")
            tmp.write_text(json.dumps(run_seed(root, out_dir, seed, k, plus, expert), indent=1))
            tmp.rename(path)
        print(line(json.loads(path.read_text())), flush=True)
    summary(out_dir, k, plus)


if __name__ == "__main__":
    if len(sys.argv) not in (4, 5):
        sys.exit(__doc__)
    k_arg = sys.argv[4] if len(sys.argv) == 5 else "8"
    main(Path(sys.argv[1]), Path(sys.argv[2]), [int(s) for s in sys.argv[3].split(",")], int(k_arg.removesuffix("+")), k_arg.endswith("+"))
