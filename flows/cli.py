"""The ``ccil`` command line: one subcommand per study, each starting its Prefect flow.

Bad input is caught before any flow starts and reported in one line (exit 2).
"""

from __future__ import annotations

import argparse
import importlib
import math
import os
import sys
from pathlib import Path

from flows.runners import RUNNERS

# Subcommand modules: each defines register(subparsers) and sets a handler.
COMMAND_MODULES = ["flows.commands", "flows.intervention_commands"]
OPTIONAL_COMMAND_MODULES = ["flows.mdp_commands", "flows.mi_commands", "flows.serve_commands", "flows.compare_commands"]


class UsageError(ValueError):
    """Bad input from the user: reported in one line, exit status 2."""


def positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {text!r}") from None
    if value <= 0:
        raise argparse.ArgumentTypeError(f"must be positive, got {value}")
    return value


def positive_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a positive number, got {text!r}") from None
    if not (value > 0 and math.isfinite(value)):
        raise argparse.ArgumentTypeError(f"must be positive and finite, got {text}")
    return value


def positive_int_list(text: str) -> list[int]:
    try:
        values = [int(part) for part in text.split(",") if part.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected comma-separated positive integers, got {text!r}") from None
    if not values or any(v <= 0 for v in values):
        raise argparse.ArgumentTypeError(f"sizes must be positive integers, got {text!r}")
    return values


class _Parser(argparse.ArgumentParser):
    def error(self, message: str):  # one line, exit 2, no usage dump
        raise UsageError(message)


def _option(*flags: str, **kwargs) -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(add_help=False)
    parser.add_argument(*flags, **kwargs)
    return parser


# The options several subcommands share, each declared once: subcommands take them as argparse parents.
OUT = _option("--out", default=None, help="results root (default $CCIL_RESULTS or ./results)")
EXPERTS = _option("--experts", default=None, help="experts folder (default: experts/ of this checkout)")
TASK_RUNNER = _option("--task-runner", default="threads", help=f"one of: {RUNNERS}")
START = _option("--start", choices=["standard", "wide"], default="standard", help="start-state distribution")
DEMONSTRATOR = _option(
    "--demonstrator", choices=["greedy", "sampled"], default=None,
    help="the expert's actions while recorded: greedy, or sampled from its Gaussian policy (default: hopper sampled, else greedy)",
)
CHECKPOINTS = _option("--checkpoints", default=None, help="checkpoint folder (default: checkpoints/ENV)")
STUDY = [OUT, EXPERTS, TASK_RUNNER]  # every command that runs a study flow


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="ccil", description="Causal confusion in imitation learning: studies as Prefect flows.")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    for name in COMMAND_MODULES:
        importlib.import_module(name).register(sub)
    for name in OPTIONAL_COMMAND_MODULES:
        try:
            module = importlib.import_module(name)
        except ModuleNotFoundError as exc:
            if exc.name != name:
                raise
            continue
        module.register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    # The machine may have no network: Prefect's telemetry would log an error at every start.
    os.environ.setdefault("PREFECT_SERVER_ANALYTICS_ENABLED", "false")
    os.environ.setdefault("DO_NOT_TRACK", "1")
    # The embedded API starts in ~10 s on an idle laptop, far slower on a loaded one (default: 20 s).
    os.environ.setdefault("PREFECT_SERVER_EPHEMERAL_STARTUP_TIMEOUT_SECONDS", "180")
    from causalcore.data.experts import ExpertError
    from causalcore.data.tables import ResultsError

    try:
        args = build_parser().parse_args(argv)
        return int(args.handler(args) or 0)
    except (UsageError, ExpertError, ResultsError, ValueError, FileNotFoundError) as exc:
        message = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        print(f"ccil: error: {message}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("ccil: interrupted; rerun the same command to resume from the cache", file=sys.stderr)
        return 130


def check_results_root(root: Path, must_exist: bool = False, writable: bool = True) -> Path:
    """Refuse a results root that is a file, cannot be written (``writable``) or holds unreadable Parquet files."""
    from causalcore.data.demonstrations import read_parquet_metadata

    if root.exists() and not root.is_dir():
        raise UsageError(f"results root {root} is a file, not a directory; pass --out DIR (created if missing)")
    if must_exist and not root.is_dir():
        raise UsageError(f"results root {root} does not exist; run a study first or pass --out DIR")
    if writable:
        check_writable(root)
    if root.is_dir():
        for path in root.rglob("*.parquet"):
            read_parquet_metadata(path)
    return root


def check_writable(root: Path) -> None:
    """A probe file in ``root``, or in the folder that will hold it, written and removed: permissions,
    read-only file systems and a file standing in the path all show up before any flow starts."""
    import tempfile

    base = root
    while not base.exists():
        base = base.parent
    if not base.is_dir():
        raise UsageError(f"results root {root}: {base} is a file, not a directory; pass --out DIR")
    try:
        with tempfile.TemporaryFile(dir=base):
            pass
    except OSError as exc:
        raise UsageError(f"results root {root} is not writable ({exc.strerror or exc} in {base}); pass --out a directory you can write") from None


if __name__ == "__main__":
    raise SystemExit(main())
