"""Hopper's shared graph-conditional network against plain BC, lever by lever (issue 16, item 1).

usage: OMP_NUM_THREADS=1 nice -n 5 python bench/hopper_shared_levers.py RESULTS_ROOT OUT_DIR SEEDS LEVERS [EVAL_EPISODES]
       python bench/hopper_shared_levers.py --from-study RESULTS_ROOT OUT_DIR SEEDS
       python bench/hopper_shared_levers.py --pools RESULTS_ROOT SEEDS

    SEEDS: "0,1,2"; LEVERS: comma-separated names of ``LEVERS`` below, of ``ENSEMBLES`` (several networks of one
    lever, their actions averaged), or of ``BC_LEVERS`` (plain BC, original and confounded: "bc" the references'
    config, "bc-cosine" with its rate decayed; the ratios stay over "bc"'s).
    --from-study: the "bc" and "uniform" files of SEEDS from a finished ``ccil intervene --env hopper`` under
    RESULTS_ROOT instead (its references and true-graph/dropout rows, 10 evaluation episodes; the held-out MSE of
    its stored graph-conditional networks computed here), so that a screen need not refit what the study has.
    --pools: only the study's pools of SEEDS and its held-out test pool under RESULTS_ROOT/demos, collected as
    ``ccil intervene --env hopper`` collects them and under its names (a few seconds each), so that the "bc" lever
    and the others can run without the study.

On the intervention study's own pools (``RESULTS_ROOT``/demos, as ``ccil intervene --env hopper`` names them:
the first ``n_demos`` samples of each seed's pool; any larger pool of the seed holds them) and its held-out
test pool, each lever's network is trained (the study's ``graph_bc`` with the lever's overrides) and measured
acting with the true graph (the 11 state variables) and with all ones: held-out action MSE, and the mean return
over EVAL_EPISODES (default 10) evaluation episodes at the study's evaluation seed (those the BC references and
the true-graph rows use). One JSON file per (lever, seed) under OUT_DIR (the network beside it, .pt), skipped where it exists, so a run
resumes; then the table of every file under OUT_DIR is printed, per seed, BC original and confounded beside.
"""

from __future__ import annotations

import json
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import torch

from causalcore.data.demonstrations import load_demos
from causalcore.envs.environments import make_env, true_graph
from causalcore.envs.rollout import run_episodes
from causalcore.imitation.bc import graph_conditional, train_bc
from causalcore.imitation.graph_conditional import GraphPolicy
from causalcore.imitation.losses import dataset_loss
from causalcore.imitation.serialize import load_policy, save_policy
from causalcore.studies.defaults import bc_config, study_defaults
from causalcore.studies.diagnosis import eval_seed

ENV = "hopper"  # the default protocol: hopper-fs1 (frame skip 1, 2,000-step episodes, greedy expert)

TRUE_BITS, ONES_BITS = "1" * 11 + "000", "1" * 14  # Hopper's true graph: the 11 state variables, no previous action
# Overrides of the study's graph-conditional config (bc_config(ENV) with study_defaults(ENV)["graph_bc"]).
LEVERS: dict[str, dict] = {
    "uniform": {},  # today's: uniform graphs, 20,000 steps, hidden 256
    "keep0.5": dict(graphs="bernoulli", keep=0.5),  # uniform halves through the new sampler (a different stream)
    "keep0.8": dict(graphs="bernoulli", keep=0.8),
    "keep0.9": dict(graphs="bernoulli", keep=0.9),
    "keep0.95": dict(graphs="bernoulli", keep=0.95),
    "uniform-40k": dict(steps=40_000),
    "uniform-h512": dict(hidden=512),
    "keep0.8-40k": dict(graphs="bernoulli", keep=0.8, steps=40_000),
    "keep0.9-40k": dict(graphs="bernoulli", keep=0.9, steps=40_000),
    "keep0.9-h512": dict(graphs="bernoulli", keep=0.9, hidden=512),
    "uniform-cosine": dict(lr_schedule="cosine"),
    "keep0.7-cosine": dict(graphs="bernoulli", keep=0.7, lr_schedule="cosine"),
    "keep0.8-cosine": dict(graphs="bernoulli", keep=0.8, lr_schedule="cosine"),
    "keep0.9-cosine": dict(graphs="bernoulli", keep=0.9, lr_schedule="cosine"),
    "keep0.8-cosine-40k": dict(graphs="bernoulli", keep=0.8, lr_schedule="cosine", steps=40_000),
    "keep0.8-cosine-h512": dict(graphs="bernoulli", keep=0.8, lr_schedule="cosine", hidden=512),
    # The graph scaling and shifting every hidden layer (GraphConditionalMLP conditioning="film"), and Polyak
    # averaging of the weights (BCConfig ema), alone and with keep 0.8 and the cosine schedule.
    "film": dict(conditioning="film"),
    "film-keep0.8": dict(graphs="bernoulli", keep=0.8, conditioning="film"),
    "film-keep0.8-cosine": dict(graphs="bernoulli", keep=0.8, lr_schedule="cosine", conditioning="film"),
    "ema": dict(ema=0.999),
    "keep0.8-ema": dict(graphs="bernoulli", keep=0.8, ema=0.999),
    "keep0.8-cosine-ema": dict(graphs="bernoulli", keep=0.8, lr_schedule="cosine", ema=0.999),
    "film-keep0.8-ema": dict(graphs="bernoulli", keep=0.8, conditioning="film", ema=0.999),
    "film-keep0.8-cosine-ema": dict(graphs="bernoulli", keep=0.8, lr_schedule="cosine", conditioning="film", ema=0.999),
    # A first-layer term bilinear in the masked state and the graph (conditioning="bilinear").
    "bilinear": dict(conditioning="bilinear"),
    "bilinear-keep0.8-cosine": dict(graphs="bernoulli", keep=0.8, lr_schedule="cosine", conditioning="bilinear"),
    # The first layer's weights on the masked state any function of the graph (conditioning="hyper").
    "hyper": dict(conditioning="hyper"),
    "hyper-keep0.8-cosine": dict(graphs="bernoulli", keep=0.8, lr_schedule="cosine", conditioning="hyper"),
    # Every graph its own first-layer bias, drawn at random (conditioning="embedding").
    "embedding-keep0.8-cosine": dict(graphs="bernoulli", keep=0.8, lr_schedule="cosine", conditioning="embedding"),
    "embedding": dict(conditioning="embedding"),
    # Larger minibatches, the same samples seen (5,000 steps of 1,024): less of SGD's noise from the masked graphs' targets.
    "keep0.8-cosine-b1024": dict(graphs="bernoulli", keep=0.8, lr_schedule="cosine", batch_size=1024, steps=5000),
    "embedding2-keep0.8-cosine": dict(graphs="bernoulli", keep=0.8, lr_schedule="cosine", conditioning="embedding", embedding_scale=2.0),
    # A few named graphs alone (graphs="listed"): the true graph and all ones, half and half (a diagnostic: it knows
    # the true graph); every subset of the three previous-action bits with the 11 state bits kept (the graphs of a
    # search told which variables are suspects); all ones, the true graph and the 14 single drops.
    "ones+truth": dict(graphs="listed", listed=(TRUE_BITS, ONES_BITS)),
    "listed-suspect-subsets": dict(graphs="listed", listed=tuple("1" * 11 + f"{a}{b}{c}" for a in "01" for b in "01" for c in "01")),
    "listed-singles-true": dict(graphs="listed", listed=(ONES_BITS, TRUE_BITS) + tuple(ONES_BITS[:i] + "0" + ONES_BITS[i + 1:] for i in range(14))),
}
# Measured on this machine (2 shared cores), the study's pools, 10 evaluation episodes; the true graph's return over
# BC original's ("bc", retrained here: 4935, 6498, 6393 on seeds 0-2), the mean of the per-seed ratios, seeds 0-2:
# keep0.8-cosine 0.32 (over seeds 0-9: 0.31), film 0.26, film-keep0.8-cosine 0.31, ema 0.23, keep0.8-cosine-ema
# 0.33, bilinear 0.24, bilinear-keep0.8-cosine 0.35, hyper-keep0.8-cosine 0.29, embedding-keep0.8-cosine 0.51
# (over seeds 0-9: 0.37), embedding2-keep0.8-cosine 0.34, keep0.8-cosine-b1024 0.20; the diagnostics
# truth-only 0.93, ones+truth 0.94 (over seeds 0-9: 1.00, all ones 5588 against BC confounded 5262), truth+keep0.8 0.37. The true graph's state-Jacobian gain on seed 0
# (bench/hopper_state_gain.py; BC original 0.97, the expert 3.37): 0.58-0.64 for every lever trained on masked
# graphs (truth+keep0.8 included), 0.93-0.94 for truth-only and ones+truth. Graphs that mask state variables pull the
# true graph's function flat even when the true graph is half of the training graphs, and none of the conditionings
# here undid it. Graphs that drop one state variable each pull less: listed-singles-true 0.84 (0.94, 0.69, 0.88);
# listed-suspect-subsets, which drops none, 1.07 (1.27, 0.95, 0.97), all ones 5288; over seeds 0-9 0.99, all ones 5316
# against BC confounded 5262.
# Diagnostics, not candidates (they know the true graph): the shared network's config trained on the graphs named
# here instead of its own distribution ("truth": the true graph alone; "truth+keep0.8": half the true graph, half
# keep 0.8's; "ones+truth" is the listed lever above), to tell the many graphs' share of the gap
# from that of the training budget (20,000 steps), and the true graph's rarity from the other graphs' pull.
DIAGNOSTIC_GRAPHS: dict[str, str] = {"truth-only": "truth", "truth+keep0.8": "truth+keep0.8"}
for _name in DIAGNOSTIC_GRAPHS:
    LEVERS[_name] = {}


def diagnostic_graphs(kind: str):
    """A stand-in for bc.training_graphs drawing only the graphs of ``kind`` (DIAGNOSTIC_GRAPHS)."""
    truth = torch.as_tensor(true_graph(ENV, "confounded"), dtype=torch.float32)

    def draw(config, n: int, n_vars: int, generator: torch.Generator) -> torch.Tensor:
        if kind == "truth":
            return truth.expand(n, n_vars).clone()
        pick = torch.randint(0, 2, (n, 1), generator=generator).float()  # 1: keep 0.8's graph, 0: the true graph
        return pick * (torch.rand((n, n_vars), generator=generator) < 0.8).float() + (1 - pick) * truth

    return draw


# Ensembles: (the lever, members) whose actions are averaged, member i trained at seed + 1000 i on the same pool
# (member 0 is the lever's own network, read from its .pt under OUT_DIR where that exists).
ENSEMBLES: dict[str, tuple[str, int]] = {"keep0.8-cosine-x3": ("keep0.8-cosine", 3)}
# Overrides of plain BC's config (bc_config(ENV)) for the "bc" references under a training lever: "bc-cosine".
BC_LEVERS: dict[str, dict] = {"bc": {}, "bc-cosine": dict(lr_schedule="cosine"), "bc-20k": dict(steps=20_000)}


class MeanAction(torch.nn.Module):
    """An ensemble of graph-conditional networks acting as one: the mean of their actions."""

    def __init__(self, members: list[torch.nn.Module]):
        super().__init__()
        self.members = torch.nn.ModuleList(members)
        self.n_vars, self.discrete = members[0].n_vars, members[0].discrete

    def forward(self, x: torch.Tensor, graph: torch.Tensor) -> torch.Tensor:
        return torch.stack([member(x, graph) for member in self.members]).mean(0)


def pool_path(root: Path, n_demos: int, seed: int) -> Path:
    """The seed's training pool with at least ``n_demos`` samples (the study's own, or a larger one of the same seed)."""
    for folder in (root / "demos" / ENV / "standard", root / "demos" / "hopper-fs1" / "standard"):
        for path in sorted(folder.glob(f"train-seed{seed}-n*-fs1-h2000.parquet")):
            if int(path.name.split("-n")[1].split("-")[0]) >= n_demos:
                return path
    raise FileNotFoundError(f"no fs1 training pool of seed {seed} with {n_demos} samples under {root}/demos")


def test_path(root: Path) -> Path:
    return next((root / "demos" / ENV / "standard").glob("test-seed10000-n5000-*-fs1-h2000.parquet"))


def returns(model, setting: str, graph, seed: int, n_episodes: int) -> float:
    return float(run_episodes(lambda: make_env(ENV, setting), GraphPolicy(model, graph), n_episodes, eval_seed(seed)).returns.mean())


def measure(root: Path, lever: str, seed: int, n_episodes: int, model_path: Path) -> dict:
    n_demos = study_defaults(ENV)["n_demos"]
    demos = load_demos(pool_path(root, n_demos, seed), max_rows=n_demos)
    test = load_demos(test_path(root))
    k = demos.action.shape[1]
    start = time.perf_counter()
    if lever in BC_LEVERS:  # plain BC, the references' config (with the lever's overrides), each setting on its own inputs
        out = {}
        for setting in ("original", "confounded"):
            model = train_bc(demos.states(setting), demos.action, discrete=False, n_actions=k, config=bc_config(ENV, BC_LEVERS[lever]), seed=seed,
                             episodes=demos.episode).model
            out[f"mse_{setting}"] = dataset_loss(model, test.states(setting), test.action)
            out[f"return_{setting}"] = returns(model, setting, None, seed, n_episodes)
        return {**out, "seconds": time.perf_counter() - start}
    base, n_members = ENSEMBLES.get(lever, (lever, 1))
    config = graph_conditional(replace(bc_config(ENV, study_defaults(ENV)["graph_bc"]), **LEVERS[base]))

    def fitted_network(member: int) -> torch.nn.Module:
        own = model_path.with_name(f"{base}-seed{seed}.pt")
        if member == 0 and n_members > 1 and own.exists():
            return load_policy(own)
        import causalcore.imitation.bc as bc_module

        drawn = bc_module.training_graphs
        if base in DIAGNOSTIC_GRAPHS:
            bc_module.training_graphs = diagnostic_graphs(DIAGNOSTIC_GRAPHS[base])
        try:
            network = train_bc(demos.states("confounded"), demos.action, discrete=False, n_actions=k, config=config, seed=seed + 1000 * member,
                               episodes=demos.episode).model
        finally:
            bc_module.training_graphs = drawn
        save_policy(network, model_path if n_members == 1 else model_path.with_name(f"{lever}-seed{seed}-member{member}.pt"))
        return network

    members = [fitted_network(member) for member in range(n_members)]
    model = members[0] if n_members == 1 else MeanAction(members)
    fitted = time.perf_counter() - start
    truth, ones = true_graph(ENV, "confounded"), np.ones(len(true_graph(ENV, "confounded")), dtype=np.int8)
    states = test.states("confounded")
    return dict(
        config=config.to_dict(), **({"members": n_members} if n_members > 1 else {}),
        **({"graphs_drawn": DIAGNOSTIC_GRAPHS[base]} if base in DIAGNOSTIC_GRAPHS else {}), fit_seconds=fitted,
        mse_true=dataset_loss(model, states, test.action, truth), mse_ones=dataset_loss(model, states, test.action, ones),
        return_true=returns(model, "confounded", truth, seed, n_episodes), return_ones=returns(model, "confounded", ones, seed, n_episodes),
        seconds=time.perf_counter() - start,
    )


def table(out_dir: Path) -> None:
    """Per lever and seed: the network's held-out MSE and return (true graph, all ones), BC's beside it, and the
    true graph's return over BC original's; then each lever's means (of the seeds that have BC's file too)."""
    by_lever: dict[str, dict[int, dict]] = {}
    for path in sorted(out_dir.glob("*.json")):
        lever, seed = path.stem.rsplit("-seed", 1)
        by_lever.setdefault(lever, {})[int(seed)] = json.loads(path.read_text())
    bc = by_lever.pop("bc", {})
    variants = {name: by_lever.pop(name) for name in BC_LEVERS if name != "bc" and name in by_lever}  # plain BC under a training lever
    for variant, rows in variants.items():
        for seed, r in sorted(rows.items()):
            ratio = f" | original / bc's {r['return_original'] / bc[seed]['return_original']:.2f}" if seed in bc else ""
            print(f"{variant:14s} {seed:4d}  original {r['mse_original']:.2e}, return {r['return_original']:.0f}; "
                  f"confounded {r['mse_confounded']:.2e}, return {r['return_confounded']:.0f}{ratio}")
    print("lever          seed  mse_true  mse_ones  ret_true  ret_ones | bc_orig mse  bc_conf mse  ret_orig  ret_conf | true/orig")
    for lever in sorted(by_lever, key=lambda n: list(LEVERS).index(n) if n in LEVERS else len(LEVERS) + list(ENSEMBLES).index(n) if n in ENSEMBLES else 99):
        paired = sorted(seed for seed in by_lever[lever] if seed in bc)
        for seed, r in sorted(by_lever[lever].items()):
            b = bc.get(seed)
            ref = f"{b['mse_original']:.2e}  {b['mse_confounded']:.2e}  {b['return_original']:8.0f}  {b['return_confounded']:8.0f}" if b else " " * 44
            ratio = f"{r['return_true'] / b['return_original']:.2f}" if b else ""
            print(f"{lever:14s} {seed:4d}  {r['mse_true']:.2e}  {r['mse_ones']:.2e}  {r['return_true']:8.0f}  {r['return_ones']:8.0f} | {ref} | {ratio}")
        if paired:
            rs, bs = [by_lever[lever][s] for s in paired], [bc[s] for s in paired]
            mean = lambda rows, key: float(np.mean([row[key] for row in rows]))  # noqa: E731
            print(f"{lever:14s} mean over seeds {paired}: mse {mean(rs, 'mse_true'):.2e} / {mean(rs, 'mse_ones'):.2e}, "
                  f"return {mean(rs, 'return_true'):.0f} / {mean(rs, 'return_ones'):.0f} (BC original {mean(bs, 'return_original'):.0f}, "
                  f"confounded {mean(bs, 'return_confounded'):.0f}); true / BC original per seed, mean "
                  f"{np.mean([r['return_true'] / b['return_original'] for r, b in zip(rs, bs, strict=True)]):.2f}")
            for variant, rows in variants.items():  # the same ratio over BC's original under a training lever
                if all(seed in rows for seed in paired):
                    print(f"{'':14s} true / {variant} original per seed: "
                          + ", ".join(f"{by_lever[lever][s]['return_true'] / rows[s]['return_original']:.2f}" for s in paired)
                          + f"; mean {np.mean([by_lever[lever][s]['return_true'] / rows[s]['return_original'] for s in paired]):.2f}")


def from_study(root: str, out_dir: str, seeds: str) -> None:
    """The "bc" and "uniform" files of ``seeds`` from a finished study's rows and models (see the usage)."""
    import pandas as pd

    root_path, out = Path(root), Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    test = load_demos(test_path(root_path))
    truth = true_graph(ENV, "confounded")
    for seed in map(int, seeds.split(",")):
        refs = {}
        for setting in ("original", "confounded"):
            [path] = (root_path / "references" / ENV).glob(f"{setting}-n{study_defaults(ENV)['n_demos']}-seed{seed}-*.parquet")
            refs[setting] = pd.read_parquet(path).iloc[0]
        (out / f"bc-seed{seed}.json").write_text(json.dumps(
            {f"{k}_{s}": float(refs[s][c]) for s in refs for k, c in (("mse", "test_loss"), ("return", "reward"))} | {"source": "study references"}, indent=1))
        rows = {m: pd.read_parquet(next((root_path / "interventions" / ENV).glob(f"{m}-uniform-n*-seed{seed}-*.parquet"))).iloc[0]
                for m in ("true-graph", "dropout")}
        [model_path] = (root_path / "models" / ENV).glob(f"graph-policy-n*-seed{seed}-*.pt")
        model = load_policy(model_path)
        states = test.states("confounded")
        (out / f"uniform-seed{seed}.json").write_text(json.dumps(dict(
            mse_true=dataset_loss(model, states, test.action, truth), mse_ones=dataset_loss(model, states, test.action, np.ones_like(truth)),
            return_true=float(rows["true-graph"].reward), return_ones=float(rows["dropout"].reward), source=f"study rows and {model_path.name}"), indent=1))
    table(out)


def pools(root: str, seeds: str) -> None:
    """The study's training pools of ``seeds`` and its held-out test pool, as the intervention flow writes them."""
    from causalcore.data import experts as core_experts
    from causalcore.data.collection import collect_demos, demonstrator_policy
    from causalcore.data.demonstrations import save_demos
    from causalcore.data.paths import experts_dir
    from causalcore.data.seeds import HELD_OUT
    from flows.shared import demos_path, expert_sha

    sha = expert_sha(core_experts.verify_expert(ENV, str(experts_dir())))
    expert = core_experts.load_expert(ENV, str(experts_dir()))
    for role, n, seed in [("test", 5000, HELD_OUT)] + [("train", study_defaults(ENV)["n_demos"], int(s)) for s in seeds.split(",")]:
        path = Path(demos_path(root, ENV, "standard", role, seed, n, sha, "greedy"))
        if not path.exists():
            path.parent.mkdir(parents=True, exist_ok=True)
            save_demos(collect_demos(ENV, demonstrator_policy(expert, "greedy", seed), n, seed=seed, start="standard"), path)
            print(path, flush=True)


def main(root: str, out_dir: str, seeds: str, levers: str, n_episodes: str = "10") -> None:
    torch.set_num_threads(1)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    for lever in levers.split(","):
        if lever not in BC_LEVERS and lever not in LEVERS and lever not in ENSEMBLES:
            print(f"unknown lever {lever!r}; one of {', '.join([*BC_LEVERS, *LEVERS, *ENSEMBLES])}", file=sys.stderr)
            raise SystemExit(2)
        for seed in map(int, seeds.split(",")):
            path = out / f"{lever}-seed{seed}.json"
            if path.exists():
                continue
            result = measure(Path(root), lever, seed, int(n_episodes), path.with_suffix(".pt"))
            tmp = path.with_suffix(".tmp")
            tmp.write_text(json.dumps(result, indent=1))
            tmp.rename(path)
            print(f"{lever} seed {seed}: " + ", ".join(f"{k} {v:.4g}" for k, v in result.items() if isinstance(v, float)), flush=True)
    table(out)


if __name__ == "__main__":
    {"--from-study": from_study, "--pools": pools}.get(sys.argv[1], main)(*(sys.argv[2:] if sys.argv[1].startswith("--") else sys.argv[1:]))
