"""The intervention study (thesis chapters 4-5) as a Prefect flow.

expert -> confounded demonstrations per seed -> graph-conditional policy
(uniform graphs, eq. 4.1) -> each method's rows (policy execution, expert
query, DAgger, dropout) -> interventions table, figures and artifacts, with
the expert, original-BC and confounded-BC levels from the same demonstrations.

Atari (thesis 4.4): a VAE per game and setting, trained once on its own expert
games, turns the confounded frames into latents; the graph-conditional policy,
policy execution, expert query and dropout then run over the latents.
"""

from __future__ import annotations

from dataclasses import asdict
from pathlib import Path

import numpy as np
import pandas as pd
from prefect import flow
from prefect.artifacts import (
    create_markdown_artifact,
    create_progress_artifact,
    create_table_artifact,
    update_progress_artifact,
)
from prefect.futures import as_completed

from causalcore.data import seeds
from causalcore.data.collection import check_demonstrator, default_demonstrator
from causalcore.data.paths import experts_dir as default_experts_dir
from causalcore.data.tables import read_parquet
from causalcore.envs.atari import MAX_EPISODE_STEPS
from causalcore.envs.environments import get_spec, true_graph
from causalcore.imitation.bc import bc_config
from causalcore.plots.figures import discovery_figure, intervention_figure, save_figure
from causalcore.representation.probes import summary_text
from causalcore.representation.vae_training import VAEConfig
from causalcore.search.discovery import discovery_config
from causalcore.search.graphs import to_bits
from causalcore.studies.curves import budget_to_reach, curves
from causalcore.studies.interventions import PRIORS
from causalcore.studies.methods import BY_NAME, DEFAULT_METHODS, LATENT_METHODS, METHODS, NO_BUDGET
from flows.gail import submit_gail
from flows.shared import artifact_key, demos_path, expert_sha, recorded_tag
from tasks.bc import clone_and_score_task
from tasks.cache import short_hash, under
from tasks.demos import generate_demos
from tasks.experts import evaluate_expert, verify_expert
from tasks.interventions import fit_discovery, intervention_rows, random_return, train_graph_policy
from tasks.probes import probe_vae
from tasks.vae import encode_demos, fit_vae, vae_figures

HELD_OUT_SEED = seeds.HELD_OUT
VAE_SEED = seeds.VAE_FRAMES

# Per environment: demonstrations, budgets and how long the graph-conditional policy trains.
DEFAULTS: dict[str, dict] = {
    "mountaincar": dict(
        n_demos=1000,
        budget=dict(episodes=20, query_counts=[5, 10, 20, 50, 100, 200, 500], mix_episodes=10, dagger_queries=5000, dagger_rounds=15),
        graph_bc=dict(steps=5000, hidden=128),
    ),
    "hopper": dict(
        n_demos=5000,  # where the diagnosis finds the widest gap (README): room for the searches to show
        budget=dict(episodes=50, query_counts=[10, 20, 50, 100, 200, 500, 1000], mix_episodes=10, dagger_queries=8000, dagger_rounds=8),
        graph_bc=dict(steps=20000),
    ),
}
# Atari over VAE latents: full games (capped at max_steps agent steps) cost far more than a
# MountainCar episode, so fewer episodes; "vae" is the representation's frames and VAEConfig.
ATARI = dict(
    n_demos=10_000,
    budget=dict(episodes=20, query_counts=[10, 20, 50, 100, 200, 500], mix_episodes=4, max_steps=MAX_EPISODE_STEPS),
    graph_bc=dict(steps=10_000, hidden=256),
    vae=dict(n_frames=20_000, config=dict(steps=5000)),
)
DEFAULTS.update({game: ATARI for game in ("pong", "enduro", "upndown")})
GENERIC = dict(
    n_demos=2000,
    budget=dict(episodes=30, query_counts=[10, 20, 50, 100, 200, 500], mix_episodes=10, dagger_queries=5000, dagger_rounds=20),
    graph_bc=dict(steps=4000),
)


def study_defaults(env: str, budget: int | None = None) -> dict:
    """The env's defaults; ``budget`` caps episodes (policy execution) and queries (the others)."""
    d = DEFAULTS.get(env, GENERIC)
    b = dict(d["budget"])
    if budget is not None:
        b["episodes"] = budget
        b["query_counts"] = [q for q in b["query_counts"] if q < budget] + [budget]
        b["dagger_queries"] = budget
    return {**d, "budget": b}


@flow(name="intervention", flow_run_name="intervention-{env}", log_prints=True)
def intervention_flow(
    env: str = "mountaincar",
    methods: list[str] = DEFAULT_METHODS,
    seeds: int = 5,
    budget: int | None = None,
    n_demos: int | None = None,
    prior: str = "uniform",
    start: str = "standard",
    n_eval_episodes: int = 20,
    out: str = "results",
    experts: str | None = None,
    gail_steps: int | None = None,
    gail: dict | None = None,
    discovery: dict | None = None,
    latent_dim: int = 30,
    vae: dict | None = None,
    demonstrator: str | None = None,
) -> dict:
    """Run the chosen intervention methods on the confounded setting of ``env``; write the table and figures.

    "gail" runs GAIL in both settings for ``gail_steps`` environment steps (``gail``: GAILConfig overrides).
    ``prior="disc"``: the policy and q(G) come from variational causal discovery (eq. 4.2;
    ``discovery``: DiscoveryConfig overrides) and q(G) is the searches' prior.
    Atari: the state variables are ``latent_dim`` VAE latents (``vae``: VAEConfig overrides).
    ``demonstrator``: "greedy" or "sampled" expert actions in the demonstrations (default per env,
    causalcore.data.collection); the expert's labels for queries and DAgger are always its greedy actions.
    """
    demonstrator = check_demonstrator(demonstrator or default_demonstrator(env), env)
    recorded = recorded_tag(demonstrator)
    unknown = sorted(set(methods) - set(METHODS))
    if unknown:
        raise ValueError(f"unknown methods {unknown}; expected some of {', '.join(METHODS)}")
    if prior not in PRIORS:
        raise ValueError(f"unknown prior {prior!r}; expected one of {', '.join(PRIORS)}")
    image = get_spec(env).state == "image"
    if image:
        check_latent_study(env, methods, prior)
    defaults = study_defaults(env, budget)
    n_demos = n_demos or defaults["n_demos"]
    root = Path(out)
    experts_path = str(default_experts_dir(experts))
    demos_task, expert_eval_task, clone_task, policy_task, rows_task, random_task, discovery_task = under(
        root, generate_demos, evaluate_expert, clone_and_score_task, train_graph_policy, intervention_rows, random_return, fit_discovery
    )
    vae_task, vae_figures_task, encode_task, probe_task = under(root, fit_vae, vae_figures, encode_demos, probe_vae)

    # 1. The expert and the random policy: the two ends of the normalized score.
    sha = expert_sha(verify_expert(env, experts_path))
    expert_reward = expert_eval_task(env, experts_path, sha, n_eval_episodes, HELD_OUT_SEED, start)["mean"]
    capped = dict(max_steps=defaults["budget"]["max_steps"]) if image else {}  # Atari: games as long as the imitator's
    random_reward = float(np.mean([random_task(env, n_eval_episodes, s, start, **capped) for s in range(seeds)]))
    if not expert_reward > random_reward:  # the normalized score (R - R_random) / (R_expert - R_random) needs a gap
        raise ValueError(f"{env}: the expert ({expert_reward:.1f}) does not beat a random policy ({random_reward:.1f}); scores cannot be normalized")

    # 1b. Atari: the representation, one VAE for the game's confounded frames (every seed shares it).
    vae_record = vae_report = probes = None
    vae_tag = ""
    if image:
        n_frames = defaults["vae"]["n_frames"]
        vae_cfg = VAEConfig(**{**defaults["vae"]["config"], **(vae or {}), "latent_dim": latent_dim}).to_dict()
        vae_tag = short_hash(vae_cfg, n_frames, start, sha)
        frames = demos_task.submit(env, "vae", n_frames, VAE_SEED, start, experts_path, sha, demos_path(root, env, start, "vae", VAE_SEED, n_frames, sha))
        vae_record = vae_task.submit(env, "confounded", frames, n_frames, vae_cfg, str(root / "models" / env / f"vae-confounded-{vae_tag}.pt"))
        vae_report = vae_figures_task.submit(env, "confounded", vae_record, frames, n_frames, str(root / "figures"))
        probes = probe_task.submit(env, "confounded", vae_record, vae_cfg, frames, n_frames, str(root / "probes" / env / f"vae-confounded-{vae_tag}.parquet"), str(root / "figures"))

    # 2. Per seed: demonstrations, the two BC references, and the graph-conditional policy.
    bc = asdict(bc_config(env))
    graph_bc = {**bc, **defaults["graph_bc"]}  # every graph at once needs more capacity and steps
    test = demos_task.submit(
        env, "test", 5000, HELD_OUT_SEED, start, experts_path, sha, demos_path(root, env, start, "test", HELD_OUT_SEED, 5000, sha, demonstrator), demonstrator
    )
    model_tag = short_hash(graph_bc, start, sha, *recorded, *([vae_tag] if image else []))  # the policy and the references do not depend on the budgets
    ref_tag = short_hash(bc, n_eval_episodes, start, sha, *recorded)
    tag = short_hash(bc, graph_bc, defaults["budget"], n_eval_episodes, start, sha, *recorded, *([vae_tag] if image else []))
    references, policies, pools, discovery_rows = [], {}, {}, []
    disc = discovery_config(env, discovery).to_dict() if prior == "disc" else None
    run_tag = tag if disc is None else short_hash(tag, disc)  # runs with another q(G) keep their own files
    for seed in range(seeds):
        pools[seed] = demos_task.submit(
            env, "train", n_demos, seed, start, experts_path, sha, demos_path(root, env, start, "train", seed, n_demos, sha, demonstrator), demonstrator
        )
        for setting in ("original", "confounded"):
            path = root / "references" / env / f"{setting}-n{n_demos}-seed{seed}-{ref_tag}.parquet"
            references.append(
                clone_task.submit(env, setting, n_demos, seed, pools[seed], test, bc, n_eval_episodes, start, expert_reward, str(path), demonstrator)
            )
        if set(methods) - {"gail"}:  # GAIL needs no graph-conditional policy
            if disc is not None:  # q(G) jointly with the policy, from the demonstrations alone
                stem = root / "models" / env / f"n{n_demos}-seed{seed}-{run_tag}"
                discovery_rows.append(root / "discovery" / env / f"n{n_demos}-seed{seed}-{run_tag}.parquet")
                policies[seed] = discovery_task.submit(
                    env, n_demos, seed, pools[seed], disc, f"{stem}-disc-policy.pt", f"{stem}-discovery.pt", str(discovery_rows[-1]), demonstrator
                )
            elif image:  # the policy over the latents of the confounded frames
                latent_path = root / "latents" / env / f"train-n{n_demos}-seed{seed}-{vae_tag}.parquet"
                latent_pool = encode_task.submit(env, "confounded", n_demos, seed, pools[seed], vae_record, str(latent_path))
                policies[seed] = policy_task.submit(env, n_demos, seed, latent_pool, graph_bc, str(root / "models" / env / f"latent-graph-policy-n{n_demos}-seed{seed}-{model_tag}.pt"), latent=True)
            else:
                policies[seed] = policy_task.submit(env, n_demos, seed, pools[seed], graph_bc, str(root / "models" / env / f"graph-policy-n{n_demos}-seed{seed}-{model_tag}.pt"))

    # 3. Every method on every seed; each task writes its own rows.
    futures = [
        rows_task.submit(
            env, method, prior, seed, n_demos, policies[seed], pools[seed], experts_path, sha, defaults["budget"], bc,
            n_eval_episodes, start, str(root / "interventions" / env / f"{method}-{prior}-n{n_demos}-seed{seed}-{run_tag}.parquet"),
            **({"vae": vae_record} if image else {}), demonstrator=demonstrator,
        )
        for seed in range(seeds)
        for method in methods
        if BY_NAME[method].rows is not None
    ]
    if "gail" in methods:
        futures += submit_gail(root, env, seeds, pools, n_demos, gail_steps, gail, n_eval_episodes, start, sha, demonstrator)
    progress = create_progress_artifact(0.0, description=f"intervention {env}: method x seed runs done")
    rows = []
    for done, future in enumerate(as_completed(futures), start=1):
        rows.extend(future.result())
        update_progress_artifact(progress, 100.0 * done / len(futures))

    # 4. Summary, goal check, figures and artifacts.
    df = pd.DataFrame(rows)
    refs = pd.DataFrame([f.result() for f in references])
    levels = {
        "expert": expert_reward,
        "BC original": float(refs[refs.setting == "original"].reward.mean()),
        "BC confounded": float(refs[refs.setting == "confounded"].reward.mean()),
        "random": random_reward,
    }
    curve = curves(df, random_reward, expert_reward)
    target = 0.95 * (levels["BC original"] - random_reward) / (expert_reward - random_reward)
    answered = [x for m in methods if m not in NO_BUDGET for x in BY_NAME[m].written_as]
    reach = {m: budget_to_reach(curve, m, target) for m in answered}  # GAIL: in environment steps
    figures = []
    for axis, spent in (("n_episodes", "episodes"), ("n_queries", "queries")):
        chosen = [m for m in METHODS if m in methods and BY_NAME[m].budget == spent]
        if chosen:
            fig = intervention_figure(curve[curve.method.isin(chosen + [m for m in NO_BUDGET if m in methods])], levels, axis, title=env)
            figures.append(save_figure(fig, root / "figures" / f"interventions_{env}_{axis}_{prior}.png"))
    representation = None
    if image:
        representation = {**vae_record.result(), **vae_report.result(), "probes": probes.result()}
        figures += [Path(f) for f in representation["figures"]] + [Path(representation["probes"]["figure"])]
    learned = []
    if discovery_rows:  # disc: q(G) as this run's fits wrote it, read back from Parquet
        for future in policies.values():
            future.result()
        fits = pd.concat([read_parquet(path).to_pandas() for path in discovery_rows], ignore_index=True)
        learned = discovery_lines(fits)
        if fits.graph_probs.notna().all():
            fig = discovery_figure(fits, to_bits(true_graph(env, "confounded")), float(fits.sparsity.iloc[0]), title=env)
            figures.append(save_figure(fig, root / "figures" / f"discovery_{env}_n{n_demos}.png"))
    publish(env, curve, levels, reach, target, figures, seeds, prior, n_demos, representation, demonstrator, learned)
    return {"rows": len(df), "curve": curve, "levels": levels, "reach": reach, "target": target, "figures": [str(f) for f in figures],
            "vae": representation, "discovery": learned}


def discovery_lines(rows: pd.DataFrame) -> list[str]:
    """What the learned q(G) says, over seeds (the ``discovery`` rows): mass on the true graph and on
    the nuisance-free graphs, beside the uniform prior and the sparsity prior alone; the mode."""
    from causalcore.studies.statistics import standard_error

    def mean_se(column: str) -> str:
        return f"{rows[column].mean():.3f} ± {standard_error(rows[column]):.3f}"

    modes = ", ".join(f"{m} ({c})" for m, c in rows["mode"].value_counts().items())
    return [
        f"q(G) on the true graph: {mean_se('p_true_graph')} (uniform {rows.uniform_true_graph.iloc[0]:.3g}, "
        f"sparsity prior alone {rows.prior_true_graph.iloc[0]:.3g})",
        f"q(G) on nuisance-free graphs: {mean_se('p_nuisance_free')} (uniform {rows.uniform_nuisance_free.iloc[0]:.3g}, "
        f"sparsity prior alone {rows.prior_nuisance_free.iloc[0]:.3g})",
        f"mode of q(G): the true graph on {int(rows.mode_is_true.sum())} of {len(rows)} seeds; modes {modes}",
    ]


def check_latent_study(env: str, methods: list[str], prior: str) -> None:
    """Atari runs over VAE latents: the methods that can, with the uniform prior."""
    other = [m for m in methods if m not in LATENT_METHODS]
    if other:
        raise ValueError(f"{env}: {', '.join(other)} cannot run over Atari latents; choose from {', '.join(LATENT_METHODS)}")
    if prior != "uniform":
        raise ValueError(f"{env}: prior {prior!r} is not available over Atari latents; use the uniform prior")


def true_graph_text(share: float) -> str:
    """The share of seeds on the true graph; "—" where there is none to be on (latents) or no graph (DAgger, GAIL)."""
    return "—" if share != share else f"{share:.0%}"


def publish(env, curve, levels, reach, target, figures, seeds, prior, n_demos, representation=None, demonstrator="greedy", learned=()) -> None:
    table = [
        {
            "method": r.method,
            "prior": r.prior,
            "budget": int(r.budget),
            "seeds": int(r.n_seeds),
            "reward": f"{r.reward_mean:.1f} ± {r.reward_se:.1f}",
            "normalized": f"{r.normalized_mean:.2f} ± {r.normalized_se:.2f}",
            "true graph": true_graph_text(r.true_graph),
        }
        for r in curve.itertuples()
    ]
    create_table_artifact(table, key=artifact_key("interventions", env, prior), description=f"Interventions on confounded {env}: mean ± standard error over seeds")
    lines = "\n".join(f"- {k}: {v:.1f}" for k, v in levels.items())
    reached = "\n".join(f"- {m}: {'not within the budget' if np.isnan(b) else int(b)}" for m, b in reach.items())
    images = "\n".join(f"![{f.stem}]({f.resolve().as_uri()})\n\n`{f}`" for f in figures)
    latents, flag, how = "", "", "with the true graph"
    if representation is not None:
        how = "by the score alone (no true graph over latents)"
        r = representation
        latents = (
            f"State variables: {r['latent_dim']} VAE latents (reconstruction MSE {r['recon_mse']:.4f}, "
            f"mean-image MSE {r['pixel_variance']:.4f}). The previous action is best predicted by z{r['digit_dim']} "
            f"(I = {r['digit_mi']:.2f} nats, accuracy {r['digit_accuracy']:.0%}, chance {r['chance']:.0%}); "
            "Figures: reconstructions and latent traversals below.\n\n"
            f"Probes against the emulator's RAM (held-out episodes): {summary_text(r['probes']['summary'][0])}.\n\n"
        )
        flag = f" --latent-dim {r['latent_dim']}"
    if learned:
        latents += "Variational causal discovery (eq. 4.2), mean ± standard error over seeds:\n" + "\n".join(f"- {x}" for x in learned) + "\n\n"
    create_markdown_artifact(
        f"# Interventions: {env} ({prior} prior)\n\n{latents}Reference levels:\n{lines}\n\n"
        f"Budget to reach 95% of original-BC's normalized score ({target:.2f}) {how}:\n{reached}\n\n{images}\n\n"
        f"Reproduce: `ccil intervene --env {env} --seeds {seeds} --n-demos {n_demos} --prior {prior} --demonstrator {demonstrator}{flag}`\n",
        key=artifact_key("interventions", env, prior, "report"),
    )
