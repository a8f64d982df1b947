"""The CLI's structure, read from the source: one package whose handler modules share one common module,
never import each other, and print only through flows.report."""

import ast
from pathlib import Path

import flows.cli

PACKAGE = Path(flows.cli.__file__).parent
HANDLERS = sorted(p for p in PACKAGE.glob("*.py") if p.name not in ("__init__.py", "__main__.py", "common.py"))


def cli_imports(path: Path) -> set[str]:
    """The flows.cli modules a file imports, anywhere in it (function-level imports included)."""
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            found.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module:
            found.add(node.module)
            found.update(f"{node.module}.{a.name}" for a in node.names)
    return {n for n in found if n.startswith("flows.cli")}


def test_the_handler_modules_import_only_the_common_module():
    assert len(HANDLERS) >= 8, [p.name for p in HANDLERS]
    for path in HANDLERS:
        others = {n for n in cli_imports(path) if not n.startswith("flows.cli.common")}
        assert not others, f"{path.name} imports {sorted(others)}"
    assert cli_imports(PACKAGE / "common.py") == set()


def test_only_the_cli_package_imports_the_cli():
    # Flows, reports and the results document sit below the CLI: none of them imports it back.
    flows_dir = PACKAGE.parent
    for path in flows_dir.glob("*.py"):
        assert not cli_imports(path), f"{path.name} imports {sorted(cli_imports(path))}"


def test_the_cli_prints_only_through_the_report_module():
    for path in sorted(PACKAGE.glob("*.py")):
        calls = [n.lineno for n in ast.walk(ast.parse(path.read_text()))
                 if isinstance(n, ast.Call) and isinstance(n.func, ast.Name) and n.func.id == "print"]
        assert not calls, f"{path.name} calls print() on lines {calls}"


def test_the_shared_options_are_declared_once():
    # "--out" and the other shared options: only common.py declares them; handlers take them as parents.
    for flag in ("--out", "--experts", "--task-runner", "--start", "--demonstrator", "--checkpoints"):
        declaring = [p.name for p in sorted(PACKAGE.glob("*.py")) if f'"{flag}"' in p.read_text()]
        assert declaring == ["common.py"], f"{flag} declared in {declaring}"


def _help_of(parser, command: str, flag: str) -> str:
    sub = next(a for a in parser._actions if a.dest == "command").choices[command]
    return next(a.help for a in sub._actions if flag in a.option_strings)


def test_per_environment_defaults_in_the_help_follow_the_defaults(monkeypatch):
    from dataclasses import replace

    from causalcore.studies import defaults
    from flows.cli import build_parser

    hopper, generic = defaults.env_defaults("hopper"), defaults.GENERIC
    parser = build_parser()
    # Hopper's protocols share its GAIL budget: named together, the value once.
    assert f"hopper/hopper-fs4/hopper-fs1 {hopper.gail_steps}, else {generic.gail_steps}" in _help_of(parser, "intervene", "--gail-steps")
    assert f"else {generic.discovery.likelihood_weight:g})" in _help_of(parser, "intervene", "--likelihood-weight")
    sampling = "/".join(n for n in ("hopper", "hopper-fs4", "hopper-fs1") if defaults.env_defaults(n).demonstrator != generic.demonstrator)
    assert f"{sampling} sampled, else {generic.demonstrator}" in _help_of(parser, "diagnose", "--demonstrator")
    # A changed default changes the help: nothing is spelled by hand.
    changed = {**defaults.DEFAULTS, "mountaincar": replace(defaults.DEFAULTS["mountaincar"], gail_steps=12_345, diagnosis_seeds=3)}
    monkeypatch.setattr(defaults, "DEFAULTS", changed)
    parser = build_parser()
    assert "mountaincar 12345" in _help_of(parser, "intervene", "--gail-steps")
    assert "mountaincar 3" in _help_of(parser, "diagnose", "--seeds")
