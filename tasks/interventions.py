"""Tasks of the intervention study: the graph-conditional policy (or q(G) with it), each method's rows, R_random."""

from __future__ import annotations

from pathlib import Path

import pyarrow as pa
from prefect import task

from causalcore import intervention_study as study
from causalcore.bc import BCConfig, train_bc
from causalcore.data import load_demos
from causalcore.diagnosis import n_action_outputs
from causalcore.discovery import (
    DiscoveryConfig,
    discovery_label,
    graph_mass,
    load_discovery,
    save_discovery,
)
from causalcore.discovery import fit_discovery as fit_variational_discovery
from causalcore.envs import state_dims, true_graph
from causalcore.experts import load_expert
from causalcore.latents import LatentAtari, latent_states
from causalcore.policy import load_policy, save_policy
from causalcore.tables import write_rows
from tasks.cache import CACHED, cached


@task(name="train-graph-policy", task_run_name="graph-policy-{env}-n{n_demos}-seed{seed}", **cached("model_path"))
def train_graph_policy(env: str, n_demos: int, seed: int, train_path: str, bc: dict, model_path: str, latent: bool = False) -> dict:
    """f([X * G, G]) on the confounded demonstrations, one uniform graph per sample (eq. 4.1).

    ``latent``: the demonstrations are VAE latents of the confounded frames (``tasks.vae.encode_demos``),
    the digit already inside them: the policy sees the latents alone.
    """
    demos = load_demos(train_path, max_rows=n_demos)
    result = train_bc(
        latent_states(demos) if latent else demos.states("confounded"), demos.action, discrete=demos.discrete, n_actions=n_action_outputs(demos, env),
        config=BCConfig(**{**bc, "graphs": "uniform"}), seed=seed,
    )
    Path(model_path).parent.mkdir(parents=True, exist_ok=True)
    save_policy(result.model, model_path)
    return {"model_path": model_path, "train_loss": result.train_loss}


@task(name="fit-discovery", task_run_name="discovery-{env}-n{n_demos}-seed{seed}", **cached("model_path", "discovery_path", "row_path"))
def fit_discovery(
    env: str, n_demos: int, seed: int, train_path: str, config: dict, model_path: str, discovery_path: str, row_path: str,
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
        config=DiscoveryConfig(**config), seed=seed,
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
    budget: dict,
    bc: dict,
    n_eval_episodes: int,
    start: str,
    row_path: str,
    vae: dict | None = None,
    demonstrator: str = "greedy",
) -> list[dict]:
    """One method's rows for one seed, written to ``row_path``. ``expert_sha`` keys the cache.

    ``policy`` is ``train_graph_policy``'s record, or ``fit_discovery``'s for prior "disc" (its q(G) is the searches' prior).
    ``vae`` (Atari): ``tasks.vae.fit_vae``'s record; the policy acts on its latents, games capped at ``budget["max_steps"]``.
    """
    latents = None
    if vae is not None:
        from causalcore.atari import MAX_EPISODE_STEPS
        from causalcore.vae import load_vae

        latents = LatentAtari(env, load_vae(vae["vae_path"]), max_steps=budget.get("max_steps", MAX_EPISODE_STEPS))
    ctx = study.StudyContext(
        env=env, seed=seed, n_demos=n_demos, start=start, n_eval_episodes=n_eval_episodes, prior=prior, latents=latents
    )
    model = load_policy(policy["model_path"])
    discovery = load_discovery(policy["discovery_path"]) if prior == "disc" else None
    q = None if discovery is None else discovery.distribution
    if method == "policy-execution":
        rows = study.policy_execution_rows(ctx, model, budget["episodes"], q=q)
    elif method == "expert-query":
        expert = load_expert(env, experts_dir)
        rows = study.expert_query_rows(
            ctx, model, expert.act, budget["query_counts"], n_mix_episodes=budget["mix_episodes"], q=q,
            nll_scale=1.0 if discovery is None else discovery.nll_scale(),
        )
    elif method == "dagger":
        expert = load_expert(env, experts_dir)
        demos = load_demos(train_path, max_rows=n_demos)
        rows = study.dagger_rows(
            ctx, demos.states("confounded"), demos.action, expert.act, discrete=demos.discrete,
            n_actions=n_action_outputs(demos, env), bc=BCConfig(**bc), max_queries=budget["dagger_queries"], rounds=budget["dagger_rounds"],
        )
    elif method == "dropout":
        rows = study.dropout_rows(ctx, model)
    elif method == "true-graph":
        rows = study.true_graph_rows(ctx, model)
    else:
        raise ValueError(f"unknown method {method!r}; expected one of {', '.join(study.METHODS)}")
    # Beside the schema: how the demonstrations were recorded, and which q(G) a disc run used ("" for uniform).
    learned = "" if discovery is None else discovery_label(policy["variant"], policy["likelihood_weight"], policy["sparsity"])
    rows = [{**row, "demonstrator": demonstrator, "discovery": learned} for row in rows]
    write_rows("interventions", rows, row_path, extra={"demonstrator": pa.string(), "discovery": pa.string()})
    return rows


@task(name="random-return", task_run_name="random-{env}-seed{seed}", **CACHED)
def random_return(env: str, n_episodes: int, seed: int, start: str, max_steps: int | None = None) -> float:
    """R_random; ``max_steps`` caps Atari games (None: full games)."""
    return study.random_return(env, n_episodes, seed, start, max_steps=max_steps)
