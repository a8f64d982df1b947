"""Table 4.1: the mutual information of each state variable with the expert's action, and given the causes."""

from __future__ import annotations

import numpy as np

from causalcore.data.demonstrations import Demonstrations, iter_demo_batches
from causalcore.envs.environments import get_spec, true_graph
from causalcore.representation.mutual_information import (
    KD_TREE_MAX_DIMS,
    bits,
    conditional_mutual_information,
    conditional_mutual_information_columns,
    mutual_information,
)

# Names of the original state variables, where the environment documents them.
STATE_NAMES = {"mountaincar": ("position", "velocity")}


def variable_names(env: str, n_obs: int, n_action: int) -> list[str]:
    """Names of the confounded state's variables: the original state, then the previous action."""
    spec = get_spec(env)
    obs_names = list(STATE_NAMES.get(spec.name, ()))
    if len(obs_names) != n_obs:
        obs_names = [f"obs_{i}" for i in range(n_obs)]
    action_names = ["prev_action"] if n_action == 1 else [f"prev_action_{j}" for j in range(n_action)]
    return obs_names + action_names


def lagged(demos: Demonstrations) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Rows with a predecessor in their episode: (X_t confounded [m, d], A_t, S_{t-1}, A_{t-1}).

    Each episode's first step is dropped: it has no previous state.
    """
    states = demos.states("confounded")  # [n, d_obs + d_action]
    order = np.lexsort((demos.step, demos.episode))
    episode, step = demos.episode[order], demos.step[order]
    has_prev = np.zeros(len(order), dtype=bool)
    has_prev[1:] = (episode[1:] == episode[:-1]) & (step[1:] == step[:-1] + 1)
    now = order[has_prev]
    before = order[np.flatnonzero(has_prev) - 1]
    action = demos.action.reshape(len(demos), -1).astype(np.float64)
    return states[now], action[now], demos.obs[before].reshape(len(before), -1), demos.prev_action[now]


def table_4_1_rows(
    demos: Demonstrations, env: str, *, k: int = 3, names: list[str] | None = None
) -> list[dict]:
    """Rows of the ``mutual_information`` table (thesis Table 4.1) for vector demonstrations.

    For each variable X_i_t of the confounded state (original state, then the
    previous action): ``mi`` = I(X_i_t; A_t) and ``conditional_mi`` =
    I(X_i_t; A_t | S_{t-1}, A_{t-1}), both in bits, where S_{t-1} is the
    original state one step earlier in the same episode and A_{t-1} the action
    taken there (the confounded state's previous action at t). ``is_cause``
    is the environment's true graph (``causalcore.envs.environments.true_graph``).
    """
    x_t, a_t, s_prev, a_prev = lagged(demos)
    n_vars = x_t.shape[1]
    names = list(names) if names is not None else variable_names(env, demos.obs[0].size, demos.prev_action.shape[1])
    if len(names) != n_vars:
        raise ValueError(f"{len(names)} variable names for {n_vars} confounded state variables")
    graph = true_graph(env, "confounded")
    if len(graph) != n_vars:
        raise ValueError(
            f"{env}: the true graph has {len(graph)} variables, the demonstrations {n_vars}; "
            "were they collected on another environment?"
        )
    if len(x_t) <= k:
        raise ValueError(
            f"only {len(x_t)} samples have a previous step in their episode, k={k} needs more; collect more demonstrations"
        )
    z = np.hstack([s_prev, a_prev])  # the confounder (S_{t-1}, A_{t-1})
    if 1 + a_t.shape[1] + z.shape[1] <= KD_TREE_MAX_DIMS:
        conditional = [conditional_mutual_information(x_t[:, i], a_t, z, k=k) for i in range(n_vars)]
    else:
        conditional = conditional_mutual_information_columns(x_t, a_t, z, k=k)
    return [
        dict(
            env=env,
            variable=name,
            is_cause=bool(graph[i]),
            mi=bits(mutual_information(x_t[:, i], a_t, k=k)),
            conditional_mi=bits(float(conditional[i])),
        )
        for i, name in enumerate(names)
    ]


def previous_action_information(prev_action: np.ndarray, action: np.ndarray, n_actions: int) -> dict:
    """What the previous action alone tells about the next one, from their joint frequencies (discrete actions).

    - ``mi``: I(A_{t-1}; A_t) in bits, the plug-in estimate (its bias, (n_actions - 1)^2 / (2 n ln 2) bits,
      is below 0.001 bits for Atari's 6-9 actions at 10,000 samples and up);
    - ``action_entropy``: H(A_t) in bits, what there is to tell;
    - ``repeat``: the share of steps whose action equals the previous one;
    - ``prev_accuracy``: the accuracy of answering, for each previous action, its most frequent next action:
      the best any imitator that reads the previous action alone can do on these demonstrations;
    - ``prior_accuracy``: the accuracy of always answering the most frequent action.
    """
    prev_action, action = np.asarray(prev_action, dtype=np.int64), np.asarray(action, dtype=np.int64)
    if len(prev_action) != len(action) or not len(action):
        raise ValueError(f"need as many previous actions as actions, and some: got {len(prev_action)} and {len(action)}")
    if min(prev_action.min(), action.min()) < 0 or max(prev_action.max(), action.max()) >= n_actions:
        raise ValueError(f"actions outside 0..{n_actions - 1}: were the demonstrations recorded on another game?")
    joint = np.zeros((n_actions, n_actions))  # [previous, next]
    np.add.at(joint, (prev_action, action), 1.0)
    p = joint / len(action)
    p_prev, p_next = p.sum(axis=1), p.sum(axis=0)
    seen = p > 0
    mi = float(np.sum(p[seen] * np.log2(p[seen] / np.outer(p_prev, p_next)[seen])))
    return dict(
        mi=max(mi, 0.0),  # a sum of rounding errors where the two are independent
        action_entropy=float(-np.sum(p_next[p_next > 0] * np.log2(p_next[p_next > 0]))),
        repeat=float(np.trace(p)),
        prev_accuracy=float(p.max(axis=1).sum()),
        prior_accuracy=float(p_next.max()),
    )


def previous_action_rows(env: str, prev_action: np.ndarray, action: np.ndarray, n_actions: int) -> list[dict]:
    """Table 4.1 of an Atari game: the frames are not named variables, so the previous action is its one row.

    ``conditional_mi`` is I(A_{t-1}; A_t | S_{t-1}, A_{t-1}), zero by definition (the previous action is in
    what it is conditioned on), as the k-NN estimate of MountainCar's previous action comes out near zero.
    """
    return [dict(env=env, variable="prev_action", is_cause=False, conditional_mi=0.0,
                 **previous_action_information(prev_action, action, n_actions))]


def stored_action_pairs(path, n_samples: int) -> tuple[np.ndarray, np.ndarray]:
    """The first ``n_samples`` (previous action, action) pairs of a stored demonstration file, without its frames."""
    prev, action, held = [], [], 0
    for batch in iter_demo_batches(path, columns=["prev_action", "action"]):
        # prev_action is a one-float list per row (the action's index), action an integer.
        prev.append(batch.column("prev_action").flatten().to_numpy().astype(np.int64))
        action.append(batch.column("action").to_numpy().astype(np.int64))
        held += batch.num_rows
        if held >= n_samples:
            break
    if held < n_samples:
        raise ValueError(f"{path}: holds {held} demonstrations, fewer than the {n_samples} asked for")
    return np.concatenate(prev)[:n_samples], np.concatenate(action)[:n_samples]
