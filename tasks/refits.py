"""The refit task: a fresh BC on the columns a graph keeps (``causalcore.studies.refit``), scored on the study's episodes.

One per seed and graph (every candidate's where a method acts with refits): the file reaches only the library
the refit trains and plays with, not the method registry, the study's defaults or the searches
(``tasks.cache.covered_modules``): it plays the study's evaluation episodes without ``StudyContext``.
"""

from __future__ import annotations

from pathlib import Path

import pyarrow as pa
from prefect import task

from causalcore.data import seeds
from causalcore.data.demonstrations import load_demos
from causalcore.data.tables import write_rows
from causalcore.envs.environments import get_spec, make_env, true_graph
from causalcore.envs.rollout import run_episodes
from causalcore.imitation.bc import BCConfig
from causalcore.imitation.serialize import save_policy
from causalcore.search.graphs import from_bits, hamming
from causalcore.studies.diagnosis import n_action_outputs
from causalcore.studies.refit import refit_demos
from tasks.cache import cached


@task(name="refit-graph-policy", task_run_name="refit-{env}-n{n_demos}-seed{seed}-{graph}", **cached("row_path"))
def refit_graph_policy(
    env: str, n_demos: int, seed: int, graph: str, train_path: str, *, bc: BCConfig, n_eval_episodes: int, start: str, row_path: str,
) -> dict:
    """A fresh BC on the columns ``graph`` (bit string) keeps of the confounded demonstrations, scored on the
    study's evaluation episodes; writes the ``refits`` row at ``row_path`` and the refit beside it (``.pt``,
    a policy over those columns alone).

    Keyed by the graph: the methods of a seed that answer with the same graph share one refit.
    """
    demos = load_demos(train_path, max_rows=n_demos)
    refit = refit_demos(demos, from_bits(graph), n_actions=n_action_outputs(demos, env), bc=bc, seed=seed)
    # StudyContext's evaluation episodes (the confounded state, the diagnosis' evaluation seed), named here directly.
    reward = run_episodes(lambda: make_env(env, "confounded", start=start), refit.act, n_eval_episodes, seeds.evaluation_seed(seed)).mean_return
    row = dict(env=env, seed=seed, n_demos=n_demos, graph=graph, graph_hamming=hamming(refit.graph, true_graph(env, "confounded")),
               reward=reward, train_loss=refit.train_loss, protocol=get_spec(env).protocol)
    path = Path(row_path)
    path.parent.mkdir(parents=True, exist_ok=True)
    save_policy(refit.model, path.with_suffix(".pt"))
    write_rows("refits", [row], path, extra={"protocol": pa.string()})
    return row
