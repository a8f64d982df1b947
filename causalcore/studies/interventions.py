"""The intervention study of chapter 5: what every method of one seed shares (:class:`StudyContext`).

The methods themselves, and how each becomes rows of the ``interventions``
table, are registered in ``causalcore.studies.methods``. Rewards are measured on separate evaluation episodes that never count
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

from causalcore.data import seeds
from causalcore.envs.environments import make_env, state_dims, true_graph
from causalcore.imitation.graph_conditional import GraphConditionalMLP
from causalcore.search.disagreement import collect_pi_mix_states, most_disputed
from causalcore.search.expert_query import (
    expert_on_original_states,
)
from causalcore.search.graphs import (
    GraphDistribution,
    Uniform,
    hamming,
    to_bits,
)
from causalcore.search.linear_model import DEFAULT_RIDGE, DEFAULT_TEMPERATURE, GaussianPrior
from causalcore.search.policy_execution import (
    ActFor,
    evaluate_graphs,
    make_episode_return,
)
from causalcore.search.support import DemonstrationSupport
from causalcore.search.suspects import UNIFORM_PRIOR_ONLY, SuspectSubsets

if TYPE_CHECKING:
    from causalcore.representation.latents import LatentAtari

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
    # A user's recorded demonstrations: the environment's own observation is the state (whatever it
    # holds that the user suspects is already in it), the expert sees all of it, no true graph is known.
    recorded: bool = False
    # The search's hypotheses: None, every graph (the thesis's); else these variables' subsets, the others kept
    # as causes (causalcore.search.suspects).
    suspects: tuple[int, ...] | None = None

    def __post_init__(self) -> None:
        if self.suspects is not None and self.prior != "uniform":
            raise ValueError(UNIFORM_PRIOR_ONLY)

    def search_space(self, n_vars: int) -> SuspectSubsets | None:
        """The candidates when suspects are named (None: all 2^N graphs)."""
        return None if self.suspects is None else SuspectSubsets(n_vars, self.suspects)

    @property
    def setting(self) -> str:
        return "original" if self.recorded else "confounded"

    def make_env(self) -> Callable:
        return lambda: make_env(self.env, self.setting, start=self.start)

    def episode_return(self, model: GraphConditionalMLP, act_for: ActFor | None = None) -> Callable[[np.ndarray], float]:
        """Algorithm 3's interventions: the j-th call plays one episode of pi_G (seeds apart from evaluation);
        pi_G is the shared network's, or ``act_for(G)`` (``make_episode_return``)."""
        seed = seeds.intervention_seed(self.seed)
        if self.latents is not None:
            self._no_act_for(act_for)
            return self.latents.episode_return(model, seed)
        return make_episode_return(self.make_env(), model, seed=seed, act_for=act_for)

    def evaluate_graphs(self, model: GraphConditionalMLP, graphs, act_for: ActFor | None = None) -> dict[str, float]:
        """Each distinct graph's mean return over the evaluation episodes (not interventions); ``act_for`` as in ``episode_return``."""
        if self.latents is not None:
            self._no_act_for(act_for)
            return self.latents.evaluate_graphs(model, graphs, self.n_eval_episodes, self.eval_seed)
        return evaluate_graphs(self.make_env(), model, graphs, self.n_eval_episodes, self.eval_seed, act_for=act_for)

    def _no_act_for(self, act_for: ActFor | None) -> None:
        if act_for is not None:
            raise ValueError(f"{self.env}: policies per graph (refits) act on vector states; over Atari latents the shared network acts")

    def disputed_labels(
        self,
        model: GraphConditionalMLP,
        mix: GraphDistribution,
        n_mix_episodes: int,
        m: int,
        expert_act: Callable[[np.ndarray], np.ndarray],
        rng: np.random.Generator,
        *,
        action_noise: float = 0.0,
        support: DemonstrationSupport | None = None,
    ) -> tuple[np.ndarray, np.ndarray]:
        """The (at most) ``m`` most disputed states pi_mix visits, most disputed first, and the expert's labels.

        Vector states: the expert sees the original variables. Atari: it sees its own
        84x84x4 view of the very same steps. ``action_noise``: pi_mix's random-action interventions
        (``collect_pi_mix_states``); ``support``: only states whose original variables it contains
        are candidates (``causalcore.search.support``).
        """
        seed = seeds.disputed_seed(self.seed)
        if self.latents is not None:
            if action_noise or support is not None:
                raise ValueError("random-action interventions and the support filter are for vector states, not Atari latents")
            from causalcore.representation.latents import expert_labels

            found = self.latents.disputed_states(model, mix, n_mix_episodes, m, seed, rng)
            return found.latents, expert_labels(expert_act, found.expert_frames)
        states = collect_pi_mix_states(self.make_env(), model, mix, n_mix_episodes, seed, rng, action_noise=action_noise)
        n_original = model.n_inputs - state_dims(self.env, self.setting)[1]
        eligible = None if support is None else support.contains(states[:, :n_original])
        if eligible is not None and not eligible.any():
            raise ValueError(f"none of the states of {n_mix_episodes} pi_mix episodes lies within {support.radius} of the "
                             "demonstrations: raise the support radius or the exploration episodes")
        n_candidates = len(states) if eligible is None else int(eligible.sum())
        order = most_disputed(model, states, min(m, n_candidates), mix, rng, eligible=eligible)
        return states[order], expert_on_original_states(expert_act, n_original)(states[order])

    @property
    def eval_seed(self) -> int:
        return seeds.evaluation_seed(self.seed)  # the diagnosis' evaluation seed: BC rows are comparable

    @property
    def truth(self) -> np.ndarray | None:
        """The expert's graph; over Atari variables the representation's (None over a VAE's latents), None on
        recorded demonstrations (unknown)."""
        if self.latents is not None:
            return self.latents.truth
        return None if self.recorded else true_graph(self.env, "confounded")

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
        truth = self.truth
        if truth is None:
            return None  # no true graph over latents or a user's variables: missing, not a number
        return -1 if graph is None else hamming(graph, truth)


def _prior(
    ctx: StudyContext,
    prior: GaussianPrior | None,
    q: GraphDistribution | None = None,
    temperature: float = DEFAULT_TEMPERATURE,
    strength: float = DEFAULT_RIDGE,
) -> GaussianPrior | None:
    """The MAP prior of a search: none (ridge) when uniform; for "disc", ``prior`` or the one derived from q(G)."""
    if ctx.prior == "uniform":
        return None
    if prior is None and q is not None:
        return GaussianPrior.from_distribution(q, temperature, strength)
    if prior is None:
        raise ValueError(f"prior {ctx.prior!r} needs the learned q(G) (causalcore.search.discovery) or a GaussianPrior")
    return prior


def _mix(ctx: StudyContext, n_vars: int, q: GraphDistribution | None) -> GraphDistribution:
    """The graphs pi_mix explores with and averages over: q(G) for "disc", else uniform (over the suspects' subsets where named)."""
    if ctx.suspects is not None:
        return ctx.search_space(n_vars)
    if ctx.prior == "disc":
        if q is None:
            raise ValueError("prior 'disc' needs the learned q(G) (causalcore.search.discovery) for pi_mix")
        return q
    return Uniform(n_vars)
