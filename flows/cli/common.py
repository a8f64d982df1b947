"""What every ``ccil`` subcommand shares: the parser class, argument types, the common options
(each declared once, taken as argparse parents) and the checks of the results root.

Handler modules import this module only, never each other.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

from causalcore.studies.defaults import per_env_default
from flows.runners import RUNNERS


class UsageError(ValueError):
    """Bad input from the user: reported in one line, exit status 2."""


class Parser(argparse.ArgumentParser):
    def error(self, message: str):  # one line, exit 2, no usage dump
        raise UsageError(message)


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


def option(*flags: str, **kwargs) -> argparse.ArgumentParser:
    """One option as a parent parser, so that subcommands share its single declaration."""
    parser = argparse.ArgumentParser(add_help=False)
    parser.add_argument(*flags, **kwargs)
    return parser


STUDY_ENVS = ("mountaincar", "hopper", "hopper-fs1", "hopper-fs4", "pong", "enduro", "upndown")
ENV_HELP = f"{', '.join(STUDY_ENVS)} or gym:ENV_ID"

OUT = option("--out", default=None, help="results root (default $CCIL_RESULTS or ./results)")
EXPERTS = option("--experts", default=None, help="experts folder (default: experts/ of this checkout)")
TASK_RUNNER = option("--task-runner", default="threads", help=f"one of: {RUNNERS}")
START = option("--start", choices=["standard", "wide"], default="standard", help="start-state distribution")
DEMONSTRATOR = option(
    "--demonstrator", choices=["greedy", "sampled"], default=None,
    help="the expert's actions while recorded: greedy, or sampled from its Gaussian policy "
         f"(default: {per_env_default(lambda d: d.demonstrator)})",
)
CHECKPOINTS = option("--checkpoints", default=None, help="checkpoint folder (default: checkpoints/ENV)")
STUDY_ENV = option("--env", default="mountaincar", help=ENV_HELP)  # the studies' environment
EXPERT_ENV = option("--env", required=True)  # the expert commands name theirs
STUDY = [OUT, EXPERTS, TASK_RUNNER]  # every command that runs a study flow
# A user's recorded demonstrations (causalcore.data.recorded) and the variables over their observation.
DEMOS = option("--demos", default=None, metavar="FILE.parquet",
               help="recorded demonstrations (episode, step, obs, action; README: Your own demonstrations), replayed in --env gym:ID")
VARIABLES = option("--variables", default=None, metavar="SPEC",
                   help='with --demos: names and groups of observation dimensions, e.g. "pos=0,vel=1,light=2" or "joints=0-2,light=3" '
                        "(one graph bit per variable; default: one per dimension)")


def check_recorded_flags(args, demos_only: tuple[str, ...]) -> None:
    """Flags that mean something with --demos only, or nothing with it, refused in one line."""
    if args.demos is None:
        given = [f"--{name.replace('_', '-')}" for name in demos_only if getattr(args, name, None) is not None]
        if given:
            raise UsageError(f"{', '.join(given)}: for recorded demonstrations only; add --demos FILE.parquet")
        return
    if getattr(args, "demonstrator", None) is not None or getattr(args, "start", "standard") != "standard":
        raise UsageError("--demonstrator and --start describe the built-in expert's demonstrations, not a recording given by --demos")
    if getattr(args, "imitator_view", None) is not None:
        raise UsageError("--imitator-view chooses the frames of an Atari game's built-in demonstrations, not of a recording given by --demos")
    if getattr(args, "reuse_rows", False):
        raise UsageError("--reuse-rows resumes a sweep of the built-in expert's demonstrations; a recording given by --demos resumes from its cache")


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


def results_root_of(args, must_exist: bool = False, writable: bool = True) -> Path:
    """The checked results root that ``--out`` names (else $CCIL_RESULTS, else ./results)."""
    from causalcore.data.paths import results_root

    return check_results_root(results_root(args.out), must_exist=must_exist, writable=writable)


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
