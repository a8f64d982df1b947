"""Fixtures of the flow and CLI tests."""

import time
from dataclasses import replace

import pytest


@pytest.fixture
def tiny_pong_study(monkeypatch):
    """Pong's study defaults on a tiny budget (BC, pools, searches, graph policy), with ``overrides`` on top."""
    from causalcore.imitation.bc import BCConfig
    from causalcore.studies import defaults

    def install(**overrides) -> None:
        tiny = dict(
            bc=BCConfig(steps=2, batch_size=16), n_demos=60, vae_frames=80,
            budget=defaults.StudyBudget(episodes=1, query_counts=(2,), mix_episodes=1, max_steps=30), graph_bc=dict(steps=3, hidden=16),
        )  # fmt: skip
        monkeypatch.setitem(defaults.DEFAULTS, "pong", replace(defaults.ATARI, **{**tiny, **overrides}))

    return install


@pytest.fixture
def one_line_error(capsys):
    """Run the CLI on ``argv`` and check the bad-input contract: exit 2, one line on stderr naming ``match``, no traceback."""
    from flows.cli import main

    def check(argv: list[str], match: str) -> str:
        code = main(argv)
        err = capsys.readouterr().err.strip()
        assert code == 2, err
        assert len(err.splitlines()) == 1 and "Traceback" not in err, err
        assert match in err, err
        return err

    return check


@pytest.fixture
def wait_for_health():
    """Wait until a started Prefect server answers ``API_URL/health``; fail with its log if it exits or stays silent."""

    def wait(api_url: str, server, log, timeout: float = 240) -> None:
        import httpx

        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if server.poll() is not None:
                pytest.fail(f"prefect server exited with {server.returncode}:\n{log.read_text()[-3000:]}")
            try:
                if httpx.get(api_url + "/health", timeout=5).status_code == 200:
                    return
            except httpx.HTTPError:
                pass
            time.sleep(1)
        pytest.fail(f"prefect server did not answer {api_url}/health in {timeout} s:\n{log.read_text()[-3000:]}")

    return wait
