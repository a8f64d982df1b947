"""Where results and shipped experts live, and the content hash that tells one version of a file from another."""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

PROJECT_ROOT = Path(__file__).resolve().parents[2]


def results_root(out: str | Path | None = None) -> Path:
    """``--out DIR``, else ``$CCIL_RESULTS``, else ``./results``."""
    return Path(out or os.environ.get("CCIL_RESULTS") or "results").resolve()


def experts_dir(path: str | Path | None = None) -> Path:
    """The shipped experts: ``$CCIL_EXPERTS``, else ``experts/`` of this checkout."""
    return Path(path or os.environ.get("CCIL_EXPERTS") or PROJECT_ROOT / "experts").resolve()


def safe_name(name: str) -> str:
    """A file or folder name for an environment: ``gym:ALE/Pong-v5`` -> ``gym_ALE_Pong-v5``.

    Study names (``mountaincar``) are unchanged; anything but letters, digits,
    ``.``, ``_`` and ``-`` (a colon, a slash) becomes ``_``.
    """
    import re

    return re.sub(r"[^A-Za-z0-9._-]+", "_", name)


def file_sha256(path: str | Path) -> str:
    """The SHA-256 of a file's bytes (read in 1 MiB blocks): the manifest's checksums and the key of every cached task that reads a user's file."""
    digest = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()
