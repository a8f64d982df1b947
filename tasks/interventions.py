"""Tasks of the intervention study: the graph-conditional policy (or q(G) with it), each method's rows,
the refit on a chosen graph, R_random."""

from __future__ import annotations

from pathlib import Path

import pyarrow as pa
from prefect import task

from causalcore.data.demonstrations import load_demos
from causalcore.data.experts import load_expert
from causalcore.data.tables import write_rows
from causalcore.envs.environments import get_spec, state_dims, true_graph
from causalcore.envs.frame_views import frames_label
from causalcore.envs.rollout import run_episodes
from causalcore.imitation.bc import BCConfig, graph_conditional, train_bc
from causalcore.imitation.serialize import load_policy, save_policy
from causalcore.representation.latents import LatentAtari, latent_states
from causalcore.search.discovery import DiscoveryConfig, discovery_label
from causalcore.search.discovery import fit_discovery as fit_variational_discovery
from causalcore.search.discovery_serialize import load_discovery, save_discovery
from causalcore.search.graph_mass import graph_mass
from causalcore.search.graphs import from_bits, hamming
from causalcore.search.suspects import suspects_label
from causalcore.studies import curves, methods
from causalcore.studies import interventions as study
from causalcore.studies.defaults import StudyBudget, answer_rule
from causalcore.studies.diagnosis import n_action_outputs
from causalcore.studies.refit import load_refits, refit_demos, refits_act_for
from tasks.cache import CACHED, cached
from tasks.vae import vae_view


@task(name="train-graph-policy", task_run_name="graph-policy-{env}-n{n_demos}-seed{seed}", **cached("model_path"))
def train_graph_policy(env: str, n_demos: int, seed: int, train_path: str, *, bc: BCConfig, model_path: str, latent: bool = False) -> dict:
    """f([X * G, G]) on the confounded demonstrations, one graph per sample (eq. 4.1): uniform, or ``bc``'s own ``graphs``.

    ``latent``: the demonstrations are VAE latents of the confounded frames (``tasks.vae.encode_demos``),
    the digit already inside them: the policy sees the latents alone.
    """
    demos = load_demos(train_path, max_rows=n_demos)
    result = train_bc(
        latent_states(demos) if latent else demos.states("confounded"), demos.action, discrete=demos.discrete, n_actions=n_action_outputs(demos, env),
        config=graph_conditional(bc), seed=seed, episodes=demos.episode,
    )
    Path(model_path).parent.mkdir(parents=True, exist_ok=True)
    save_policy(result.model, model_path)
    return {"model_path": model_path, "train_loss": result.train_loss}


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
    ctx = study.StudyContext(env=env, seed=seed, n_demos=n_demos, start=start, n_eval_episodes=n_eval_episodes)
    reward = run_episodes(ctx.make_env(), refit.act, n_eval_episodes, ctx.eval_seed).mean_return
    row = dict(env=env, seed=seed, n_demos=n_demos, graph=graph, graph_hamming=hamming(refit.graph, true_graph(env, "confounded")),
               reward=reward, train_loss=refit.train_loss, protocol=get_spec(env).protocol)
    path = Path(row_path)
    path.parent.mkdir(parents=True, exist_ok=True)
    save_policy(refit.model, path.with_suffix(".pt"))
    write_rows("refits", [row], path, extra={"protocol": pa.string()})
    return row


@task(name="fit-discovery", task_run_name="discovery-{env}-n{n_demos}-seed{seed}", **cached("model_path", "discovery_path", "row_path"))
def fit_discovery(
    env: str, n_demos: int, seed: int, train_path: str, *, config: DiscoveryConfig, model_path: str, discovery_path: str, row_path: str,
    demonstrator: str = "greedy",
) -> dict:
    """q(G) and f([X * G, G]) jointly by variational causal discovery (eq. 4.2) on the confounded demonstrations.

    Writes the policy (``save_policy`` format, at ``model_path``), the whole fit
    (config, policy and q(G) state dicts, log: ``save_discovery``, at ``discovery_path``)
    and the ``discovery`` row of how q(G) weighs the true graph and the nuisances (``row_path``).
    """
    demos = load_demos(train_path, max_rows=n_demos)
    result = fit_variational_discovery(
        demos.states("confounded"), demos.action, discrete=demos.discrete, n_actions=n_action_outputs(demos, env),
        config=config, seed=seed,
    )
    Path(model_path).parent.mkdir(parents=True, exist_ok=True)
    save_policy(result.model, model_path)
    save_discovery(result, discovery_path)
    cfg = result.config
    row = dict(
        env=env, seed=seed, n_demos=n_demos, variant=cfg.variant, likelihood_weight=cfg.likelihood_weight, sparsity=cfg.sparsity,
        demonstrator=demonstrator,
        **graph_mass(result.distribution, true_graph(env, "confounded"), state_dims(env, "confounded")[1], cfg.sparsity),
    )
    write_rows("discovery", [row], row_path, extra={"graph_probs": pa.list_(pa.float64())})
    return {"model_path": model_path, "discovery_path": discovery_path, "marginals": result.marginals().tolist(), **row}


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
) -> list[dict]:
    """One method's rows for one seed, written to ``row_path``. ``expert_sha`` keys the cache.

    ``suspects``: the searches choose among these variables' subsets, the others kept (None: every graph).
    ``refits``: each candidate graph's refit (``refit_graph_policy``'s ``.pt``), by bit string, for the methods that act
    with them (``needs_refits``): their paths key the cache, as the pools' do.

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
    seen = "" if vae is None else f"vae latents of {frames_label(vae_view(vae))} frames"
    # ``suspects``: the search's hypotheses ("" every graph, else the suspects' indices; causalcore.search.suspects).
    # ``query_answer``: the study's rule for expert query's answer (every method's rows carry it: one study, one rule).
    rows = [{**row, "demonstrator": demonstrator, "protocol": get_spec(env).protocol, "discovery": learned, "representation": seen,
             "suspects": suspects_label(ctx.suspects), "query_answer": answer_rule(budget)} for row in rows]
    write_rows("interventions", rows, row_path,
               extra={"demonstrator": pa.string(), "protocol": pa.string(), "discovery": pa.string(), "representation": pa.string(),
                      "suspects": pa.string(), "query_answer": pa.string()})
    return rows


@task(name="random-return", task_run_name="random-{env}-seed{seed}", **CACHED)
def random_return(env: str, n_episodes: int, seed: int, start: str, max_steps: int | None = None) -> float:
    """R_random; ``max_steps`` caps Atari games (None: full games)."""
    return curves.random_return(env, n_episodes, seed, start, max_steps=max_steps)
