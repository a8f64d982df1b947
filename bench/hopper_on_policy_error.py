"""Where along its own rollouts a Hopper imitator leaves the expert (issue 16, item 1).

usage: OMP_NUM_THREADS=1 nice -n 5 python bench/hopper_on_policy_error.py RESULTS_ROOT SEED [FINETUNE_STEPS] [EPISODES]

Held-out action MSE does not rank Hopper's imitators by return: the shared graph-conditional network
fine-tuned on the true graph alone reaches BC original's held-out MSE and still falls within about
600 steps. This rolls out, on the study's evaluation episodes of SEED (default 5 episodes):

- plain BC on the original state (the references' config and seed, trained here);
- the study's shared network (``RESULTS_ROOT``/models, as ``ccil intervene --env hopper`` left it) acting
  with the true graph;
- that network fine-tuned on the true graph alone for FINETUNE_STEPS (default 3,000) steps of Adam, the
  BC references' batch size and rate;

and prints per episode the return, the length, and the squared error of the policy's action against the
expert's on the states the policy itself visits, averaged over the 10 steps before t, and the visited state's
RMS standardized distance from the demonstrations' mean (is the policy off the demonstrations' gait yet?).
"""

from __future__ import annotations

import copy
import sys
from pathlib import Path

import numpy as np
import torch

from causalcore.data.demonstrations import load_demos
from causalcore.data.experts import load_expert
from causalcore.data.paths import experts_dir
from causalcore.envs.environments import make_env, true_graph
from causalcore.envs.rollout import run_episodes
from causalcore.imitation.bc import train_bc
from causalcore.imitation.graph_conditional import GraphPolicy
from causalcore.imitation.losses import dataset_loss
from causalcore.imitation.serialize import load_policy
from causalcore.studies.defaults import bc_config, study_defaults
from causalcore.studies.diagnosis import eval_seed

sys.path.insert(0, str(Path(__file__).parent))
from hopper_shared_levers import ENV, pool_path, test_path  # noqa: E402

MARKS = (10, 50, 100, 200, 500, 1000, 1999)


def fine_tune(model, states: np.ndarray, actions: np.ndarray, graph: np.ndarray, steps: int, seed: int):
    """A copy of ``model`` trained on ``graph`` alone (the BC references' batch and rate, constant)."""
    config = bc_config(ENV)
    tuned = copy.deepcopy(model)
    optimizer = torch.optim.Adam(tuned.parameters(), lr=config.learning_rate)
    x, y = torch.as_tensor(states, dtype=torch.float32), torch.as_tensor(actions, dtype=torch.float32)
    g, generator = torch.as_tensor(graph, dtype=torch.float32), torch.Generator().manual_seed(seed)
    for _ in range(steps):
        batch = torch.randint(0, len(x), (config.batch_size,), generator=generator)
        loss = ((tuned(x[batch], g) - y[batch]) ** 2).mean()
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
    return tuned


def report(name: str, setting: str, policy, expert, seed: int, n_episodes: int, mean: np.ndarray, std: np.ndarray, mse: float) -> None:
    episodes = run_episodes(lambda: make_env(ENV, setting), policy, n_episodes, eval_seed(seed), record=True)
    print(f"\n{name}: held-out MSE {mse:.2e}; returns {np.round(episodes.returns).astype(int).tolist()}, lengths {episodes.lengths.tolist()}")
    print("  episode  " + "  ".join(f"{'err@' + str(t):>9}" for t in MARKS) + "   |  " + "  ".join(f"{'dist@' + str(t):>9}" for t in MARKS))
    n_original = len(mean)
    for k in range(n_episodes):
        obs = np.asarray(episodes.obs[k])[:, :n_original]
        error = ((np.asarray(episodes.actions[k]) - expert.act(obs)) ** 2).mean(axis=1)
        distance = np.sqrt((((obs - mean) / std) ** 2).mean(axis=1))
        errors = [f"{error[max(0, t - 10):t + 1].mean():9.1e}" if t < len(error) else f"{'-':>9}" for t in MARKS]
        distances = [f"{distance[t]:9.2f}" if t < len(distance) else f"{'-':>9}" for t in MARKS]
        print(f"  {k:7d}  " + "  ".join(errors) + "   |  " + "  ".join(distances))


def main(root: str, seed: str, finetune_steps: str = "3000", n_episodes: str = "5") -> None:
    torch.set_num_threads(1)
    root_path, s, k = Path(root), int(seed), int(n_episodes)
    n_demos = study_defaults(ENV)["n_demos"]
    demos = load_demos(pool_path(root_path, n_demos, s), max_rows=n_demos)
    test = load_demos(test_path(root_path))
    expert = load_expert(ENV, experts_dir())
    truth = true_graph(ENV, "confounded")
    original = demos.states("original")
    mean, std = original.mean(axis=0), original.std(axis=0) + 1e-6
    bc = train_bc(original, demos.action, discrete=False, n_actions=demos.action.shape[1], config=bc_config(ENV), seed=s, episodes=demos.episode).model
    report("BC original", "original", GraphPolicy(bc), expert, s, k, mean, std, dataset_loss(bc, test.states("original"), test.action))
    [model_path] = (root_path / "models" / ENV).glob(f"graph-policy-n{n_demos}-seed{s}-*.pt")
    shared = load_policy(model_path)
    held_out = test.states("confounded")
    report("shared network, true graph", "confounded", GraphPolicy(shared, truth), expert, s, k, mean, std,
           dataset_loss(shared, held_out, test.action, truth))
    tuned = fine_tune(shared, demos.states("confounded"), demos.action, truth, int(finetune_steps), s)
    report(f"shared network fine-tuned on the true graph ({finetune_steps} steps)", "confounded", GraphPolicy(tuned, truth), expert, s, k,
           mean, std, dataset_loss(tuned, held_out, test.action, truth))


if __name__ == "__main__":
    main(*sys.argv[1:])
