"""Intervention by policy execution (thesis section 4.3.2, Algorithm 3).

A bandit over graphs: sample G ~ p(G) ∝ exp(<w, G> / T), run one episode of
pi_G, refit the linear model R(G) ≈ <w, G> + b on every (G, R) pair so far
(``causalcore.search.linear_model``); the answer is the mode of p(G),
G_i = 1 iff w_i > 0. :class:`PolicyExecutionConfig` holds the levers for
noisy returns (Thompson sampling, a temperature schedule, episodes per graph).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, fields

import numpy as np

from causalcore.envs.rollout import episode_seed, run_episodes
from causalcore.imitation.graph_conditional import GraphConditionalMLP, GraphPolicy
from causalcore.search.graphs import (
    ActFor,
    as_graphs,
    to_bits,
)
from causalcore.search.linear_model import (
    ANSWERS,
    DEFAULT_RIDGE,
    DEFAULT_TEMPERATURE,
    SAMPLERS,
    GaussianPrior,
    SearchHistory,
    SearchStep,
    linear_graph_search,
)


@dataclass(frozen=True, kw_only=True)
class PolicyExecutionConfig:
    """How Algorithm 3 spends its episodes (``linear_graph_search`` has the details of each lever).

    The defaults are the thesis's algorithm: one episode per graph drawn from exp(<w, G> / T) at a
    constant T, the answer the mode of the fitted w. ``sampler="thompson"`` draws w from the
    Bayesian posterior instead (noise variance from the residuals); ``temperature_end`` anneals T
    geometrically over the budget; ``episodes_per_graph`` plays each drawn graph that many times
    (each episode counts); ``answer="draw"`` answers with the last graph drawn instead of the
    posterior mean's mode. Thompson sampling has no temperature: ``temperature`` then only sets the
    disc prior's mean (``GaussianPrior.from_distribution``), whose draws keep variable i with about
    q_i (0.71 for q_i = 0.7, 0.90 for 0.9 at T = 0.5 and ridge 1). ``sampler="top-two"`` is top-two
    Thompson sampling (``linear_graph_search``): half the episodes go to a runner-up graph.
    ``log_return`` regresses log(max(R, 1)) instead of R: a cause multiplies Hopper's return
    (``causalcore.search.bandits``), so its effect is additive in the log. It needs positive returns
    (a return below 1 counts as 1) and is keyed in ``to_dict`` only when set.
    """

    sampler: str = "boltzmann"
    temperature: float = DEFAULT_TEMPERATURE
    temperature_end: float | None = None
    episodes_per_graph: int = 1
    answer: str = "mean"
    ridge: float = DEFAULT_RIDGE
    log_return: bool = False

    def __post_init__(self) -> None:
        if self.sampler not in SAMPLERS:
            raise ValueError(f"PolicyExecutionConfig.sampler must be one of {', '.join(SAMPLERS)}, got {self.sampler!r}")
        if self.answer not in ANSWERS:
            raise ValueError(f"PolicyExecutionConfig.answer must be one of {', '.join(ANSWERS)}, got {self.answer!r}")
        for name in ("temperature", "temperature_end"):
            t = getattr(self, name)
            if t is not None and not (isinstance(t, int | float) and t > 0 and np.isfinite(t)):
                raise ValueError(f"PolicyExecutionConfig.{name} must be a positive number, got {t!r}")
        if not (isinstance(self.episodes_per_graph, int) and self.episodes_per_graph > 0):
            raise ValueError(f"PolicyExecutionConfig.episodes_per_graph must be a positive integer, got {self.episodes_per_graph!r}")
        if not (isinstance(self.ridge, int | float) and self.ridge > 0):
            raise ValueError(f"PolicyExecutionConfig.ridge must be positive, got {self.ridge!r}")
        if not isinstance(self.log_return, bool):
            raise ValueError(f"PolicyExecutionConfig.log_return is True or False, got {self.log_return!r}")

    def to_dict(self) -> dict:
        """Every field, except those added later (``KEYED_WHEN_SET``) at their default: the result files
        hashed from the older configs keep their names."""
        return {f.name: getattr(self, f.name) for f in fields(self) if f.name not in KEYED_WHEN_SET or getattr(self, f.name) != f.default}


KEYED_WHEN_SET = ("log_return",)

LOG_RETURN_FLOOR = 1.0  # log_return takes log(max(R, 1)): a return at or below 0 has no log


def log_return_target(returns: np.ndarray) -> np.ndarray:
    """log(max(R, ``LOG_RETURN_FLOOR``)), elementwise: the target ``PolicyExecutionConfig.log_return`` regresses."""
    return np.log(np.maximum(np.asarray(returns, dtype=np.float64), LOG_RETURN_FLOOR))


def policy_execution_search(
    episode_return: Callable[[np.ndarray], float],
    n_vars: int,
    budget: int,
    rng: np.random.Generator,
    *,
    config: PolicyExecutionConfig | None = None,
    prior: GaussianPrior | None = None,
    standardize: bool = True,
    progress: Callable[[SearchStep], None] | None = None,
) -> SearchHistory:
    """Algorithm 3: ``budget`` episodes, each of the policy of a drawn graph G (``config``: how drawn).

    ``episode_return(graph [N] int8) -> float`` runs one episode of pi_G (an
    intervention) and returns its return; e.g. for an environment::

        counter = itertools.count()
        def episode_return(g):
            return run_episodes(make_env, GraphPolicy(model, g), 1, seed=episode_seed(s, next(counter))).returns[0]

    After every episode, w is refitted by MAP / ridge regression on all
    (G, R) pairs (module docstring: scaling, temperature, prior) and the
    history records the current answer (by default the most probable graph,
    G_i = 1 iff w_i > 0); evaluate those graphs on separate episodes, which
    are not interventions.
    """
    config = config or PolicyExecutionConfig()
    return linear_graph_search(
        lambda graphs: np.array([float(episode_return(g)) for g in graphs]),
        n_vars,
        budget,
        rng,
        maximize=True,
        temperature=config.temperature,
        ridge=config.ridge,
        prior=prior,
        standardize=standardize,
        sampler=config.sampler,
        temperature_end=config.temperature_end,
        repeats=config.episodes_per_graph,
        answer=config.answer,
        transform=log_return_target if config.log_return else None,
        progress=progress,
    )




def make_episode_return(
    make_env: Callable, model: GraphConditionalMLP, seed: int, *, act_for: ActFor | None = None
) -> Callable[[np.ndarray], float]:
    """The ``episode_return`` of :func:`policy_execution_search` for a real environment.

    The j-th call runs one episode of pi_G (the greedy ``GraphPolicy``) reset
    with seed ``episode_seed(seed, j)``: every intervention meets a new start
    state, reproducibly. Use a ``seed`` apart from the evaluation episodes'.
    ``act_for(G)``: pi_G's act function instead of the shared network's ``GraphPolicy(model, G)``,
    e.g. a BC refitted on each candidate graph (``causalcore.studies.refit.refits_act_for``).
    """
    calls = 0
    policy_for = act_for or (lambda g: GraphPolicy(model, g))

    def episode_return(graph: np.ndarray) -> float:
        nonlocal calls
        episodes = run_episodes(make_env, policy_for(graph), 1, seed=episode_seed(seed, calls))
        calls += 1
        return float(episodes.returns[0])

    return episode_return


def evaluate_graphs(
    make_env: Callable, model: GraphConditionalMLP, graphs, n_episodes: int, seed: int, *, act_for: ActFor | None = None
) -> dict[str, float]:
    """Mean return of each distinct graph's policy over ``n_episodes`` evaluation episodes.

    Keyed by bit string (a history's best graphs repeat: each is run once).
    Every graph meets the same start states (the same ``seed``: common random
    numbers), so differences between graphs are not start-state noise. These
    episodes are measurements, not interventions: do not count them.
    ``act_for``: as in :func:`make_episode_return`.
    """
    policy_for = act_for or (lambda g: GraphPolicy(model, g))
    out: dict[str, float] = {}
    for g in as_graphs(graphs, model.n_vars):
        key = to_bits(g)
        if key not in out:
            out[key] = run_episodes(make_env, policy_for(g), n_episodes, seed).mean_return
    return out
