"""Table 4.1: the mutual information of each state variable with the expert's action, and given the causes."""

from __future__ import annotations

import numpy as np

from causalcore.data.demonstrations import Demonstrations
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
