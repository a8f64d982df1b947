"""Which causalcore modules each task file's cache keys cover (``tasks.cache.covered_modules``).

A task's key holds a digest of every library module its file reaches through its imports: an
edit to any of them recomputes every stored run of the file's tasks. Run from the repository root:
``.venv/bin/python bench/cache_scope.py [--full]`` prints, per ``tasks/*.py`` file, how many modules
it covers and which of the study's registry, defaults, comparison and plots are among them
(``--full``: every module).
"""

from __future__ import annotations

import sys
from pathlib import Path

from tasks.cache import covered_modules

# Modules whose edits should not reach a training task's key (none of them computes a network).
WATCHED = ("causalcore.studies.methods", "causalcore.studies.defaults", "causalcore.studies.comparison", "causalcore.plots")


def watched(modules: frozenset[str]) -> list[str]:
    """The modules of ``modules`` that are, or sit under, one of ``WATCHED``."""
    return sorted(m for m in modules if any(m == w or m.startswith(w + ".") for w in WATCHED))


def main(full: bool) -> None:
    for path in sorted(Path("tasks").glob("*.py")):
        modules = covered_modules(str(path))
        print(f"{path}: {len(modules)} modules; watched: {', '.join(watched(modules)) or '-'}")
        if full:
            print("    " + " ".join(sorted(m.removeprefix("causalcore.") for m in modules)))


if __name__ == "__main__":
    main("--full" in sys.argv[1:])
