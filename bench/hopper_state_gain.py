"""How steeply Hopper's imitators answer a change of state (issue 16, item 1): the state-Jacobian gain.

usage: OMP_NUM_THREADS=1 python bench/hopper_state_gain.py RESULTS_ROOT LEVERS_DIR SEED [LEVERS]

On 500 held-out states (the study's test pool), the mean Frobenius norm of d action / d z, z the 11 Hopper state
variables standardized by the seed's training pool (central differences, step 1e-3 of a standard deviation; the
previous action, where an input, held at its recorded value): for the expert, plain BC on the original state
(the references' config and seed, trained here), and each lever's network under LEVERS_DIR (``LEVER-seedSEED.pt``
from bench/hopper_shared_levers.py; default every one of SEED) acting with the true graph and with all ones.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import torch

from causalcore.data.demonstrations import load_demos
from causalcore.data.experts import load_expert
from causalcore.data.paths import experts_dir
from causalcore.envs.environments import true_graph
from causalcore.imitation.bc import train_bc
from causalcore.imitation.graph_conditional import GraphPolicy
from causalcore.imitation.serialize import load_policy
from causalcore.studies.defaults import bc_config, study_defaults

sys.path.insert(0, str(Path(__file__).parent))
from hopper_shared_levers import ENV, pool_path, test_path  # noqa: E402

EPS = 1e-3


def gain(act, states: np.ndarray, std: np.ndarray) -> float:
    """Mean over ``states`` of ||d act / d z||_F over the first len(std) dimensions, z = state / std."""
    columns = []
    for i in range(len(std)):
        step = np.zeros(states.shape[1], dtype=np.float64)
        step[i] = EPS * std[i]
        columns.append((np.asarray(act((states + step).astype(np.float32)), dtype=np.float64)
                        - np.asarray(act((states - step).astype(np.float32)), dtype=np.float64)) / (2 * EPS))
    jacobian = np.stack(columns, axis=2)  # [B, k, 11]
    return float(np.sqrt((jacobian**2).sum(axis=(1, 2))).mean())


def main(root: str, levers_dir: str, seed: str, levers: str | None = None) -> None:
    torch.set_num_threads(1)
    s, root_path = int(seed), Path(root)
    demos = load_demos(pool_path(root_path, study_defaults(ENV)["n_demos"], s), max_rows=study_defaults(ENV)["n_demos"])
    test = load_demos(test_path(root_path))
    rows = np.random.default_rng(0).choice(len(test.action), 500, replace=False)
    original, confounded = test.states("original")[rows], test.states("confounded")[rows]
    std = demos.states("original").std(axis=0)
    expert = load_expert(ENV, experts_dir())
    print(f"seed {s}: expert {gain(expert.act, original, std):.2f}")
    bc = train_bc(demos.states("original"), demos.action, discrete=False, n_actions=demos.action.shape[1], config=bc_config(ENV), seed=s,
                  episodes=demos.episode).model
    print(f"seed {s}: BC original {gain(GraphPolicy(bc), original, std):.2f}")
    truth = true_graph(ENV, "confounded")
    names = levers.split(",") if levers else sorted(p.name.rsplit("-seed", 1)[0] for p in Path(levers_dir).glob(f"*-seed{s}.pt"))
    for name in names:
        model = load_policy(Path(levers_dir) / f"{name}-seed{s}.pt")
        print(f"seed {s}: {name}: true graph {gain(GraphPolicy(model, truth), confounded, std):.2f}, "
              f"all ones {gain(GraphPolicy(model, np.ones_like(truth)), confounded, std):.2f}", flush=True)


if __name__ == "__main__":
    main(*sys.argv[1:])
