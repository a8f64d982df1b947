"""Which states do the causal hypotheses dispute? (thesis section 4.3.1, Algorithms 1 and 2)

The mix policy averages the graph-conditional policies over a distribution of
graphs, pi_mix(A | S) = E_G pi_G(A | S), and the disagreement of a state is the
KL divergence to the mean (query by committee):

    D(S) = E_G KL(pi_G(. | S) || pi_mix(. | S)).

That is for discrete actions (softmax policies, from logits [K, B, A]). For the
deterministic continuous policies of Hopper there is no distribution to
compare; the analogue is the spread of the graphs' actions around their mean,

    D(S) = E_G || a_G(S) - E_G' a_G'(S) ||^2     (squared Euclidean distance),

which is 2 sigma^2 times the KL from N(a_G, sigma^2 I) to N(mean action,
sigma^2 I) for any shared sigma, so it ranks states as the KL would. Only
the ranking matters to :func:`select_queries`, which returns the ``m`` most
disputed states (the states to ask the expert about).

All functions here take and return NumPy arrays; weights over the K graphs
are uniform unless given (they are normalized to sum to one).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import torch
from scipy.special import log_softmax, logsumexp

from causalcore.envs.rollout import run_episodes
from causalcore.imitation.graph_conditional import GraphConditionalMLP, GraphPolicy
from causalcore.search.graphs import GraphDistribution, all_graphs, as_graphs, to_bits


def _weights(weights, k: int) -> np.ndarray:
    if weights is None:
        return np.full(k, 1.0 / k)
    w = np.asarray(weights, dtype=np.float64)
    if w.shape != (k,):
        raise ValueError(f"expected one weight per graph ({k}), got shape {w.shape}")
    if (w < 0).any() or not np.isfinite(w).all() or w.sum() <= 0:
        raise ValueError("graph weights must be finite, non-negative, with a positive sum")
    return w / w.sum()


def mixture_log_probs(logits, weights=None) -> np.ndarray:
    """log pi_mix(a | S) = log sum_G w_G softmax(logits_G)(a): [K, B, A] -> [B, A]."""
    logits = np.asarray(logits, dtype=np.float64)
    if logits.ndim != 3:
        raise ValueError(f"expected logits of shape [K graphs, B states, A actions], got {logits.shape}")
    w = _weights(weights, logits.shape[0])  # [K]
    log_p = log_softmax(logits, axis=-1)  # [K, B, A]
    return logsumexp(log_p, axis=0, b=w[:, None, None])  # [B, A]; -inf where no graph gives mass


def kl_disagreement(logits, weights=None) -> np.ndarray:
    """D(S) = sum_G w_G KL(pi_G(. | S) || pi_mix(. | S)) for softmax policies: [K, B, A] -> [B].

    Equivalently the generalized Jensen-Shannon divergence of the graphs' action
    distributions: zero iff every graph (with positive weight) agrees.
    """
    logits = np.asarray(logits, dtype=np.float64)
    if logits.ndim != 3:
        raise ValueError(f"expected logits of shape [K graphs, B states, A actions], got {logits.shape}")
    w = _weights(weights, logits.shape[0])  # [K]
    logits, w = logits[w > 0], w[w > 0]  # graphs without weight take no part
    log_p = log_softmax(logits, axis=-1)  # [K, B, A]
    log_mix = mixture_log_probs(logits, w)  # [B, A]
    p = np.exp(log_p)  # [K, B, A]
    with np.errstate(invalid="ignore"):
        terms = np.where(p > 0, p * (log_p - log_mix[None]), 0.0)  # [K, B, A]; 0 log 0 = 0
    kl = terms.sum(axis=-1)  # [K, B]
    return np.clip(w @ kl, 0.0, None)  # [B]; clip float round-off below zero


def action_spread(actions, weights=None) -> np.ndarray:
    """D(S) = sum_G w_G ||a_G(S) - a_mean(S)||^2 for deterministic policies: [K, B, k] -> [B].

    ``a_mean`` is the weighted mean action; the distance sums over action dimensions.
    """
    actions = np.asarray(actions, dtype=np.float64)
    if actions.ndim == 2:  # one action dimension: [K, B]
        actions = actions[..., None]
    if actions.ndim != 3:
        raise ValueError(f"expected actions of shape [K graphs, B states, k dims], got {actions.shape}")
    w = _weights(weights, actions.shape[0])  # [K]
    mean = np.einsum("k,kbd->bd", w, actions)  # [B, k]
    sq = ((actions - mean[None]) ** 2).sum(axis=-1)  # [K, B]
    return w @ sq  # [B]


def select_queries(scores, m: int) -> np.ndarray:
    """Indices of the ``m`` most disputed states, most disputed first (ties: lower index first).

    Asking for more states than there are returns all of them, ranked; the
    caller counts ``len(result)`` expert queries.
    """
    scores = np.asarray(scores, dtype=np.float64)
    if scores.ndim != 1:
        raise ValueError(f"expected one disagreement score per state, got shape {scores.shape}")
    if m <= 0:
        raise ValueError(f"the number of queries must be positive, got {m}")
    if np.isnan(scores).any():
        raise ValueError("disagreement scores contain NaN")
    order = np.argsort(-scores, kind="stable")  # [B], descending
    return order[:m]


# --- the committee of graphs and the model's outputs -----------------------------------


def committee(
    dist: GraphDistribution, rng: np.random.Generator, max_graphs: int = 256
) -> tuple[np.ndarray, np.ndarray]:
    """The graphs pi_mix averages over, and their weights: ([K, N] int8, [K]).

    Exact when 2^N <= ``max_graphs``: every graph with positive probability,
    weighted by p(G). Otherwise a Monte-Carlo committee of ``max_graphs``
    graphs drawn from ``dist`` with equal weights (Hopper: N = 14).
    """
    if max_graphs <= 0:
        raise ValueError(f"max_graphs must be positive, got {max_graphs}")
    if 2**dist.n_vars <= max_graphs:
        graphs = all_graphs(dist.n_vars)  # [2^N, N]
        p = np.exp(dist.log_prob(graphs))  # [2^N]
        keep = p > 0
        return graphs[keep], p[keep] / p[keep].sum()
    graphs = dist.sample(max_graphs, rng)  # [K, N]
    return graphs, np.full(max_graphs, 1.0 / max_graphs)


@torch.no_grad()
def graph_outputs(
    model: GraphConditionalMLP, states, graphs, *, max_rows: int = 1 << 18
) -> np.ndarray:
    """Every graph's output on every state: [B, N] x [K, N] -> [K, B, out] (logits or actions).

    Batched with ``model.forward_graphs``; graphs are taken in chunks of at most
    ``max_rows`` (graph, state) rows per pass, to bound memory for large K.
    """
    x = torch.as_tensor(np.asarray(states, dtype=np.float32))  # [B, D]
    g = torch.as_tensor(as_graphs(graphs, model.n_vars).astype(np.float32))  # [K, N]
    if x.ndim != 2 or x.shape[1] != model.n_inputs:
        raise ValueError(f"expected states of shape [B, {model.n_inputs}], got {tuple(x.shape)}")
    per_chunk = max(1, max_rows // max(1, x.shape[0]))
    outs = [model.forward_graphs(x, g[i : i + per_chunk]) for i in range(0, len(g), per_chunk)]
    return torch.cat(outs, dim=0).numpy()  # [K, B, out]


def disagreement_scores(
    model: GraphConditionalMLP, states, graphs, weights=None, *, batch_states: int = 4096
) -> np.ndarray:
    """D(S) of every state under the committee ``graphs`` (weights uniform unless given): [B].

    KL to the mean for a discrete (softmax) model, action spread for a continuous one.
    States are scored ``batch_states`` at a time.
    """
    states = np.asarray(states, dtype=np.float32)
    score = kl_disagreement if model.discrete else action_spread
    parts = [
        score(graph_outputs(model, states[i : i + batch_states], graphs), weights)
        for i in range(0, len(states), batch_states)
    ]
    return np.concatenate(parts) if parts else np.zeros(0)


def most_disputed(
    model: GraphConditionalMLP,
    states,
    m: int,
    dist: GraphDistribution,
    rng: np.random.Generator,
    *,
    max_graphs: int = 256,
    eligible: np.ndarray | None = None,
) -> np.ndarray:
    """Indices of the ``m`` states with the highest D(S) under pi_mix over ``dist``, most disputed first.

    The selection step of Algorithms 1 and 2: ``committee`` -> ``disagreement_scores``
    -> ``select_queries``. A prefix of the result is the answer for a smaller ``m``.
    ``eligible`` ([B] bool, e.g. ``DemonstrationSupport.contains``): only those states may be chosen;
    the indices still point into ``states``.
    """
    graphs, weights = committee(dist, rng, max_graphs)
    if eligible is None:
        return select_queries(disagreement_scores(model, states, graphs, weights), m)
    eligible = np.asarray(eligible, dtype=bool)
    if eligible.shape != (len(states),):
        raise ValueError(f"expected one eligibility flag per state ({len(states)}), got shape {eligible.shape}")
    candidates = np.flatnonzero(eligible)  # [C]
    if not len(candidates):
        raise ValueError("no state is eligible for a query")
    scores = disagreement_scores(model, np.asarray(states)[candidates], graphs, weights)  # [C]
    return candidates[select_queries(scores, m)]


def collect_pi_mix_states(
    make_env: Callable,
    model: GraphConditionalMLP,
    graph_dist: GraphDistribution,
    n_episodes: int,
    seed: int,
    rng: np.random.Generator,
    *,
    max_parallel: int = 64,
    action_noise: float = 0.0,
) -> np.ndarray:
    """States visited by pi_mix: one graph G ~ ``graph_dist`` per episode, pi_G for the whole episode.

    The exploration of section 4.3.1 (soft intervention on A_{t-1}). Episodes
    use ``rollout.run_episodes`` seeding (episode j resets with
    ``episode_seed(seed, j)``); episodes sharing a graph share one batched
    policy. Returns the visited states as the policy sees them: [T_total, N].

    ``action_noise`` p: at each step, with probability p, the action executed is drawn uniformly from
    the action space instead (:class:`RandomActionIntervention`, draws from ``rng``). On Hopper's
    pi_mix the imitators' own previous actions stay close to the expert's while the state is still
    near the demonstrations, so the labels there cannot tell the previous action from a cause;
    a random action at t-1 barely moves the state at t and unties the two.
    """
    if n_episodes <= 0:
        raise ValueError(f"n_episodes must be positive, got {n_episodes}")
    if not 0.0 <= action_noise <= 1.0:
        raise ValueError(f"action_noise is a probability, got {action_noise}")
    graphs = graph_dist.sample(n_episodes, rng)  # [n_episodes, N]
    space = None
    if action_noise > 0:
        env = make_env()
        space = env.action_space
        env.close()
    policies: dict[str, Callable] = {}
    acts = []
    for g in graphs:
        key = to_bits(g)
        if key not in policies:
            policy = GraphPolicy(model, g)
            policies[key] = policy if space is None else RandomActionIntervention(policy, space, action_noise, rng)
        acts.append(policies[key])
    episodes = run_episodes(make_env, acts, n_episodes, seed, record=True, max_parallel=max_parallel)
    return np.concatenate([np.asarray(o, dtype=np.float32).reshape(len(o), -1) for o in episodes.obs])


class RandomActionIntervention:
    """A batched policy whose action is replaced, with probability ``p`` per state, by a uniform draw from ``space``.

    Discrete spaces draw an action index, boxes a point between their (finite) bounds; draws use ``rng``.
    """

    def __init__(self, policy: Callable[[np.ndarray], np.ndarray], space, p: float, rng: np.random.Generator):
        import gymnasium as gym

        self.discrete = isinstance(space, gym.spaces.Discrete)
        if not self.discrete and not (isinstance(space, gym.spaces.Box) and np.isfinite(space.low).all() and np.isfinite(space.high).all()):
            raise ValueError(f"random-action interventions need a discrete or bounded box action space, got {space}")
        self.policy, self.space, self.p, self.rng = policy, space, float(p), rng

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        actions = np.array(self.policy(obs))  # a copy: [B] or [B, k]
        swap = self.rng.random(len(actions)) < self.p  # [B]
        n = int(swap.sum())
        if n:
            if self.discrete:
                actions[swap] = self.rng.integers(0, self.space.n, n)
            else:
                low, high = self.space.low, self.space.high
                actions[swap] = self.rng.uniform(low, high, (n, *low.shape)).astype(actions.dtype)
        return actions
