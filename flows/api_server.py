"""The Prefect API a ``ccil`` command's flows talk to, and children that never outlive ``ccil``.

With ``PREFECT_API_URL`` set, that server. Without it, instead of Prefect's own ephemeral
server (a child that a SIGKILLed ``ccil`` leaves running, and whose shutdown logs tracebacks
onto ``ccil``'s stderr when it is stopped while still recording the last events), ``ccil``
starts the same embedded API itself:

- bound to this process's life: the kernel sends it SIGTERM when ``ccil`` dies, however it dies
  (``prctl(PR_SET_PDEATHSIG)``);
- stopped in order: this process's events and logs are flushed to it first, then it is stopped
  and waited for;
- its own output goes to a log file, kept only if it fails to start.
"""

from __future__ import annotations

import contextlib
import os
import signal
import socket
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterator
from pathlib import Path

PR_SET_PDEATHSIG = 1  # linux/prctl.h


def die_with_parent(sig: int = signal.SIGTERM) -> None:
    """In a child between fork and exec: have the kernel send ``sig`` when the parent dies (Linux; elsewhere a no-op)."""
    if sys.platform.startswith("linux"):
        import ctypes

        ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, int(sig), 0, 0, 0)


def stop_child(process: subprocess.Popen, timeout: float = 15) -> None:
    """SIGTERM, wait; SIGKILL if it has not stopped in ``timeout`` seconds."""
    if process.poll() is None:
        process.terminate()
        try:
            process.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            process.kill()
            process.wait()


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def start_embedded_api(log: Path, timeout: float) -> tuple[subprocess.Popen, str]:
    """The embedded API (no UI) on a free loopback port, as Prefect starts its ephemeral one; (process, API URL)."""
    import httpx
    import prefect
    from prefect.settings import get_current_settings

    env = {
        **os.environ,
        **get_current_settings().to_environment_variables(exclude_unset=True),
        "PREFECT_UI_ENABLED": "0",
        "PREFECT__SERVER_EPHEMERAL": "1",
        "PREFECT__SERVER_FINAL": "1",
    }
    deadline = time.monotonic() + timeout
    with open(log, "ab") as stream:
        while True:  # a port taken between choosing and binding: uvicorn exits with 3, try another
            port = _free_port()
            process = subprocess.Popen(
                [sys.executable, "-m", "uvicorn", "--app-dir", str(Path(prefect.__file__).parent.parent), "--factory",
                 "prefect.server.api.server:create_app", "--host", "127.0.0.1", "--port", str(port),
                 "--log-level", "error", "--lifespan", "on"],
                env=env, stdin=subprocess.DEVNULL, stdout=stream, stderr=subprocess.STDOUT, preexec_fn=die_with_parent,
            )
            url = f"http://127.0.0.1:{port}/api"
            while process.poll() is None and time.monotonic() < deadline:
                try:
                    if httpx.get(url + "/health", timeout=5).status_code == 200:
                        return process, url
                except httpx.HTTPError:
                    pass
                time.sleep(0.2)
            if process.poll() != 3 or time.monotonic() >= deadline:
                stop_child(process)
                raise RuntimeError(f"the embedded Prefect API did not start in {timeout:.0f} s (exit {process.returncode}; on a loaded machine or "
                                   f"at a low priority, set PREFECT_SERVER_EPHEMERAL_STARTUP_TIMEOUT_SECONDS higher); its log: {log}")


def flush_to_api(timeout: float = 30) -> None:
    """Send this process's queued events and logs to the API, while it still listens."""
    from prefect.events.worker import EventsWorker
    from prefect.logging.handlers import APILogWorker

    for worker in (EventsWorker, APILogWorker):
        worker.drain_all(timeout=timeout)


@contextlib.contextmanager
def prefect_api() -> Iterator[str]:
    """The API URL for this command's flows: ``PREFECT_API_URL``, else an embedded API for as long as the block runs."""
    from prefect.settings import (
        PREFECT_API_URL,
        PREFECT_UI_URL,
        get_current_settings,
        temporary_settings,
    )

    settings = get_current_settings()
    if settings.api.url:
        yield settings.api.url
        return
    home = Path(settings.home)
    home.mkdir(parents=True, exist_ok=True)
    fd, log = tempfile.mkstemp(prefix="ccil-embedded-api-", suffix=".log", dir=home)
    os.close(fd)
    process, url = start_embedded_api(Path(log), timeout=settings.server.ephemeral.startup_timeout_seconds)
    try:
        # No "View at" links: this API serves no UI, and it stops with the command.
        with temporary_settings(updates={PREFECT_API_URL: url, PREFECT_UI_URL: ""}):
            try:
                yield url
            finally:
                flush_to_api()
    finally:
        stop_child(process)
        Path(log).unlink(missing_ok=True)
