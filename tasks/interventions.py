"""The rows task of the intervention study: one method's rows for one seed, from the registry
(``causalcore.studies.methods``).

The fits it starts from live apart, keyed by the library they compute with alone (``tasks.cache.covered_modules``):
the graph-conditional policy and q(G) (``tasks.graph_policy``), the refits (``tasks.refits``), R_random
(``tasks.random_level``). This file reaches the registry and the defaults: an edit there recomputes rows, never a network.
"""

from __future__ import annotations

import pyarrow as pa
from prefect import task

from causalcore.data.demonstrations import load_demos
from causalcore.data.experts import load_expert
from causalcore.data.tables import write_rows
from causalcore.envs.environments import get_spec
from causalcore.envs.frame_views import frames_label
from causalcore.imitation.bc import BCConfig
from causalcore.imitation.serialize import load_policy
from causalcore.representation.latents import LatentAtari
from causalcore.search.discovery import discovery_label
from causalcore.search.discovery_serialize import load_discovery
from causalcore.search.suspects import suspects_label
from causalcore.studies import interventions as study
from causalcore.studies import methods
from causalcore.studies.defaults import StudyBudget, answer_rule
from causalcore.studies.diagnosis import n_action_outputs
from causalcore.studies.refit import load_refits, refits_act_for
from tasks.cache import cached
from tasks.vae import vae_view


@task(name="intervene", task_run_name="{method}-{env}-{prior}-seed{seed}", **cached("row_path"))
def intervention_rows(
    env: str,
    method: str,
    prior: str,
    seed: int,
    n_demos: int,
    policy: dict,
    train_path: str,
    experts_dir: str,
    expert_sha: str,
    *,
    budget: StudyBudget,
    bc: BCConfig,
    n_eval_episodes: int,
    start: str,
    row_path: str,
    vae: dict | None = None,
    demonstrator: str = "greedy",
    suspects: tuple[int, ...] | None = None,
    refits: dict[str, str] | None = None,
    pool_size: int = 0,
) -> list[dict]:
    """One method's rows for one seed, written to ``row_path``. ``expert_sha`` keys the cache.

    ``suspects``: the searches choose among these variables' subsets, the others kept (None: every graph).
    ``refits``: each candidate graph's refit (``refit_graph_policy``'s ``.pt``), by bit string, for the methods that act
    with them (``needs_refits``): their paths key the cache, as the pools' do.
    ``pool_size``: the draw whose first ``n_demos`` samples ``train_path`` holds (0: a draw of ``n_demos``), a column of the rows.

    ``policy`` is ``train_graph_policy``'s record, or ``fit_discovery``'s for prior "disc" (its q(G) is the searches' prior).
    ``vae`` (Atari): ``tasks.vae.fit_vae``'s record; the policy acts on its latents, games capped at ``budget.max_steps``.
    """
    latents = None
    if vae is not None:
        from causalcore.envs.atari import MAX_EPISODE_STEPS
        from causalcore.representation.vae_serialize import load_vae

        latents = LatentAtari(env, load_vae(vae["vae_path"]), max_steps=budget.max_steps or MAX_EPISODE_STEPS,
                              view=vae_view(vae))
    ctx = study.StudyContext(
        env=env, seed=seed, n_demos=n_demos, start=start, n_eval_episodes=n_eval_episodes, prior=prior, latents=latents,
        suspects=None if suspects is None else tuple(suspects),
    )
    model = load_policy(policy["model_path"])
    discovery = load_discovery(policy["discovery_path"]) if prior == "disc" else None
    q = None if discovery is None else discovery.distribution
    spec = methods.method(method)
    demos = load_demos(train_path, max_rows=n_demos) if spec.wants_demos(budget) else None
    inputs = methods.MethodInputs(
        model=model, budget=budget, bc=bc, q=q, nll_scale=1.0 if discovery is None else discovery.nll_scale(),
        expert_act=load_expert(env, experts_dir).act if spec.needs_expert else None,
        demos=demos, n_actions=0 if demos is None else n_action_outputs(demos, env),
        act_for=None if refits is None else refits_act_for(load_refits(refits)),
    )
    rows = methods.method_rows(method, ctx, inputs)
    # Beside the schema: how the demonstrations were recorded, and which q(G) a disc run used ("" for uniform).
    learned = "" if discovery is None else discovery_label(policy["variant"], policy["likelihood_weight"], policy["sparsity"])
    # ``representation``: what the policy's variables are made of ("" for the environment's own state variables).
    seen = "" if vae is None else f"{vae.get('representation', 'vae latents')} of {frames_label(vae_view(vae))} frames"
    # ``suspects``: the search's hypotheses ("" every graph, else the suspects' indices; causalcore.search.suspects).
    # ``query_answer``: the study's rule for expert query's answer (every method's rows carry it: one study, one rule).
    rows = [{**row, "demonstrator": demonstrator, "protocol": get_spec(env).protocol, "discovery": learned, "representation": seen,
             "suspects": suspects_label(ctx.suspects), "query_answer": answer_rule(budget), "pool_size": pool_size} for row in rows]
    write_rows("interventions", rows, row_path,
               extra={"demonstrator": pa.string(), "protocol": pa.string(), "discovery": pa.string(), "representation": pa.string(),
                      "suspects": pa.string(), "query_answer": pa.string(), "pool_size": pa.int64()})
    return rows
