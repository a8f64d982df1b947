"""The figures of a study's report show in the Prefect UI, in a real browser.

A real ``ccil server`` on a free loopback port, a tiny ``ccil mdp`` run against it, then headless
Chromium (Debian's chromium and chromium-driver, driven by Selenium) opens the report artifact's
page in the UI and waits until every figure image has loaded (``naturalWidth > 0``). A browser
that is missing fails the test: ``.ci/run`` installs one. ``CCIL_SKIP_BROWSER_TESTS=1`` skips it
on a machine without one, by explicit choice only.
"""

from __future__ import annotations

import os
import shutil
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
CHROMIUM_FLAGS = [
    "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run", "--disable-background-networking",
    "--disable-component-update", "--disable-sync", "--disable-dev-shm-usage", "--window-size=1400,2000",
]


def _browser() -> tuple[str, str]:
    """Chromium and its driver, or a failure saying how to install them (a skip only when asked for)."""
    chromium, driver = shutil.which("chromium"), shutil.which("chromedriver")
    if chromium and driver:
        return chromium, driver
    message = "headless Chromium is needed: apt-get install -y chromium chromium-driver (as .ci/run does)"
    if os.environ.get("CCIL_SKIP_BROWSER_TESTS") == "1":
        pytest.skip(message)
    pytest.fail(message)


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _stop(process: subprocess.Popen) -> None:
    for sig, wait in ((signal.SIGTERM, 20), (signal.SIGKILL, 10)):
        if process.poll() is not None:
            return
        try:
            os.killpg(process.pid, sig)
            process.wait(timeout=wait)
        except (ProcessLookupError, subprocess.TimeoutExpired):
            continue


@pytest.fixture
def prefect_server(tmp_path, wait_for_health):
    """``ccil server`` on a free port with its own PREFECT_HOME: (API URL, UI URL, environment for clients)."""
    port = _free_port()
    env = {k: v for k, v in os.environ.items() if not k.startswith("PREFECT_")}
    env.update(PREFECT_HOME=str(tmp_path / "prefect-home"), PREFECT_SERVER_ANALYTICS_ENABLED="false", DO_NOT_TRACK="1")
    log = tmp_path / "server.log"
    with open(log, "w") as stream:
        server = subprocess.Popen([sys.executable, "-m", "flows.cli", "server", "--port", str(port)], cwd=ROOT, env=env,
                                  stdout=stream, stderr=subprocess.STDOUT, start_new_session=True)
    url = f"http://127.0.0.1:{port}"
    try:
        wait_for_health(url + "/api", server, log)
        yield url + "/api", url, {**env, "PREFECT_API_URL": url + "/api"}
    finally:
        _stop(server)


def _loaded_images(driver, page: str, expected: int, timeout: float = 120) -> list[dict]:
    """The report's images once ``expected`` of them are in the page and each has finished loading."""
    driver.get(page)
    script = (
        "return Array.from(document.querySelectorAll('img.markdown-renderer__image'))"
        ".map(i => ({alt: i.alt, complete: i.complete, width: i.naturalWidth, src: i.src.slice(0, 30)}))"
    )
    deadline = time.monotonic() + timeout
    while True:
        images = driver.execute_script(script)
        if len(images) >= expected and all(i["complete"] for i in images):
            return images
        if time.monotonic() > deadline:
            return images
        time.sleep(0.5)


@pytest.mark.slow  # a Prefect server and headless Chromium
def test_the_confusing_mdp_report_shows_its_figures_in_the_ui(prefect_server, tmp_path):
    from prefect.client.orchestration import get_client
    from prefect.settings import PREFECT_API_URL, temporary_settings
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    chromium, chromedriver = _browser()
    api, ui, env = prefect_server
    out = tmp_path / "results"
    run = subprocess.run([sys.executable, "-m", "flows.cli", "mdp", "--resolution", "5", "--range", "4", "--out", str(out)],
                         cwd=ROOT, env=env, capture_output=True, text=True, timeout=600)
    assert run.returncode == 0, run.stderr[-3000:]
    with temporary_settings(updates={PREFECT_API_URL: api}), get_client(sync_client=True) as client:
        (report,) = [a for a in client.read_artifacts() if a.key == "confusing-mdp-report"]
    assert report.data.count("](data:image/png;base64,") == 2 and "file://" not in report.data

    options = webdriver.ChromeOptions()
    options.binary_location = chromium
    for flag in [*CHROMIUM_FLAGS, f"--user-data-dir={tmp_path / 'chromium-profile'}"]:
        options.add_argument(flag)
    driver = webdriver.Chrome(service=Service(executable_path=chromedriver), options=options)
    try:
        images = _loaded_images(driver, f"{ui}/artifacts/artifact/{report.id}", expected=2)
        if len(images) < 2:
            driver.save_screenshot(str(tmp_path / "artifact-page.png"))
    finally:
        driver.quit()
    assert [i["alt"] for i in images] == ["Fig 2.6", "Fig 2.5"], f"{images}; screenshot in {tmp_path}"
    assert all(i["complete"] and i["width"] > 0 for i in images), images  # loaded, not broken
