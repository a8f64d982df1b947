"""How a learned q(G) weighs the true graph and the nuisance-free graphs, against the uniform and the sparsity prior."""

from __future__ import annotations

import math

import numpy as np

from causalcore.search.discovery_q import LatentGraphDistribution
from causalcore.search.graphs import all_graphs, as_graphs, to_bits

GRAPH_PROBS_MAX_VARS = 6  # graph_mass lists q(G) of every graph up to 64 of them (a figure's worth)


def sparsity_prior(graphs, sparsity: float) -> np.ndarray:
    """p(G) ∝ exp(-lambda |G|) of each graph [K, N]: independent Bernoullis with P(G_i = 1) = sigmoid(-lambda)."""
    g = as_graphs(graphs)
    on = 1.0 / (1.0 + math.exp(sparsity))
    return np.prod(np.where(g == 1, on, 1.0 - on), axis=1)  # [K]


def graph_mass(distribution, truth, n_nuisance: int, sparsity: float) -> dict:
    """How a learned q(G) weighs the true graph and the nuisance-free graphs, beside two references.

    ``truth``: the expert's graph [N]; the last ``n_nuisance`` variables are the
    nuisances (the previous action). Returns the mass q(G) puts on the true graph
    and on graphs with no nuisance as a cause, the same masses under the uniform
    prior (2^-N and 2^-k) and under the sparsity prior alone, p(G) ∝ exp(-lambda |G|)
    (independent Bernoullis with P(G_i = 1) = sigmoid(-lambda)): what eq. 4.2
    gives before the demonstrations have any say. And the mode, and whether it is the truth,
    and for N <= ``GRAPH_PROBS_MAX_VARS`` q(G) of every graph in ``all_graphs`` order
    (``graph_probs``; None above). Exact for N <= 12 (every graph enumerated) and for the
    latent family (given U the G_i are independent: the mean over its fixed draws of U);
    else from the marginals.
    """
    truth = as_graphs(truth)[0]
    n_vars = len(truth)
    if not 0 < n_nuisance < n_vars:
        raise ValueError(f"need between 1 and {n_vars - 1} nuisance variables, got {n_nuisance}")
    nuisance = np.arange(n_vars) >= n_vars - n_nuisance  # [N]
    probs = None
    if n_vars <= 12:
        graphs = all_graphs(n_vars)  # [K, N]
        probs = np.exp(distribution.log_prob(graphs))  # [K]
        free = float(probs[~graphs[:, nuisance].any(axis=1)].sum())
    elif isinstance(distribution, LatentGraphDistribution):
        free = distribution.prob_none(nuisance)
    else:  # independent Bernoullis
        free = float(np.prod(1.0 - distribution.marginals()[nuisance]))
    mode = distribution.mode()
    return {
        "p_true_graph": float(np.exp(distribution.log_prob(truth[None])[0])),
        "p_nuisance_free": free,
        "uniform_true_graph": 2.0**-n_vars,
        "uniform_nuisance_free": 2.0**-n_nuisance,
        "prior_true_graph": float(sparsity_prior(truth[None], sparsity)[0]),
        "prior_nuisance_free": float(sparsity_prior(np.zeros((1, n_nuisance), dtype=np.int8), sparsity)[0]),
        "mode": to_bits(mode),
        "mode_is_true": bool((mode == truth).all()),
        "graph_probs": probs.tolist() if probs is not None and n_vars <= GRAPH_PROBS_MAX_VARS else None,
    }
