"""Saving and loading a fitted variational causal discovery: one ``.pt`` of plain values and tensors."""

from __future__ import annotations

from pathlib import Path

import torch

from causalcore.data.atomic import atomic_path
from causalcore.imitation.graph_conditional import GraphConditionalMLP
from causalcore.search.discovery import Discovery, DiscoveryConfig, _make_q

FORMAT = "ccil-discovery-v1"


def save_discovery(result: Discovery, path) -> None:
    """One ``.pt`` of plain values and tensors: the config, policy and q(G) state dicts, the log. Atomic."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    blob = {
        "format": FORMAT,
        "config": result.config.to_dict(),
        "policy_config": result.model.config(),
        "policy_state": result.model.state_dict(),
        "q_state": result.q_state,
        "n_vars": result.model.n_vars,
        "log": result.log,
        "noise_std": result.noise_std,
    }
    with atomic_path(path) as tmp:
        torch.save(blob, tmp)


def load_discovery(path) -> Discovery:
    """Read a file written by :func:`save_discovery` (``weights_only``: tensors and plain values, never code)."""
    try:
        blob = torch.load(path, map_location="cpu", weights_only=True)
    except FileNotFoundError:
        raise
    except Exception as err:  # truncated or foreign files
        raise ValueError(f"{path}: not a readable discovery file ({type(err).__name__}: {err}); delete it and refit") from err
    if not isinstance(blob, dict) or blob.get("format") != FORMAT:
        raise ValueError(f"{path}: not a discovery file (expected format {FORMAT!r}); delete it and refit")
    config = DiscoveryConfig(**blob["config"])
    model = GraphConditionalMLP(**blob["policy_config"])
    model.load_state_dict(blob["policy_state"])
    model.eval()
    n_vars = int(blob["n_vars"])
    q = _make_q(config.variant, n_vars, config, torch.Generator().manual_seed(0))
    q.load_state_dict(blob["q_state"])
    return Discovery(
        model=model, distribution=q.distribution(), config=config, log=list(blob["log"]), q_state=blob["q_state"],
        noise_std=blob.get("noise_std"),
    )
