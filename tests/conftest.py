"""Shared fixtures: one Prefect test harness per session, in a temporary PREFECT_HOME."""

from __future__ import annotations

import os
import tempfile

# Before Prefect is imported anywhere: never touch the user's Prefect state, no telemetry.
_HOME = tempfile.mkdtemp(prefix="ccil-prefect-home-")
os.environ["PREFECT_HOME"] = _HOME
os.environ["PREFECT_SERVER_ANALYTICS_ENABLED"] = "false"
os.environ["DO_NOT_TRACK"] = "1"

# Prefect's logging is set up now, on the session's stderr: set up inside a capsys test, its
# console handler would keep that test's stream and fail once the stream is closed.
import prefect.main  # noqa: E402,F401
import pytest  # noqa: E402


@pytest.fixture(scope="session")
def prefect_harness():
    """A throwaway Prefect API for flow tests (the first start migrates a database: be patient)."""
    from prefect.testing.utilities import prefect_test_harness

    with prefect_test_harness(server_startup_timeout=180):
        yield


@pytest.fixture(scope="module")
def one_torch_thread():
    """One intra-op thread: deterministic, and fast on a busy 2-core machine (threads contend badly).

    Modules that train networks use it: ``pytestmark = pytest.mark.usefixtures("one_torch_thread")``.
    """
    import torch

    before = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(before)


def pytest_collection_modifyitems(items):
    """Every test that runs flows on the Prefect test server is ``slow`` (the server's start alone takes
    seconds): ``make test-fast`` leaves them out, ``make test`` and ``make test-slow`` run them."""
    for item in items:
        if "prefect_harness" in item.fixturenames:
            item.add_marker(pytest.mark.slow)
