"""The library's structure: no Prefect, and subpackages whose imports flow one way."""

import ast
from pathlib import Path

import causalcore

LIBRARY = Path(causalcore.__file__).parent
# Each subpackage imports only from itself and those listed before it (DESIGN.md).
ORDER = ("envs", "data", "imitation", "search", "representation", "studies", "plots")


def imported_modules(path: Path) -> set[str]:
    """Every module a library file imports, anywhere in it (function-level imports included), by absolute name."""
    return imports_of(path.read_text(), ".".join(("causalcore", *path.relative_to(LIBRARY).parent.parts)))


def imports_of(source: str, package: str) -> set[str]:
    found = set()
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            found.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                parts = package.split(".")
                base = ".".join(parts[: len(parts) - node.level + 1] + ([node.module] if node.module else []))
            found.add(base)
            found.update(f"{base}.{alias.name}" for alias in node.names)
    return found


def test_causalcore_never_imports_prefect():
    offenders = []
    for path in LIBRARY.rglob("*.py"):
        offenders += [f"{path.name}: {n}" for n in imported_modules(path) if n.split(".")[0] in ("prefect", "prefect_dask", "tasks", "flows")]
    assert not offenders, offenders


def test_every_module_lives_in_a_subpackage_of_the_order():
    loose = [p.name for p in LIBRARY.glob("*.py") if p.name != "__init__.py"]
    assert not loose, f"modules outside the subpackages: {loose}"
    packages = {p.name for p in LIBRARY.iterdir() if (p / "__init__.py").exists()}
    assert packages == set(ORDER), f"subpackages {sorted(packages)} vs the order {ORDER}"


def test_subpackages_import_only_from_earlier_ones():
    rank = {name: i for i, name in enumerate(ORDER)}
    offenders = []
    for path in LIBRARY.rglob("*.py"):
        own = path.relative_to(LIBRARY).parts[0]
        if own not in rank:
            continue
        for name in imported_modules(path):
            parts = name.split(".")
            if parts[0] == "causalcore" and len(parts) > 1 and parts[1] in rank and rank[parts[1]] > rank[own]:
                offenders.append(f"{path.relative_to(LIBRARY)} imports {name}")
    assert not offenders, "\n".join(sorted(offenders))


def test_the_check_sees_function_level_and_relative_imports():
    # The order test is only as good as imports_of: it must see imports inside functions, and relative ones.
    source = "import numpy\n\ndef f():\n    from causalcore.studies import diagnosis\n    from ..plots import figures\n    from . import atari\n"
    found = imports_of(source, "causalcore.envs")
    assert {"numpy", "causalcore.studies.diagnosis", "causalcore.plots.figures", "causalcore.envs.atari"} <= found
