"""Tasks of the graph-conditional policy f([X * G, G]) that every method of an intervention study starts from:
trained with a uniformly drawn graph per sample (eq. 4.1), or jointly with q(G) (variational discovery, eq. 4.2).

Minutes per seed: the file reaches only the library these fits compute with (``tasks.cache.covered_modules``),
never the method registry, the study's defaults or the figures, so that an edit there keeps every stored network.
"""

from __future__ import annotations

from pathlib import Path

import pyarrow as pa
from prefect import task

from causalcore.data.demonstrations import load_demos
from causalcore.data.tables import write_rows
from causalcore.envs.environments import state_dims, true_graph
from causalcore.imitation.bc import BCConfig, graph_conditional, train_bc
from causalcore.imitation.serialize import save_policy
from causalcore.representation.latents import latent_states
from causalcore.search.discovery import DiscoveryConfig
from causalcore.search.discovery import fit_discovery as fit_variational_discovery
from causalcore.search.discovery_serialize import save_discovery
from causalcore.search.graph_mass import graph_mass
from causalcore.studies.diagnosis import n_action_outputs
from tasks.cache import cached


@task(name="train-graph-policy", task_run_name="graph-policy-{env}-n{n_demos}-seed{seed}", **cached("model_path"))
def train_graph_policy(
    env: str, n_demos: int, seed: int, train_path: str, *, bc: BCConfig, model_path: str, latent: bool = False,
    groups: tuple[int, ...] | None = None,
) -> dict:
    """f([X * G, G]) on the confounded demonstrations, one graph per sample (eq. 4.1): uniform, or ``bc``'s own ``graphs``.

    ``latent``: the demonstrations are VAE latents of the confounded frames (``tasks.vae.encode_demos``),
    the digit already inside them: the policy sees the latents alone. ``groups``: each value's variable, where
    one graph bit masks several (Pong's objects, ``causalcore.representation.objects``); None: one each.
    """
    demos = load_demos(train_path, max_rows=n_demos)
    result = train_bc(
        latent_states(demos) if latent else demos.states("confounded"), demos.action, discrete=demos.discrete, n_actions=n_action_outputs(demos, env),
        config=graph_conditional(bc), seed=seed, episodes=demos.episode, groups=None if groups is None else tuple(groups),
    )
    Path(model_path).parent.mkdir(parents=True, exist_ok=True)
    save_policy(result.model, model_path)
    return {"model_path": model_path, "train_loss": result.train_loss}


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
