"""The intervention study of chapter 5: each method as rows of the ``interventions`` table.

Every method starts from the same graph-conditional policy, trained on the
confounded demonstrations with a uniformly drawn graph per sample (eq. 4.1),
and reports the reward of the graph (or policy) it would answer with after
each unit of budget spent: environment episodes for policy execution
(Algorithm 3), expert labels for expert query (Algorithms 1 and 2) and
DAgger. Rewards are measured on separate evaluation episodes that never count
as interventions; every answer of a seed meets the same evaluation start
states (common random numbers).

On Atari the state variables are VAE latents (``causalcore.representation.latents``):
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

from causalcore.envs.environments import make_env, state_dims, true_graph
from causalcore.envs.rollout import run_episodes
from causalcore.imitation.bc import BCConfig
from causalcore.imitation.dagger import DAggerConfig, run_dagger
from causalcore.imitation.graph_conditional import GraphConditionalMLP, GraphPolicy
from causalcore.search.disagreement import collect_pi_mix_states, most_disputed
from causalcore.search.expert_query import (
    expert_on_original_states,
    expert_query_exact_incremental,
    expert_query_linear,
)
from causalcore.search.graphs import (
    AllOnes,
    GraphDistribution,
    Uniform,
    all_graphs,
    hamming,
    to_bits,
)
from causalcore.search.linear_model import DEFAULT_TEMPERATURE, LOSS_TEMPERATURE, GaussianPrior
from causalcore.search.policy_execution import (
    evaluate_graphs,
    make_episode_return,
    policy_execution_search,
)

if TYPE_CHECKING:
    from causalcore.representation.latents import LatentAtari

# "true-graph" is no method but the searches' target: the graph-conditional policy acting with the
# expert's own graph, what a search that finds the causal graph gets (vector states: the truth is known).
METHODS = ("policy-execution", "expert-query", "dagger", "dropout", "true-graph", "gail")
# What "all" runs: GAIL (causalcore.imitation.gail; rows "gail-original", "gail-confounded") costs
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
# from the q(G) of variational causal discovery (causalcore.search.discovery, eq. 4.2).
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
            from causalcore.representation.latents import expert_labels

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
        raise ValueError(f"prior {ctx.prior!r} needs the learned q(G) (causalcore.search.discovery) or a GaussianPrior")
    return prior


def _mix(ctx: StudyContext, n_vars: int, q: GraphDistribution | None) -> GraphDistribution:
    """The graphs pi_mix explores with and averages over: q(G) for "disc", else uniform."""
    if ctx.prior == "disc":
        if q is None:
            raise ValueError("prior 'disc' needs the learned q(G) (causalcore.search.discovery) for pi_mix")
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










