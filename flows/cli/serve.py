"""Subcommands ``ccil server`` and ``ccil serve``: a local Prefect server, and the deployments served.

``ccil server`` starts ``prefect server start`` on 127.0.0.1 without
telemetry. ``ccil serve`` reads ``deployments/prefect.yaml`` (parameters and
schedules, no logic), fills in the results root and the experts folder, and
serves every deployment from this process with ``prefect.serve``: scheduled
sweeps start on time, and runs triggered from the UI or the API execute here.
Schedules need that server: against the ephemeral API (no PREFECT_API_URL)
nothing would ever run them, so ``ccil serve`` refuses in one line.
"""

from __future__ import annotations

import argparse
import importlib
import inspect
import os
import subprocess
import sys
from pathlib import Path

from causalcore.data.paths import PROJECT_ROOT
from flows.cli.common import EXPERTS, OUT, UsageError, results_root_of
from flows.report import print_server_banner, print_serving, warn

PREFECT_YAML = PROJECT_ROOT / "deployments" / "prefect.yaml"
DEFAULT_PORT = 4200
START_SERVER = f"start one with `ccil server` (prefect server start --host 127.0.0.1 --port {DEFAULT_PORT})"
EXPORT_URL = f"export PREFECT_API_URL=http://127.0.0.1:{DEFAULT_PORT}/api"


def register(sub: argparse._SubParsersAction) -> None:
    server = sub.add_parser("server", help="start a Prefect server and its UI on 127.0.0.1 (what schedules need)")
    server.add_argument("--host", default="127.0.0.1", help="address to bind (default: loopback only)")
    server.add_argument("--port", type=int, default=DEFAULT_PORT)
    server.set_defaults(handler=run_server)

    serve = sub.add_parser("serve", parents=[OUT, EXPERTS], help="serve the study deployments and their schedules (needs `ccil server`)")
    serve.add_argument("--file", default=str(PREFECT_YAML), help="deployments file (default: deployments/prefect.yaml)")
    serve.add_argument("--only", action="append", default=None, metavar="NAME", help="serve only this deployment (repeatable)")
    serve.add_argument("--cron", default=None, help="replace every sweep's schedule by this cron expression (UTC)")
    serve.add_argument("--paused", action="store_true", help="register the schedules paused (trigger runs by hand)")
    serve.add_argument("--limit", type=int, default=None, help="most flow runs executing at once (default: no limit)")
    serve.set_defaults(handler=run_serve)


def run_server(args) -> int:
    """``prefect server start`` in the foreground, loopback-bound, without telemetry."""
    env = {**os.environ, "PREFECT_SERVER_ANALYTICS_ENABLED": "false", "DO_NOT_TRACK": "1"}
    # The UI's pages call the API at PREFECT_UI_API_URL, which Prefect derives from its own settings
    # (port 4200), not from --port: without it a UI on another port cannot reach its API.
    env.setdefault("PREFECT_UI_API_URL", f"http://{args.host}:{args.port}/api")
    print_server_banner(args.host, args.port)
    command = [sys.executable, "-m", "prefect", "server", "start", "--host", args.host, "--port", str(args.port)]
    return run_in_foreground(command, env)


def run_in_foreground(command: list[str], env: dict) -> int:
    """Run a server as a child that stops with this process: SIGTERM, SIGINT and SIGHUP are passed on
    and waited for, and the kernel sends it SIGTERM should this process die without a word (SIGKILL)."""
    import signal

    from flows.api_server import die_with_parent

    child = subprocess.Popen(command, env=env, preexec_fn=die_with_parent)
    forwarded = []

    def forward(sig, frame):
        forwarded.append(sig)
        if child.poll() is None:
            child.send_signal(signal.SIGTERM if sig == signal.SIGHUP else sig)

    previous = {sig: signal.signal(sig, forward) for sig in (signal.SIGTERM, signal.SIGINT, signal.SIGHUP)}
    try:
        while True:
            try:
                code = child.wait()
                break
            except KeyboardInterrupt:  # a second Ctrl-C while the child shuts down: keep waiting
                continue
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
    return 0 if forwarded else code


def run_serve(args) -> int:
    from prefect import serve

    from causalcore.data.paths import experts_dir

    if args.limit is not None and args.limit <= 0:
        raise UsageError(f"--limit must be positive, got {args.limit}")
    if args.cron is not None:
        from prefect.schedules import validate_cron_string

        try:
            validate_cron_string(args.cron)
        except ValueError:
            raise UsageError(f"--cron {args.cron!r} is not a cron expression (e.g. \"0 2 * * *\": 02:00 every day)") from None
    out = results_root_of(args)
    url = require_api_server()
    deployments = load_deployments(
        Path(args.file), only=args.only, out=str(out), experts=str(experts_dir(args.experts)),
        cron=args.cron, paused=args.paused,
    )
    print_serving(deployments, url)
    serve(*deployments, limit=args.limit)
    return 0


def require_api_server() -> str:
    """The URL of a Prefect server that answers, or a one-line error saying how to start one."""
    import httpx
    from prefect.settings import get_current_settings

    url = get_current_settings().api.url
    if not url:
        raise UsageError(
            "deployments and schedules need a Prefect server, but PREFECT_API_URL is not set "
            f"(the ephemeral API lives only as long as one flow run): {START_SERVER}, then `{EXPORT_URL}`"
        )
    try:
        response = httpx.get(url.rstrip("/") + "/health", timeout=10)
        response.raise_for_status()
    except httpx.HTTPError as exc:
        raise UsageError(f"no Prefect server answers at {url} ({type(exc).__name__}): {START_SERVER}, then `{EXPORT_URL}`") from None
    return url


def read_deployments_file(path: Path) -> list[dict]:
    """The ``deployments:`` entries of a prefect.yaml, checked for what serving needs."""
    import yaml

    if not path.is_file():
        raise UsageError(f"{path}: no such deployments file")
    try:
        document = yaml.safe_load(path.read_text()) or {}
    except yaml.YAMLError as exc:
        raise UsageError(f"{path}: not valid YAML ({str(exc).splitlines()[0]})") from None
    entries = document.get("deployments") if isinstance(document, dict) else None
    if not isinstance(entries, list) or not entries:
        raise UsageError(f"{path}: expected a non-empty `deployments:` list")
    for entry in entries:
        if not isinstance(entry, dict) or not entry.get("name") or ":" not in str(entry.get("entrypoint", "")):
            raise UsageError(f"{path}: every deployment needs a name and an entrypoint FILE.py:FLOW, got {entry!r}")
    return entries


def load_deployments(
    path: Path,
    *,
    only: list[str] | None = None,
    out: str | None = None,
    experts: str | None = None,
    cron: str | None = None,
    paused: bool = False,
) -> list:
    """Runner deployments of the flows a prefect.yaml names, with the results root filled in."""
    from prefect import Flow
    from prefect.schedules import Cron

    entries = read_deployments_file(path)
    names = [e["name"] for e in entries]
    unknown = sorted(set(only or ()) - set(names))
    if unknown:
        raise UsageError(f"no deployment named {', '.join(unknown)} in {path}; known: {', '.join(names)}")
    deployments = []
    for entry in entries:
        if only and entry["name"] not in only:
            continue
        file, _, function = entry["entrypoint"].partition(":")
        if not (PROJECT_ROOT / file).is_file():
            # A study flow that this version does not have yet (its deployment is declared ahead).
            warn(f"skipping deployment {entry['name']}: {file} does not exist")
            continue
        # Imported as a module (flows.diagnosis), so runs and Dask workers pickle it by reference.
        flow = getattr(importlib.import_module(file.removesuffix(".py").replace("/", ".")), function, None)
        if not isinstance(flow, Flow):
            raise UsageError(f"{path}: deployment {entry['name']}: {entry['entrypoint']} is not a Prefect flow")
        accepted = inspect.signature(flow.fn).parameters
        parameters = dict(entry.get("parameters") or {})
        for name, value in (("out", out), ("experts", experts)):
            if value is not None and name in accepted:
                parameters.setdefault(name, value)
        unexpected = sorted(set(parameters) - set(accepted))
        if unexpected:
            raise UsageError(f"{path}: deployment {entry['name']} sets parameters {unexpected} that {flow.name} does not take")
        schedules = []
        for schedule in entry.get("schedules") or []:
            if "cron" not in schedule:
                raise UsageError(f"{path}: deployment {entry['name']}: only cron schedules are supported here, got {schedule!r}")
            schedules.append(Cron(cron or schedule["cron"], timezone=schedule.get("timezone"), active=schedule.get("active", True)))
        deployments.append(
            flow.to_deployment(
                name=entry["name"],
                description=entry.get("description"),
                tags=entry.get("tags"),
                parameters=parameters,
                schedules=schedules or None,
                paused=paused or None,
            )
        )
    if not deployments:
        raise UsageError(f"{path}: nothing to serve")
    return deployments
