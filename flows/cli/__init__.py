"""The ``ccil`` command line: one subcommand per study, each starting its Prefect flow.

``common`` declares what subcommands share (parser, argument types, options such as
``--out``, the results-root checks); each handler module registers one command group
and imports ``common`` only, never another handler. Everything printed goes through
``flows.report``. Bad input is caught before any flow starts and reported in one line (exit 2).
"""

from __future__ import annotations

import argparse
import os

from flows.cli import compare, expert, intervene, mdp, mi, reliance, results, serve, study
from flows.cli.common import Parser, UsageError

__all__ = ["UsageError", "build_parser", "main"]

# In the order `ccil --help` lists them.
COMMAND_GROUPS = (study, expert, results, intervene, mdp, mi, reliance, serve, compare)


def build_parser() -> argparse.ArgumentParser:
    parser = Parser(prog="ccil", description="Causal confusion in imitation learning: studies as Prefect flows.")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=Parser)
    for group in COMMAND_GROUPS:
        group.register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    # The machine may have no network: Prefect's telemetry would log an error at every start.
    os.environ.setdefault("PREFECT_SERVER_ANALYTICS_ENABLED", "false")
    os.environ.setdefault("DO_NOT_TRACK", "1")
    # The embedded API starts in ~10 s on an idle laptop, far slower on a loaded one (default: 20 s).
    os.environ.setdefault("PREFECT_SERVER_EPHEMERAL_STARTUP_TIMEOUT_SECONDS", "180")
    from causalcore.data.experts import ExpertError
    from causalcore.data.tables import ResultsError
    from flows.report import print_error

    try:
        args = build_parser().parse_args(argv)
        return int(args.handler(args) or 0)
    except (UsageError, ExpertError, ResultsError, ValueError, FileNotFoundError) as exc:
        print_error(f"error: {str(exc).splitlines()[0] if str(exc) else type(exc).__name__}")
        return 2
    except KeyboardInterrupt:
        print_error("interrupted; rerun the same command to resume from the cache")
        return 130
