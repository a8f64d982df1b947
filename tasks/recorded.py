"""Tasks of the studies on a user's recorded demonstrations: one diagnosis row, the graph-conditional
policy over the user's variables, the refit on an answer's variables (one method's rows: ``tasks.recorded_rows``).

Each task takes the file's path and its content hash (``demos_sha``), and the hash of the module that
registers the environment (``env_source``): both key the cache, so an edited file or environment is a
new study, never a stale hit. This file reaches no method registry and no study defaults
(``tasks.cache.covered_modules``): an edit there retrains nothing.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pyarrow as pa
from prefect import task

from causalcore.data.recorded import RecordedDemos, RecordedError, read_recorded
from causalcore.data.tables import write_rows
from causalcore.data.variables import Variables, parse_variables
from causalcore.envs.rollout import run_episodes
from causalcore.imitation.bc import BCConfig, graph_conditional, train_bc
from causalcore.imitation.serialize import save_policy
from causalcore.studies.diagnosis import n_action_outputs
from causalcore.studies.interventions import StudyContext
from causalcore.studies.recorded import SuspectedVariables, clone_and_score_recorded
from causalcore.studies.refit import refit_on_graph
from tasks.bc import BC_BUDGET_EXTRA, bc_budget_fields
from tasks.cache import cached

# Beside the diagnosis and refits schemas: which file, which variables, which suspects.
DIAGNOSIS_EXTRA = {"demonstrator": pa.string(), "demos": pa.string(), "demos_file": pa.string(), "variables": pa.string(),
                   "suspects": pa.string(), **BC_BUDGET_EXTRA}
REFITS_EXTRA = {"demonstrator": pa.string(), "demos": pa.string(), "demos_file": pa.string(), "variables": pa.string(), "kept": pa.string(),
                "n_eval_episodes": pa.int64()}


def read_checked(path: str, env: str, demos_sha: str) -> RecordedDemos:
    demos = read_recorded(path, env)
    if demos.sha256 != demos_sha:
        raise RecordedError(f"{path} changed while the study ran (its content hash differs); rerun the command")
    return demos


@task(name="clone-and-score-recorded", task_run_name="bc-recorded-{setting}-n{n_demos}-seed{seed}", **cached("row_path"))
def clone_and_score_recorded_task(
    env: str, setting: str, n_demos: int, seed: int, demos_path: str, *, demos_sha: str, env_source: str, variables: str,
    suspects: list[int], bc: BCConfig, n_eval_episodes: int, row_path: str,
) -> dict:
    """Writes the diagnosis row of one imitator (and the imitator beside it); returns the row."""
    demos = read_checked(demos_path, env, demos_sha)
    names = parse_variables(variables, demos.obs.shape[1])
    suspected = SuspectedVariables(variables=names, suspects=tuple(suspects))
    score = clone_and_score_recorded(env, setting, demos, suspected, n_demos, bc=bc, seed=seed, n_eval_episodes=n_eval_episodes)
    row = dict(
        env=env, setting=setting, n_demos=n_demos, seed=seed, train_loss=score.train_loss, test_loss=score.test_loss,
        reward=score.reward, reward_std=score.reward_std, expert_reward=float("nan"), n_eval_episodes=n_eval_episodes,
        start="standard", demonstrator="recorded", demos=demos_sha[:12], demos_file=demos_path, variables=names.spec(),
        suspects=",".join(names.names[i] for i in suspects), **bc_budget_fields(score),
    )
    path = Path(row_path)
    path.parent.mkdir(parents=True, exist_ok=True)
    save_policy(score.model, path.with_suffix(".pt"))
    write_rows("diagnosis", [row], path, extra=DIAGNOSIS_EXTRA)
    return row


@task(name="train-recorded-graph-policy", task_run_name="graph-policy-recorded-n{n_demos}-seed{seed}", **cached("model_path"))
def train_recorded_graph_policy(
    env: str, n_demos: int, seed: int, demos_path: str, *, demos_sha: str, env_source: str, variables: str, bc: BCConfig, model_path: str,
) -> dict:
    """f([X * G, G]) over the user's variables (one graph bit per variable, eq. 4.1), on the first ``n_demos`` training rows."""
    demos = read_checked(demos_path, env, demos_sha)
    train = demos.part(False, n_demos)
    names = parse_variables(variables, demos.obs.shape[1])
    result = train_bc(
        train.obs, train.action, discrete=demos.discrete, n_actions=n_action_outputs(demos, env), config=graph_conditional(bc),
        seed=seed, groups=None if names.identity() else names.groups(), episodes=train.episode,
    )
    Path(model_path).parent.mkdir(parents=True, exist_ok=True)
    save_policy(result.model, model_path)
    return {"model_path": model_path, "train_loss": result.train_loss}


@task(name="refit-recorded", task_run_name="refit-recorded-n{n_demos}-seed{seed}-{graph}", **cached("row_path"))
def refit_recorded_graph(
    env: str, n_demos: int, seed: int, graph: str, demos_path: str, *, demos_sha: str, env_source: str, variables: str, bc: BCConfig,
    n_eval_episodes: int, row_path: str,
) -> dict:
    """Plain BC on the dimensions of the variables ``graph`` (a bit per variable) keeps, on the first ``n_demos``
    training rows, scored on the answers' evaluation episodes: the imitator a user keeps once a search has
    answered. Writes the ``refits`` row at ``row_path`` and the refit beside it (``.pt``, a policy over those
    dimensions alone, in the observation's order). Keyed by the graph: methods answering alike share it."""
    demos = read_checked(demos_path, env, demos_sha)
    names = parse_variables(variables, demos.obs.shape[1])
    train = demos.part(False, n_demos)
    dims_graph = np.array([int(graph[v]) for v in names.groups()], dtype=np.int8)  # each dimension takes its variable's bit
    refit = refit_on_graph(train.obs, train.action, dims_graph, discrete=demos.discrete, n_actions=n_action_outputs(demos, env), bc=bc, seed=seed,
                           episodes=train.episode)
    ctx = StudyContext(env=env, seed=seed, n_demos=n_demos, n_eval_episodes=n_eval_episodes, prior="uniform", recorded=True)
    reward = run_episodes(ctx.make_env(), refit.act, n_eval_episodes, ctx.eval_seed).mean_return
    row = dict(env=env, seed=seed, n_demos=n_demos, graph=graph, graph_hamming=None, reward=reward, train_loss=refit.train_loss,
               demonstrator="recorded", demos=demos_sha[:12], demos_file=demos_path, variables=names.spec(), kept=kept_text(names, graph),
               n_eval_episodes=n_eval_episodes)
    path = Path(row_path)
    path.parent.mkdir(parents=True, exist_ok=True)
    save_policy(refit.model, path.with_suffix(".pt"))
    write_rows("refits", [row], path, extra=REFITS_EXTRA)
    return {**row, "model_path": str(path.with_suffix(".pt"))}


def kept_text(names: Variables, bits: str) -> str:
    """The variables a graph keeps, by name ("" where the answer is a policy, not a graph)."""
    if not bits:
        return ""
    return ",".join(names.kept_names(np.array([int(b) for b in bits]))) or "(none)"
