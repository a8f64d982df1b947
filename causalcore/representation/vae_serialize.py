"""Representation files: a VAE's config and state dict (plus metadata), written atomically, loaded with ``weights_only``.

The weightless Pong readers (the objects, ``causalcore.representation.objects``; the regions,
``causalcore.representation.regions``) are saved and loaded the same way, so the study's tasks take any of them
where they take "the VAE".
"""

from __future__ import annotations

from pathlib import Path

import torch

from causalcore.data.atomic import atomic_path
from causalcore.representation.objects import PongObjects
from causalcore.representation.regions import PongRegions
from causalcore.representation.vae import MODEL_KIND, FrameVAE

READERS = {reader.kind: reader for reader in (PongObjects, PongRegions)}  # the weightless readers, by their file's kind


def save_vae(model: FrameVAE | PongObjects | PongRegions, path: str | Path, *, meta: dict | None = None) -> Path:
    """Save atomically (a temporary file, then a rename): readers see a whole file or none.

    ``meta``: plain values kept beside the weights (e.g. the training config).
    """
    with atomic_path(path) as tmp:
        torch.save({"config": model.config(), "state_dict": model.state_dict(), "meta": meta or {}}, tmp)
    return Path(path)


def load_vae(path: str | Path) -> FrameVAE | PongObjects | PongRegions:
    """Load a saved VAE (or reader) in eval mode; a truncated or foreign file is a one-line ValueError."""
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"{path}: no such VAE file")
    try:
        # weights_only: a VAE file holds tensors and plain values, never code.
        blob = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as exc:  # truncated zip, foreign pickle, ...
        first = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise ValueError(f"{path}: not a readable VAE file ({first}); delete it and rerun to retrain") from None
    reader = READERS.get(blob.get("config", {}).get("kind")) if isinstance(blob, dict) else None
    if reader is not None:
        return reader.from_config(blob["config"]).eval()
    if not isinstance(blob, dict) or blob.get("config", {}).get("kind") != MODEL_KIND:
        raise ValueError(f"{path}: not a VAE file (expected kind {MODEL_KIND!r}); was it saved with causalcore.representation.vae_serialize.save_vae?")
    model = FrameVAE.from_config(blob["config"])
    model.load_state_dict(blob["state_dict"])
    model.eval()
    return model
