"""The methods of the intervention study and the comparison table, in one registry.

Each method is one :class:`InterventionMethod`: its name (the ``method``
column of the ``interventions`` table), a line of help for the CLI, how its
rows are computed for one seed (a function of the seed's :class:`StudyContext`
and the :class:`MethodInputs` a task hands it), what its budget counts, and
its lines in the comparison table. Adding a method to the study, the CLI and
the comparison is adding its rows function and its entry here.

Every method starts from the same graph-conditional policy, trained on the
confounded demonstrations with a uniformly drawn graph per sample (eq. 4.1),
and reports the reward of the graph (or policy) it would answer with after
each unit of budget spent.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING

# The registry is read by the CLI to describe and check --method: the algorithms load when a method runs.
if TYPE_CHECKING:
    import numpy as np

    from causalcore.data.demonstrations import Demonstrations
    from causalcore.imitation.bc import BCConfig
    from causalcore.imitation.graph_conditional import GraphConditionalMLP
    from causalcore.search.expert_query import ExpertQueryConfig
    from causalcore.search.graphs import ActFor, GraphDistribution
    from causalcore.search.linear_model import GaussianPrior
    from causalcore.search.policy_execution import PolicyExecutionConfig
    from causalcore.studies.defaults import StudyBudget
    from causalcore.studies.interventions import StudyContext


def policy_execution_rows(
    ctx: StudyContext,
    model: GraphConditionalMLP,
    budget: int,
    *,
    config: PolicyExecutionConfig | None = None,
    prior: GaussianPrior | None = None,
    q: GraphDistribution | None = None,
    progress=None,
    act_for: ActFor | None = None,
    method: str = "policy-execution",
) -> list[dict]:
    """Algorithm 3 for ``budget`` episodes (``config``: how it spends them, default the thesis's); one row
    per episode count, 0 to ``budget``.

    ``ctx.prior == "disc"``: MAP under ``GaussianPrior.from_distribution(q, T)``
    instead of ridge regression (or under ``prior`` when given). ``act_for(G)``: pi_G's act function, in the
    interventions and the rows' evaluations, instead of the shared network (e.g. a BC refitted on each
    candidate, ``causalcore.studies.refit.refits_act_for``; where the candidates are few, ``ctx.search_space``).
    ``method``: the rows' ``method`` ("policy-execution-refits" where pi_G is a refit)."""
    import numpy as np

    from causalcore.search.graphs import to_bits
    from causalcore.search.policy_execution import PolicyExecutionConfig, policy_execution_search
    from causalcore.studies.interventions import _prior

    config = config or PolicyExecutionConfig()
    rng = np.random.default_rng(ctx.seed)
    space = ctx.search_space(model.n_vars)
    episode_return = ctx.episode_return(model, act_for)
    history = policy_execution_search(
        episode_return if space is None else lambda sub: episode_return(space.expand(sub)),  # the bandit over the suspects' bits
        model.n_vars if space is None else space.k,
        budget,
        rng,
        config=config,
        prior=_prior(ctx, prior, q, config.temperature, config.ridge),
        progress=progress,
    )
    answers = [history.initial_graph] + [s.best_graph for s in history.steps]
    if space is not None:
        answers = [space.expand(g) for g in answers]
    rewards = ctx.evaluate_graphs(model, answers, act_for)
    return [ctx.row(method, i, 0, rewards[to_bits(g)], g) for i, g in enumerate(answers)]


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
    config: ExpertQueryConfig | None = None,
    demo_states: np.ndarray | None = None,
) -> list[dict]:
    """Algorithm 1 (exact, small N) or 2 (linear model): one row per query budget.

    ``config`` (default: the thesis's) says which states are candidates: pi_mix's random-action
    interventions, and with ``support_radius`` only states near ``demo_states`` (the demonstrations'
    original variables; ``causalcore.search.support``).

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
    import numpy as np

    from causalcore.search.expert_query import (
        ExpertQueryConfig,
        expert_query_exact_incremental,
        expert_query_linear,
    )
    from causalcore.search.graphs import all_graphs, to_bits
    from causalcore.search.linear_model import LOSS_TEMPERATURE
    from causalcore.search.support import DemonstrationSupport
    from causalcore.studies.interventions import EXACT_MAX_VARS, LABEL_NOISE, _mix, _prior

    if not query_counts:
        raise ValueError("expert query needs at least one query budget")
    config = config or ExpertQueryConfig()
    support = None
    if config.support_radius is not None:
        if demo_states is None:
            raise ValueError("expert query's support filter needs the demonstrations' original states (demo_states)")
        support = DemonstrationSupport(demo_states, config.support_radius)
    rng = np.random.default_rng(ctx.seed)
    mix = _mix(ctx, model.n_vars, q)
    states, labels = ctx.disputed_labels(model, mix, n_mix_episodes, max(int(c) for c in query_counts), expert_act, rng,
                                         action_noise=config.action_noise, support=support)
    counts = sorted({min(int(c), len(states)) for c in query_counts})
    noise = LABEL_NOISE if model.discrete else 0.0
    space = ctx.search_space(model.n_vars)
    if space is not None or model.n_vars <= EXACT_MAX_VARS:  # Algorithm 1 over every graph, or over the suspects' subsets
        log_prior = None if ctx.prior == "uniform" else mix.log_prob(all_graphs(model.n_vars))
        steps = expert_query_exact_incremental(model, states, labels, counts, log_prior=log_prior, nll_scale=nll_scale, label_noise=noise,
                                               answer=config.answer, graphs=None if space is None else space.graphs())
        answers = [s.best_graph for s in steps]
    else:  # Algorithm 2 (over 30 latents: 2^30 graphs cannot be enumerated)
        if config.answer != "argmin":
            raise ValueError(f"answer {config.answer!r} is Algorithm 1's (up to {EXACT_MAX_VARS} variables); Algorithm 2 answers with its mode")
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
    demo_episodes: np.ndarray | None = None,
) -> list[dict]:
    """DAgger on the confounded states: one row per round, queries counted per labelled state."""
    from causalcore.envs.environments import state_dims
    from causalcore.envs.rollout import run_episodes
    from causalcore.imitation.dagger import DAggerConfig, run_dagger
    from causalcore.imitation.graph_conditional import GraphPolicy
    from causalcore.search.expert_query import expert_on_original_states

    if ctx.latents is not None:
        raise ValueError(f"DAgger over Atari latents is not implemented; on {ctx.env} choose from {', '.join(LATENT_METHODS)}")
    n_original = demo_states.shape[1] - state_dims(ctx.env, ctx.setting)[1]
    history = run_dagger(
        ctx.make_env(),
        expert_on_original_states(expert_act, n_original),
        demo_states,
        demo_actions,
        discrete=discrete,
        n_actions=n_actions,
        config=DAggerConfig(rounds=rounds, episodes_per_round=1, max_queries=max_queries, bc=bc),
        seed=ctx.seed,
        demo_episodes=demo_episodes,
    )
    rows = []
    for r in history:
        reward = run_episodes(ctx.make_env(), GraphPolicy(r.model), ctx.n_eval_episodes, ctx.eval_seed).mean_return
        rows.append(ctx.row("dagger", r.round, r.n_queries, reward, None))
    return rows


def dropout_rows(ctx: StudyContext, model: GraphConditionalMLP) -> list[dict]:
    """The dropout baseline (Bansal et al.): the graph-conditional policy with every variable a cause."""
    from causalcore.imitation.dropout import dropout_graph

    return _fixed_graph_rows(ctx, model, "dropout", dropout_graph(model.n_vars))


def true_graph_rows(ctx: StudyContext, model: GraphConditionalMLP) -> list[dict]:
    """The searches' target: the graph-conditional policy with the expert's true graph (no budget spent)."""
    if ctx.truth is None:
        raise ValueError(f"{ctx.env}: the true graph over VAE latents is unknown; choose from {', '.join(LATENT_METHODS)}")
    return _fixed_graph_rows(ctx, model, "true-graph", ctx.truth)


def _fixed_graph_rows(ctx: StudyContext, model: GraphConditionalMLP, method: str, graph: np.ndarray) -> list[dict]:
    """A method that answers with one graph before any intervention: its evaluation reward, no budget spent."""
    from causalcore.search.graphs import to_bits

    reward = ctx.evaluate_graphs(model, [graph])[to_bits(graph)]
    return [ctx.row(method, 0, 0, reward, graph)]


# --- the registry -------------------------------------------------------------------------


@dataclass(frozen=True, kw_only=True)
class MethodInputs:
    """What a method's rows are computed from, beside the seed's :class:`StudyContext`.

    ``budget`` holds the study's budgets (``StudyBudget``: episodes, query counts,
    exploration episodes, DAgger's labels and rounds); ``expert_act`` and
    ``demos`` are given to the methods that declare they need them.
    """

    model: GraphConditionalMLP
    budget: StudyBudget
    bc: BCConfig
    q: GraphDistribution | None = None  # prior "disc": the learned q(G)
    nll_scale: float = 1.0  # one label's negative log-likelihood per unit of loss (expert query under q(G))
    expert_act: Callable[[np.ndarray], np.ndarray] | None = None
    demos: Demonstrations | None = None
    n_actions: int = 0  # the imitator's outputs (DAgger's networks)
    act_for: ActFor | None = None  # pi_G per candidate graph, for the methods that act with refits (``needs_refits``)


@dataclass(frozen=True)
class ComparisonRow:
    """One line of the comparison table (``causalcore.studies.comparison``): a label and how to find its rows."""

    label: str
    source: str  # "expert", "bc" or "interventions"
    method: str = ""  # the interventions table's method, or the BC setting
    prior: str | None = None  # "uniform", "disc" (any other prior) or None (any)
    budget_unit: str = ""  # what the final budget counts: episodes, queries, steps, rounds
    graph: bool = False  # the method answers with a causal graph


@dataclass(frozen=True, kw_only=True)
class InterventionMethod:
    """One method of the intervention study."""

    name: str
    help: str
    rows: Callable[[StudyContext, MethodInputs], list[dict]] | None  # None: GAIL, run by its own task per setting
    budget: str  # what it spends: "episodes", "queries", "steps" (environment steps) or "none"
    answers_graph: bool  # its answer is a causal graph (else a policy: no graph, hamming -1)
    default: bool = True  # run by "all"
    over_latents: bool = False  # runs over Atari VAE latents
    needs_expert: bool = False
    needs_demos: bool = False
    demos_when: Callable[[StudyBudget], bool] | None = None  # needs the demonstrations under these budgets only
    needs_refits: bool = False  # acts with a BC refitted on each candidate graph (MethodInputs.act_for): named suspects only
    table_methods: tuple[str, ...] = ()  # the ``method`` values of its rows; default (name,)
    comparison: tuple[ComparisonRow, ...] = ()

    def wants_demos(self, budget: StudyBudget) -> bool:
        """Whether its rows read the demonstrations under ``budget``."""
        return self.needs_demos or (self.demos_when is not None and self.demos_when(budget))

    @property
    def written_as(self) -> tuple[str, ...]:
        return self.table_methods or (self.name,)


def _graph_rows(label: str, method: str, budget_unit: str) -> tuple[ComparisonRow, ...]:
    """A search's two comparison lines: under the uniform prior and under the learned q(G)."""
    return tuple(ComparisonRow(f"{label} ({short})", "interventions", method, prior, budget_unit, graph=True) for short, prior in (("unif", "uniform"), ("disc", "disc")))


MAX_REFIT_CANDIDATES = 16  # a BC per candidate and seed: a search over named suspects (at most 4 of them)

# In the comparison table's order (after the expert and the BC references): baselines, then the searches.
REGISTRY: tuple[InterventionMethod, ...] = (
    InterventionMethod(
        name="dropout", help="the graph-conditional policy with every variable a cause (Bansal et al.)",
        rows=lambda ctx, i: dropout_rows(ctx, i.model), budget="none", answers_graph=True, over_latents=True,
        comparison=(ComparisonRow("dropout", "interventions", "dropout", graph=True),),
    ),
    InterventionMethod(
        # No method but the searches' target: the policy acting with the expert's own graph (vector states: the truth is known).
        name="true-graph", help="the graph-conditional policy with the expert's true graph (the searches' target)",
        rows=lambda ctx, i: true_graph_rows(ctx, i.model), budget="none", answers_graph=True,
        comparison=(ComparisonRow("true graph (target)", "interventions", "true-graph", graph=True),),
    ),
    InterventionMethod(
        name="dagger", help="DAgger, the expert labelling the imitator's own states",
        rows=lambda ctx, i: dagger_rows(
            ctx, i.demos.states("confounded"), i.demos.action, i.expert_act, discrete=i.demos.discrete, n_actions=i.n_actions,
            bc=i.bc, max_queries=i.budget.dagger_queries, rounds=i.budget.dagger_rounds, demo_episodes=i.demos.episode,
        ),
        budget="queries", answers_graph=False, needs_expert=True, needs_demos=True,
        comparison=(ComparisonRow("DAgger", "interventions", "dagger", budget_unit="rounds"),),  # queries per round differ by seed
    ),
    InterventionMethod(
        # Thousands of episodes and hundreds of thousands of steps (Hopper: ~6 CPU-minutes per 400k steps
        # and setting): "all" leaves it out. Rows "gail-original" and "gail-confounded" (causalcore.imitation.gail).
        name="gail", help="GAIL in both settings, for a budget of environment steps (not in all)",
        rows=None, budget="steps", answers_graph=False, default=False, table_methods=("gail-original", "gail-confounded"),
        comparison=tuple(ComparisonRow(f"GAIL {s}", "interventions", f"gail-{s}", budget_unit="steps") for s in ("original", "confounded")),
    ),
    InterventionMethod(
        name="policy-execution", help="Algorithm 3: a bandit over graphs, one episode per intervention",
        rows=lambda ctx, i: policy_execution_rows(ctx, i.model, i.budget.episodes, config=i.budget.policy_execution, q=i.q), budget="episodes",
        answers_graph=True, over_latents=True, comparison=_graph_rows("policy execution", "policy-execution", "episodes"),
    ),
    InterventionMethod(
        # Algorithm 3 with pi_G a plain BC refitted on G's columns (causalcore.studies.refit), not the shared network:
        # one refit per candidate and seed, so it needs few candidates (named suspects, at most MAX_REFIT_CANDIDATES)
        # on vector states, and "all" runs it only there (ccil intervene). bench/hopper_pe_refits.py measured it on Hopper.
        name="policy-execution-refits",
        help=f"Algorithm 3 acting with a BC refitted on each candidate graph (named suspects, at most {MAX_REFIT_CANDIDATES} candidates)",
        rows=lambda ctx, i: policy_execution_rows(ctx, i.model, i.budget.episodes, config=i.budget.policy_execution, act_for=i.act_for,
                                                  method="policy-execution-refits"),
        budget="episodes", answers_graph=True, default=False, needs_refits=True,
        comparison=(ComparisonRow("policy execution, refits (unif)", "interventions", "policy-execution-refits", "uniform", "episodes", graph=True),),
    ),
    InterventionMethod(
        name="expert-query", help="Algorithms 1 and 2: the expert labels the most disputed states",
        rows=lambda ctx, i: expert_query_rows(
            ctx, i.model, i.expert_act, i.budget.query_counts, n_mix_episodes=i.budget.mix_episodes, q=i.q, nll_scale=i.nll_scale,
            config=i.budget.expert_query, demo_states=None if i.demos is None else i.demos.states("original"),
        ),
        budget="queries", answers_graph=True, over_latents=True, needs_expert=True,
        demos_when=lambda b: b.expert_query is not None and b.expert_query.support_radius is not None,
        comparison=_graph_rows("expert query", "expert-query", "queries"),
    ),
)
BY_NAME: dict[str, InterventionMethod] = {m.name: m for m in REGISTRY}
REFIT_METHODS = tuple(m.name for m in REGISTRY if m.needs_refits)  # the flow refits every candidate of every seed for these
METHODS = tuple(BY_NAME)
DEFAULT_METHODS = tuple(m.name for m in REGISTRY if m.default)
LATENT_METHODS = tuple(m.name for m in REGISTRY if m.over_latents)
NO_BUDGET = tuple(m.name for m in REGISTRY if m.budget == "none")  # one answer each, before any intervention
# The curves' budget axis: environment episodes (GAIL: its steps, where the rows have them), else queries.
EPISODE_BUDGET = tuple(t for m in REGISTRY if m.budget in ("episodes", "steps") for t in m.written_as)
POLICY_ANSWERS = tuple(t for m in REGISTRY if not m.answers_graph for t in m.written_as)  # no graph to be the true one


def method(name: str) -> InterventionMethod:
    if name not in BY_NAME:
        raise ValueError(f"unknown method {name!r}; expected one of {', '.join(METHODS)}")
    return BY_NAME[name]


def method_rows(name: str, ctx: StudyContext, inputs: MethodInputs) -> list[dict]:
    """One method's rows for one seed."""
    m = method(name)
    if m.rows is None:
        raise ValueError(f"{name} runs by its own task (tasks.gail), not through method_rows")
    if m.needs_expert and inputs.expert_act is None:
        raise ValueError(f"{name} needs the expert (MethodInputs.expert_act)")
    if m.wants_demos(inputs.budget) and inputs.demos is None:
        raise ValueError(f"{name} needs the demonstrations (MethodInputs.demos)")
    if m.needs_refits and inputs.act_for is None:
        raise ValueError(f"{name} acts with a refit per candidate graph (MethodInputs.act_for)")
    return m.rows(ctx, inputs)


def methods_help() -> str:
    """The CLI's description of ``--method``, from the registry."""
    skipped = [m.name for m in REGISTRY if not m.default and not m.needs_refits]
    refitting = [m.name for m in REGISTRY if m.needs_refits]
    names = "; ".join(f"{m.name}: {m.help}" for m in REGISTRY)
    return (f"{names}. A comma list, or all (all but {', '.join(skipped)}, and {', '.join(refitting)} only over named suspects "
            f"of at most {MAX_REFIT_CANDIDATES} candidates; Atari: {', '.join(LATENT_METHODS)})")
