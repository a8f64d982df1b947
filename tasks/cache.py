"""How study tasks cache: across runs, keyed by their inputs and source, stored under the results root.

Inputs are configs and paths (never tensors or live environments), so a key
is stable from run to run; the stored results live in ``ROOT/.prefect/`` so
the cache travels with the tables it describes.
"""

from __future__ import annotations

import ast
import functools
import hashlib
import importlib.util
from dataclasses import dataclass
from pathlib import Path

from prefect import Task
from prefect.cache_policies import INPUTS, TASK_SOURCE, CachePolicy
from prefect.filesystems import LocalFileSystem

import causalcore

# The library's source as this process first saw it: a sweep's keys never mix two versions of it.
LIBRARY = Path(causalcore.__file__).parent
SNAPSHOT: dict[str, bytes] = {
    ".".join(["causalcore", *path.relative_to(LIBRARY).with_suffix("").parts]).removesuffix(".__init__"): path.read_bytes()
    for path in sorted(LIBRARY.rglob("*.py"))
}
PACKAGES = {".".join(["causalcore", *path.parent.relative_to(LIBRARY).parts]) for path in LIBRARY.rglob("__init__.py")}


def _imported_modules(source: bytes, package: str = "") -> set[str]:
    """The causalcore modules a source imports anywhere (function-level imports included), by name.

    ``package`` resolves relative imports (``from .graphs import ...`` inside ``causalcore.search``).
    Importing ``causalcore.search.graphs`` runs the ``__init__`` of ``causalcore`` and of
    ``causalcore.search`` too: those count as well.
    """
    found = set()
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            found.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            module = node.module or ""
            if node.level:
                parts = package.split(".")[: len(package.split(".")) - node.level + 1]
                module = ".".join(parts + ([module] if module else []))
            found.add(module)
            found.update(f"{module}.{alias.name}" for alias in node.names)  # `from causalcore.search import graphs`
    found |= {".".join(name.split(".")[:i]) for name in found for i in range(1, name.count(".") + 1)}
    return found & SNAPSHOT.keys()


def _package_of(name: str) -> str:
    return name if name in PACKAGES else name.rpartition(".")[0]


@functools.cache
def library_digest(path: str) -> str:
    """Digest of the causalcore modules that the file at ``path`` reaches through its imports.

    Editing one library module recomputes the tasks that depend on it, not every cached task.
    """
    seen: set[str] = {"causalcore"}  # the package's __init__ runs with any of its modules
    todo = list(_imported_modules(Path(path).read_bytes()))
    while todo:
        name = todo.pop()
        if name not in seen:
            seen.add(name)
            todo.extend(_imported_modules(SNAPSHOT[name], _package_of(name)))
    digest = hashlib.sha256()
    for name in sorted(seen):
        digest.update(name.encode() + SNAPSHOT[name])
    return digest.hexdigest()


@dataclass
class LibrarySource(CachePolicy):
    """Invalidates the cache when the causalcore code a task reaches changes (TASK_SOURCE sees only the task's own lines).

    Library files are read once per process (``SNAPSHOT``): a running sweep never sees a half-edited library.
    """

    def compute_key(self, task_ctx, inputs, flow_parameters, **kwargs) -> str:
        # By module name, not the function's code object: on a Dask worker the task arrives
        # unpickled and its code names no file, but its module imports there as here.
        return library_digest(importlib.util.find_spec(task_ctx.task.fn.__module__).origin)


CACHE_POLICY = INPUTS + TASK_SOURCE + LibrarySource()
CACHED = dict(cache_policy=CACHE_POLICY, persist_result=True, cache_result_in_memory=False)


def storage(root: str | Path) -> LocalFileSystem:
    """The result storage of a results root, saved as a block (Prefect needs a server-side reference)."""
    basepath = str(Path(root).resolve() / ".prefect")
    block = LocalFileSystem(basepath=basepath)
    block.save(f"ccil-results-{short_hash(basepath)}", overwrite=True)
    return block


def under(root: str | Path, *tasks: Task) -> list[Task]:
    """The tasks with their results stored under ``root``."""
    store = storage(root)
    return [t.with_options(result_storage=store) for t in tasks]


def short_hash(*parts) -> str:
    import hashlib
    import json

    blob = json.dumps(parts, sort_keys=True, default=str).encode()
    return hashlib.sha256(blob).hexdigest()[:10]
