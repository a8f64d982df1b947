"""The intervention study of chapter 5: each method as rows of the ``interventions`` table.

Every method starts from the same graph-conditional policy, trained on the
confounded demonstrations with a uniformly drawn graph per sample (eq. 4.1),
and reports the reward of the graph (or policy) it would answer with after
each unit of budget spent: environment episodes for policy execution
(Algorithm 3), expert labels for expert query (Algorithms 1 and 2) and
DAgger. Rewards are measured on separate evaluation episodes that never count
as interventions; every answer of a seed meets the same evaluation start
states (common random numbers).

On Atari the state variables are VAE latents (``causalcore.latents``):
``StudyContext.latents`` then plays the episodes (full games, the 32x32 frames
encoded as the policy acts), the expert labels its own view of the queried
states, and ``graph_hamming`` is missing (null): where the digit sits among
the latents is not known, so there is no true graph to count errors against.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from causalcore.bc import BCConfig
from causalcore.dagger import DAggerConfig, run_dagger
from causalcore.disagreement import most_disputed
from causalcore.envs import make_env, state_dims, true_graph
from causalcore.expert_score import normalized, random_policy_return
from causalcore.graphs import AllOnes, GraphDistribution, Uniform, all_graphs, hamming, to_bits
from causalcore.intervention import (
    DEFAULT_TEMPERATURE,
    LOSS_TEMPERATURE,
    GaussianPrior,
    collect_pi_mix_states,
    evaluate_graphs,
    expert_on_original_states,
    expert_query_exact_incremental,
    expert_query_linear,
    make_episode_return,
    policy_execution_search,
)
from causalcore.policy import GraphConditionalMLP, GraphPolicy
from causalcore.rollout import run_episodes

if TYPE_CHECKING:
    from causalcore.latents import LatentAtari

# "true-graph" is no method but the searches' target: the graph-conditional policy acting with the
# expert's own graph, what a search that finds the causal graph gets (vector states: the truth is known).
METHODS = ("policy-execution", "expert-query", "dagger", "dropout", "true-graph", "gail")
# What "all" runs: GAIL (causalcore.gail; rows "gail-original", "gail-confounded") costs
# thousands of episodes and hundreds of thousands of steps (Hopper: ~6 CPU-minutes per
# 400k steps and setting), so it runs only when named.
DEFAULT_METHODS = ("policy-execution", "expert-query", "dagger", "dropout", "true-graph")
EPISODE_BUDGET = ("policy-execution", "gail-original", "gail-confounded")  # the others' budget is queries
NO_BUDGET = ("dropout", "true-graph")  # one answer each, before any intervention
# Algorithm 1 enumerates 2^N graphs up to here, else Algorithm 2. Hopper's 14 variables fit: 16,384
# graphs x 1,000 labels is one batched pass of 80-200 s on one shared core (bench/bench_expert_query.py).
EXACT_MAX_VARS = 14
# Discrete actions: expert query scores graphs by the labels' likelihood under 10% uniform label noise
# (policy.action_loss). On the most disputed states, far from the demonstrations, the policy of a good
# graph can be confidently wrong on a few: with plain cross-entropy those few made the empty graph,
# which predicts the demonstrations' action frequencies, win on 2-3 MountainCar seeds of 5.
LABEL_NOISE = 0.1
# "uniform": unif-intervention; "disc": disc-intervention, the searches' MAP prior and pi_mix
# from the q(G) of variational causal discovery (causalcore.discovery, eq. 4.2).
PRIORS = ("uniform", "disc")
# What runs over Atari latents: the searches and dropout (DAgger and GAIL there would need image imitators).
LATENT_METHODS = ("policy-execution", "expert-query", "dropout")


@dataclass(frozen=True, kw_only=True)
class StudyContext:
    """What every method of one seed shares."""

    env: str
    seed: int
    n_demos: int
    start: str = "standard"
    n_eval_episodes: int = 20
    prior: str = "uniform"
    latents: LatentAtari | None = None  # Atari: the state variables are this VAE's latents

    def make_env(self) -> Callable:
        return lambda: make_env(self.env, "confounded", start=self.start)

    def episode_return(self, model: GraphConditionalMLP) -> Callable[[np.ndarray], float]:
        """Algorithm 3's interventions: the j-th call plays one episode of pi_G (seeds apart from evaluation)."""
        seed = 30_000 + self.seed
        if self.latents is not None:
            return self.latents.episode_return(model, seed)
        return make_episode_return(self.make_env(), model, seed=seed)

    def evaluate_graphs(self, model: GraphConditionalMLP, graphs) -> dict[str, float]:
        """Each distinct graph's mean return over the evaluation episodes (not interventions)."""
        if self.latents is not None:
            return self.latents.evaluate_graphs(model, graphs, self.n_eval_episodes, self.eval_seed)
        return evaluate_graphs(self.make_env(), model, graphs, self.n_eval_episodes, self.eval_seed)

    def disputed_labels(
        self,
        model: GraphConditionalMLP,
        mix: GraphDistribution,
        n_mix_episodes: int,
        m: int,
        expert_act: Callable[[np.ndarray], np.ndarray],
        rng: np.random.Generator,
    ) -> tuple[np.ndarray, np.ndarray]:
        """The (at most) ``m`` most disputed states pi_mix visits, most disputed first, and the expert's labels.

        Vector states: the expert sees the original variables. Atari: it sees its own
        84x84x4 view of the very same steps.
        """
        seed = 40_000 + self.seed
        if self.latents is not None:
            from causalcore.latents import expert_labels

            found = self.latents.disputed_states(model, mix, n_mix_episodes, m, seed, rng)
            return found.latents, expert_labels(expert_act, found.expert_frames)
        states = collect_pi_mix_states(self.make_env(), model, mix, n_mix_episodes, seed, rng)
        order = most_disputed(model, states, min(m, len(states)), mix, rng)
        n_original = model.n_vars - state_dims(self.env, "confounded")[1]
        return states[order], expert_on_original_states(expert_act, n_original)(states[order])

    @property
    def eval_seed(self) -> int:
        return 20_000 + self.seed  # the diagnosis' evaluation seed: BC rows are comparable

    @property
    def truth(self) -> np.ndarray | None:
        """The expert's graph; None over latents (unknown)."""
        return None if self.latents is not None else true_graph(self.env, "confounded")

    def row(self, method: str, n_episodes: int, n_queries: int, reward: float, graph: np.ndarray | None) -> dict:
        bits = "" if graph is None else to_bits(graph)
        return dict(
            env=self.env,
            method=method,
            prior=self.prior,
            seed=self.seed,
            n_demos=self.n_demos,
            n_episodes=int(n_episodes),
            n_queries=int(n_queries),
            reward=float(reward),
            graph=bits,
            graph_hamming=self._hamming(graph),
        )


    def _hamming(self, graph: np.ndarray | None) -> int | None:
        if self.latents is not None:
            return None  # no true graph over latents: missing, not a number
        return -1 if graph is None else hamming(graph, self.truth)


def _prior(
    ctx: StudyContext, prior: GaussianPrior | None, q: GraphDistribution | None = None, temperature: float = DEFAULT_TEMPERATURE
) -> GaussianPrior | None:
    """The MAP prior of a search: none (ridge) when uniform; for "disc", ``prior`` or the one derived from q(G)."""
    if ctx.prior == "uniform":
        return None
    if prior is None and q is not None:
        return GaussianPrior.from_distribution(q, temperature)
    if prior is None:
        raise ValueError(f"prior {ctx.prior!r} needs the learned q(G) (causalcore.discovery) or a GaussianPrior")
    return prior


def _mix(ctx: StudyContext, n_vars: int, q: GraphDistribution | None) -> GraphDistribution:
    """The graphs pi_mix explores with and averages over: q(G) for "disc", else uniform."""
    if ctx.prior == "disc":
        if q is None:
            raise ValueError("prior 'disc' needs the learned q(G) (causalcore.discovery) for pi_mix")
        return q
    return Uniform(n_vars)


def policy_execution_rows(
    ctx: StudyContext,
    model: GraphConditionalMLP,
    budget: int,
    *,
    prior: GaussianPrior | None = None,
    q: GraphDistribution | None = None,
    progress=None,
) -> list[dict]:
    """Algorithm 3 for ``budget`` episodes; one row per episode count, 0 to ``budget``.

    ``ctx.prior == "disc"``: MAP under ``GaussianPrior.from_distribution(q, T)``
    instead of ridge regression (or under ``prior`` when given)."""
    rng = np.random.default_rng(ctx.seed)
    history = policy_execution_search(
        ctx.episode_return(model),
        model.n_vars,
        budget,
        rng,
        prior=_prior(ctx, prior, q, DEFAULT_TEMPERATURE),
        progress=progress,
    )
    answers = [history.initial_graph] + [s.best_graph for s in history.steps]
    rewards = ctx.evaluate_graphs(model, answers)
    return [ctx.row("policy-execution", i, 0, rewards[to_bits(g)], g) for i, g in enumerate(answers)]


def expert_query_rows(
    ctx: StudyContext,
    model: GraphConditionalMLP,
    expert_act: Callable[[np.ndarray], np.ndarray],
    query_counts: list[int],
    *,
    n_mix_episodes: int,
    prior: GaussianPrior | None = None,
    q: GraphDistribution | None = None,
    nll_scale: float = 1.0,
) -> list[dict]:
    """Algorithm 1 (exact, small N) or 2 (linear model): one row per query budget.

    States come from ``n_mix_episodes`` episodes of pi_mix (a uniform graph
    per episode; these count as environment episodes), the most disputed are
    labelled by the expert in order, and the answer after ``n`` labels is the
    graph scored best on the first ``n`` (discrete actions: by the likelihood
    under ``LABEL_NOISE``). With ``ctx.prior == "disc"``, pi_mix
    draws its graphs from the learned ``q`` (exploration and disagreement), and
    the answer is the MAP graph under q(G): for small N the exact argmin of
    n * nll_scale * L_n(G) - log q(G) over all graphs (``nll_scale``: one
    label's negative log-likelihood per unit of loss, 1 for discrete actions),
    for large N Algorithm 2 under the Gaussian prior on w derived from q.
    """
    if not query_counts:
        raise ValueError("expert query needs at least one query budget")
    rng = np.random.default_rng(ctx.seed)
    mix = _mix(ctx, model.n_vars, q)
    states, labels = ctx.disputed_labels(model, mix, n_mix_episodes, max(int(c) for c in query_counts), expert_act, rng)
    counts = sorted({min(int(c), len(states)) for c in query_counts})
    noise = LABEL_NOISE if model.discrete else 0.0
    if model.n_vars <= EXACT_MAX_VARS:
        log_prior = None if ctx.prior == "uniform" else mix.log_prob(all_graphs(model.n_vars))
        steps = expert_query_exact_incremental(model, states, labels, counts, log_prior=log_prior, nll_scale=nll_scale, label_noise=noise)
        answers = [s.best_graph for s in steps]
    else:  # Algorithm 2 (over 30 latents: 2^30 graphs cannot be enumerated)
        answers = [
            expert_query_linear(model, states[:n], labels[:n], budget=200, rng=np.random.default_rng(ctx.seed),
                                prior=_prior(ctx, prior, q, LOSS_TEMPERATURE), label_noise=noise).best_graph
            for n in counts
        ]
    rewards = ctx.evaluate_graphs(model, answers)
    return [ctx.row("expert-query", n_mix_episodes, n, rewards[to_bits(g)], g) for n, g in zip(counts, answers, strict=True)]


def dagger_rows(
    ctx: StudyContext,
    demo_states: np.ndarray,
    demo_actions: np.ndarray,
    expert_act: Callable[[np.ndarray], np.ndarray],
    *,
    discrete: bool,
    n_actions: int,
    bc: BCConfig,
    max_queries: int,
    rounds: int,
) -> list[dict]:
    """DAgger on the confounded states: one row per round, queries counted per labelled state."""
    if ctx.latents is not None:
        raise ValueError(f"DAgger over Atari latents is not implemented; on {ctx.env} choose from {', '.join(LATENT_METHODS)}")
    n_original = demo_states.shape[1] - state_dims(ctx.env, "confounded")[1]
    history = run_dagger(
        ctx.make_env(),
        expert_on_original_states(expert_act, n_original),
        demo_states,
        demo_actions,
        discrete=discrete,
        n_actions=n_actions,
        config=DAggerConfig(rounds=rounds, episodes_per_round=1, max_queries=max_queries, bc=bc),
        seed=ctx.seed,
    )
    rows = []
    for r in history:
        reward = run_episodes(ctx.make_env(), GraphPolicy(r.model), ctx.n_eval_episodes, ctx.eval_seed).mean_return
        rows.append(ctx.row("dagger", r.round, r.n_queries, reward, None))
    return rows


def dropout_rows(ctx: StudyContext, model: GraphConditionalMLP) -> list[dict]:
    """The dropout baseline (Bansal et al.): the graph-conditional policy with every variable a cause."""
    return _fixed_graph_rows(ctx, model, "dropout", AllOnes(model.n_vars).mode())


def true_graph_rows(ctx: StudyContext, model: GraphConditionalMLP) -> list[dict]:
    """The searches' target: the graph-conditional policy with the expert's true graph (no budget spent)."""
    if ctx.truth is None:
        raise ValueError(f"{ctx.env}: the true graph over VAE latents is unknown; choose from {', '.join(LATENT_METHODS)}")
    return _fixed_graph_rows(ctx, model, "true-graph", ctx.truth)


def _fixed_graph_rows(ctx: StudyContext, model: GraphConditionalMLP, method: str, graph: np.ndarray) -> list[dict]:
    """A method that answers with one graph before any intervention: its evaluation reward, no budget spent."""
    reward = ctx.evaluate_graphs(model, [graph])[to_bits(graph)]
    return [ctx.row(method, 0, 0, reward, graph)]


def random_return(env: str, n_episodes: int, seed: int, start: str = "standard", *, max_steps: int | None = None) -> float:
    """R_random of study seed ``seed``: its own start states (20,000 + seed), as the imitators' evaluation."""
    return random_policy_return(env, n_episodes, 20_000 + seed, start, max_steps=max_steps, policy_seed=seed)


def curves(rows, random: float, expert: float):
    """Mean ± standard error over seeds of reward and normalized score, per method and budget.

    The budget axis is ``n_episodes`` for policy execution, environment steps
    (``n_steps``) for GAIL and ``n_queries`` otherwise; ``true_graph`` is the fraction of seeds whose answer is the true graph.
    """
    import pandas as pd

    from causalcore.diagnosis import standard_error

    df = rows.copy()
    df["budget"] = np.where(df.method.isin(EPISODE_BUDGET), df.n_episodes, df.n_queries)
    if "n_steps" in df:  # GAIL checkpoints at environment steps; its episode counts differ by seed
        gail = df.method.str.startswith("gail") & df.n_steps.notna()
        df.loc[gail, "budget"] = df.n_steps[gail]
    df["normalized"] = normalized(df.reward, random, expert)
    # Over Atari latents there is no true graph: graph_hamming is missing and so is true_graph.
    # DAgger and GAIL answer with a policy, not a graph (graph_hamming -1): missing too.
    df["true_graph"] = (df.graph_hamming == 0).astype(float).where(df.graph_hamming.notna() & (df.graph_hamming >= 0))
    # DAgger's query counts differ by seed (a round labels one whole episode): average per
    # round (n_episodes) and place the point at the seeds' mean number of queries.
    dagger = df.method == "dagger"
    df["point"] = np.where(dagger, df.n_episodes, df.budget)
    grouped = df.groupby(["env", "method", "prior", "point"])
    out = pd.DataFrame(
        {
            "budget": grouped.budget.mean(),
            "n_seeds": grouped.size(),
            "reward_mean": grouped.reward.mean(),
            "reward_se": grouped.reward.apply(standard_error),
            "normalized_mean": grouped.normalized.mean(),
            "normalized_se": grouped.normalized.apply(standard_error),
            "true_graph": grouped.true_graph.mean(),
        }
    )
    return out.reset_index().drop(columns="point")


def paired_by_prior(rows, learned: str = "disc", methods=("policy-execution", "expert-query")):
    """The searches' rows under the uniform prior and under ``learned``, kept to the seeds both ran.

    Per (env, n_demos, method): rows of a seed that only one prior ran are dropped; a method run under one prior only is dropped.
    ``learned`` is the ``prior`` value of the disc rows (the stored-results view labels it with its q(G)).
    """
    import pandas as pd

    searches = rows[rows.method.isin(methods) & rows.prior.isin(["uniform", learned])]
    kept = []
    for _, part in searches.groupby(["env", "n_demos", "method"]):
        seeds = part.groupby("prior").seed.agg(set)  # prior -> the seeds it ran
        if len(seeds) == 2:
            kept.append(part[part.seed.isin(set.intersection(*seeds))])
    return pd.concat(kept) if kept else searches.iloc[:0]


def budget_to_reach(curve, method: str, target: float) -> float:
    """The smallest budget at which ``method``'s mean normalized score reaches ``target`` and
    every seed answers the true graph (dagger, GAIL, and any method over latents, where
    the true graph is unknown: score only); NaN if never."""
    part = curve[curve.method == method].sort_values("budget")
    ok = part.normalized_mean >= target
    if method != "dagger" and not method.startswith("gail") and part.true_graph.notna().all():
        ok &= part.true_graph >= 1.0
    hits = part.budget[ok]
    return float(hits.iloc[0]) if len(hits) else float("nan")
