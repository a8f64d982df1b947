"""How study tasks cache: across runs, keyed by their inputs and source, stored under the results root.

Inputs are configs and paths (never tensors or live environments), so a key
is stable from run to run; the stored results live in ``ROOT/.prefect/`` so
the cache travels with the tables it describes. A hit of a task that writes
files also checks that they are still whole on disk (``OutputsOnDisk``), the
model it writes beside its row included (``WRITTEN_BESIDE``): a row put back
alone (``ccil results restore``) never passes for the task's whole output.
"""

from __future__ import annotations

import dataclasses
import dis
import functools
import hashlib
import importlib.util
import types
import uuid
import zipfile
from dataclasses import dataclass, field
from pathlib import Path

import pyarrow.parquet as pq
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

    Read from the compiled bytecode, not ``ast.parse``: the AST constructor of CPython 3.11
    keeps its recursion count per interpreter, so parses on concurrent threads fail at random
    ("AST constructor recursion depth mismatch"); compiling keeps no such shared state.
    ``package`` resolves relative imports (``from .graphs import ...`` inside ``causalcore.search``).
    Importing ``causalcore.search.graphs`` runs the ``__init__`` of ``causalcore`` and of
    ``causalcore.search`` too: those count as well.
    """
    found = set()
    todo = [compile(source, "<imports>", "exec", dont_inherit=True)]
    while todo:
        code = todo.pop()
        todo.extend(const for const in code.co_consts if isinstance(const, types.CodeType))
        module, loaded = None, []
        for instruction in dis.get_instructions(code):
            if instruction.opname == "IMPORT_NAME":  # `import a.b`, `from a.b import c`; level is the const loaded two before
                level = loaded[-2] if len(loaded) >= 2 and isinstance(loaded[-2], int) else 0
                module = instruction.argval
                if level:
                    parts = package.split(".")[: len(package.split(".")) - level + 1]
                    module = ".".join(parts + ([module] if module else []))
                found.add(module)
            elif instruction.opname == "IMPORT_FROM" and module:  # `from causalcore.search import graphs`
                found.add(f"{module}.{instruction.argval}")
            if instruction.opname == "LOAD_CONST":
                loaded.append(instruction.argval)
    found |= {".".join(name.split(".")[:i]) for name in found for i in range(1, name.count(".") + 1)}
    return found & SNAPSHOT.keys()


def _package_of(name: str) -> str:
    return name if name in PACKAGES else name.rpartition(".")[0]


# The library's own import graph, built once, on import: a key only looks it up.
IMPORTS: dict[str, frozenset[str]] = {name: frozenset(_imported_modules(source, _package_of(name))) for name, source in SNAPSHOT.items()}


def covered_modules(path: str) -> frozenset[str]:
    """The causalcore modules that the file at ``path`` reaches through its imports: what its tasks' keys cover."""
    seen: set[str] = {"causalcore"}  # the package's __init__ runs with any of its modules
    todo = list(_imported_modules(Path(path).read_bytes()))
    while todo:
        name = todo.pop()
        if name not in seen:
            seen.add(name)
            todo.extend(IMPORTS[name])
    return frozenset(seen)


@functools.cache
def library_digest(path: str) -> str:
    """Digest of the causalcore modules that the file at ``path`` reaches through its imports (``covered_modules``).

    Editing one library module recomputes the tasks that depend on it, not every cached task.
    """
    digest = hashlib.sha256()
    for name in sorted(covered_modules(path)):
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


def code_key(task: Task) -> str:
    """The code that a task's result comes from, as its cache key covers it (``TASK_SOURCE`` + ``LibrarySource``):
    its own lines and the causalcore modules its module reaches. Written into a task's row, it tells a row put back
    on a new machine (``ccil results restore``) that today's code would compute it again the same way."""
    import inspect

    # The module's own copy of the task, as ``LibrarySource`` looks it up: a task unpickled on a Dask worker
    # has code that names no file, so its lines cannot be read from it.
    own = getattr(importlib.import_module(task.fn.__module__), task.fn.__name__, task)
    return short_hash(inspect.getsource(getattr(own, "fn", own)), library_digest(importlib.util.find_spec(task.fn.__module__).origin))


def readable(path: str | Path) -> bool:
    """True if ``path`` is a whole file: Parquet with its footer, a torch or zip archive whose members check out."""
    path = Path(path)
    if not path.is_file() or path.stat().st_size == 0:
        return False
    try:
        if path.suffix == ".parquet":
            pq.read_metadata(path)
        elif path.suffix in (".pt", ".zip"):  # torch.save writes a zip archive
            with zipfile.ZipFile(path) as archive:
                return archive.testzip() is None
    except (OSError, ValueError, zipfile.BadZipFile):  # pyarrow's ArrowInvalid is a ValueError
        return False
    return True


def canonical(value):
    """A value as the cache keys see it: a config dataclass as its ``to_dict()``, the very dict the tasks
    took before they took the dataclass, so that typed configs keep every stored key; lists, tuples and
    dicts are walked, anything else is left as it is."""
    if dataclasses.is_dataclass(value) and not isinstance(value, type) and hasattr(value, "to_dict"):
        return canonical(value.to_dict())
    if isinstance(value, dict):
        return {k: canonical(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return type(value)(canonical(v) for v in value)
    return value


@dataclass
class ConfigInputs(CachePolicy):
    """Prefect's ``INPUTS`` key of the canonical inputs (``canonical``): a typed config keys as its dict did.

    Not a subclass of ``Inputs``: a compound policy would replace it by a plain ``Inputs``.
    """

    def compute_key(self, task_ctx, inputs, flow_parameters, **kwargs) -> str | None:
        return INPUTS.compute_key(task_ctx, {k: canonical(v) for k, v in (inputs or {}).items()}, flow_parameters, **kwargs)


# The order of the keys that INPUTS + TASK_SOURCE + LibrarySource() hashed (a compound policy moves its
# Inputs last): the same order, the same keys as before the tasks took typed configs.
CACHE_POLICY = TASK_SOURCE + LibrarySource() + ConfigInputs()
CACHED = dict(cache_policy=CACHE_POLICY, persist_result=True, cache_result_in_memory=False)


# Files a task writes beside an output, by task name and suffix (the imitator beside its row:
# ``row_path.with_suffix(".pt")``). Kept here, not in ``cached(...)``: a task's decorator line is
# part of its source, which keys its cache (TASK_SOURCE), and naming them there would recompute every
# stored run of these tasks.
WRITTEN_BESIDE: dict[str, tuple[str, ...]] = {
    "clone-and-score": (".pt",),
    "clone-and-score-recorded": (".pt",),
    "latent-bc": (".pt",),
    "refit-graph-policy": (".pt",),
    "refit-recorded": (".pt",),
}


def written_files(task_name: str, outputs: list[str | Path]) -> list[Path]:
    """The files a task named ``task_name`` writes: its ``outputs`` and those beside them (``WRITTEN_BESIDE``)."""
    paths = [Path(p) for p in outputs]
    return paths + [p.with_suffix(suffix) for p in paths for suffix in WRITTEN_BESIDE.get(task_name, ())]


@dataclass
class OutputsOnDisk(CachePolicy):
    """``policy``, whose hits also stand for the files the task wrote (its inputs named in ``outputs``, and the
    files ``WRITTEN_BESIDE`` them).

    Where a hit's file is gone or unreadable, the key is a fresh token instead: the task runs
    and writes the file again (the record under the first key stays, and serves later runs).
    """

    policy: CachePolicy = field(default_factory=lambda: CACHE_POLICY)
    outputs: tuple[str, ...] = ()

    def compute_key(self, task_ctx, inputs, flow_parameters, **kwargs) -> str | None:
        key = self.policy.compute_key(task_ctx, inputs, flow_parameters, **kwargs)
        written = written_files(task_ctx.task.name, [inputs[name] for name in self.outputs])
        if key is None or all(readable(path) for path in written) or not task_ctx.result_store.exists(key):
            return key  # a first run has no files yet and no record either
        return f"{key}-rebuild-{uuid.uuid4().hex}"


def cached(*outputs: str) -> dict:
    """The options of a cached task that writes the files named by its inputs ``outputs`` (checked on every hit)."""
    return {**CACHED, "cache_policy": OutputsOnDisk(outputs=outputs)}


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

    blob = json.dumps(canonical(parts), sort_keys=True, default=str).encode()
    return hashlib.sha256(blob).hexdigest()[:10]
