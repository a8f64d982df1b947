"""DAgger (Ross et al. 2011), the query-hungry baseline of section 4.3.1.

Each round: roll out the current imitator, ask the expert for its action on
*every* visited state, add those labels to the demonstrations, and retrain by
behavioural cloning on the aggregate. Every label is one expert query, the
same currency as the expert-query search of Algorithms 1 and 2, so the two
compare on one axis (reward vs number of queries).

This is the pure-imitator variant (beta = 0 after the initial BC policy: the
expert never acts in the rollouts). Environment-agnostic: the caller passes
``make_env`` and ``expert_act``, which labels states *as the imitator sees
them* (wrap an expert of original states with
``intervention.expert_on_original_states``).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from causalcore.envs.rollout import run_episodes
from causalcore.imitation.bc import BCConfig, train_bc
from causalcore.imitation.graph_conditional import GraphConditionalMLP, GraphPolicy


@dataclass(frozen=True, kw_only=True)
class DAggerConfig:
    """One DAgger run: ``rounds`` rounds of ``episodes_per_round`` rollouts, at most ``max_queries`` labels."""

    rounds: int = 5
    episodes_per_round: int = 1
    max_queries: int | None = None
    bc: BCConfig = field(default_factory=BCConfig)
    max_parallel: int = 64

    def __post_init__(self) -> None:
        if self.rounds <= 0:
            raise ValueError(f"DAggerConfig.rounds must be positive, got {self.rounds}")
        if self.episodes_per_round <= 0:
            raise ValueError(f"DAggerConfig.episodes_per_round must be positive, got {self.episodes_per_round}")
        if self.max_queries is not None and self.max_queries <= 0:
            raise ValueError(f"DAggerConfig.max_queries must be positive (or None), got {self.max_queries}")


@dataclass(frozen=True)
class DAggerRound:
    """The imitator after a round, and the expert queries spent up to and including it.

    Round 0 is plain BC on the demonstrations (0 queries). ``rollout_return``
    is the mean return of the round's own rollouts (of the previous policy;
    these are interventions, not an evaluation); None for round 0.
    """

    round: int
    n_queries: int
    n_samples: int
    model: GraphConditionalMLP
    train_loss: float
    rollout_return: float | None = None


def run_dagger(
    make_env: Callable,
    expert_act: Callable[[np.ndarray], np.ndarray],
    demo_states: np.ndarray,
    demo_actions: np.ndarray,
    *,
    discrete: bool,
    n_actions: int,
    config: DAggerConfig,
    seed: int,
    demo_episodes: np.ndarray | None = None,
    progress: Callable[[DAggerRound], None] | None = None,
) -> list[DAggerRound]:
    """DAgger from the demonstrations: ``[round 0 (BC), round 1, ...]``, one record per round.

    demo_states [n, N] (as the imitator sees them), demo_actions [n] int or
    [n, k] float; ``expert_act(states [T, N]) -> actions`` labels visited
    states. Round r rolls out round r-1's policy (the all-ones graph) for
    ``episodes_per_round`` episodes (reset seeds from ``seed`` and r), labels
    all T visited states (T queries, cut to what is left of ``max_queries``;
    the run stops when that budget is spent), and retrains from scratch with
    ``train_bc(config.bc, seed=seed)`` on demonstrations plus all labels.
    ``demo_episodes`` [n], the demonstrations' episode ids, lets early stopping (``config.bc.validation``)
    hold out whole episodes: each rollout is labelled as one more episode. None: one episode in time order.
    """
    states = np.asarray(demo_states, dtype=np.float32)
    actions = np.asarray(demo_actions)
    if len(states) != len(actions):
        raise ValueError(f"got {len(actions)} demonstration actions for {len(states)} states")
    ids = None if demo_episodes is None else np.asarray(demo_episodes, dtype=np.int64)
    if ids is not None and len(ids) != len(states):
        raise ValueError(f"got {len(ids)} demonstration episode ids for {len(states)} states")

    def fit(x: np.ndarray, y: np.ndarray):
        return train_bc(x, y, discrete=discrete, n_actions=n_actions, config=config.bc, seed=seed, episodes=ids)

    result = fit(states, actions)
    history = [DAggerRound(round=0, n_queries=0, n_samples=len(states), model=result.model, train_loss=result.train_loss)]
    if progress is not None:
        progress(history[0])
    n_queries = 0
    for r in range(1, config.rounds + 1):
        remaining = None if config.max_queries is None else config.max_queries - n_queries
        if remaining is not None and remaining <= 0:
            break
        episodes = run_episodes(
            make_env,
            GraphPolicy(history[-1].model),
            config.episodes_per_round,
            seed=seed * 100_003 + r,
            record=True,
            max_parallel=config.max_parallel,
        )
        visited = np.concatenate([np.asarray(o, dtype=np.float32).reshape(len(o), -1) for o in episodes.obs])  # [T, N]
        if remaining is not None:
            visited = visited[:remaining]
        labels = np.asarray(expert_act(visited))  # [T] or [T, k]: one query per state
        if len(labels) != len(visited):
            raise ValueError(f"expert_act returned {len(labels)} actions for {len(visited)} states")
        n_queries += len(visited)
        if ids is not None:  # each rollout a new episode, numbered after every id so far
            lengths = [len(o) for o in episodes.obs]
            new = np.repeat(ids.max(initial=-1) + 1 + np.arange(len(lengths)), lengths)[: len(visited)]
            ids = np.concatenate([ids, new])
        states = np.concatenate([states, visited])
        actions = np.concatenate([actions, labels.astype(actions.dtype).reshape(len(labels), *actions.shape[1:])])
        result = fit(states, actions)
        history.append(
            DAggerRound(
                round=r,
                n_queries=n_queries,
                n_samples=len(states),
                model=result.model,
                train_loss=result.train_loss,
                rollout_return=episodes.mean_return,
            )
        )
        if progress is not None:
            progress(history[-1])
    return history
