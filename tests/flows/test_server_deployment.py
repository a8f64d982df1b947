"""Deployments: refused without a server; served against a real one, a triggered run writes rows and artifacts.

The end-to-end test starts ``ccil server`` (``prefect server start``) on a
free loopback port with its own PREFECT_HOME, serves a tiny diagnosis sweep with ``ccil serve``
in a subprocess, triggers one run through the API and reads its Parquet rows
and artifacts back through the client.
"""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

from causalcore.data.paths import experts_dir
from flows.cli import main

ROOT = Path(__file__).resolve().parents[2]

TINY_YAML = """
deployments:
  - name: tiny-sweep
    entrypoint: flows/diagnosis.py:diagnosis_flow
    tags: [test]
    parameters: {env: mountaincar, sizes: [40, 80], seeds: 2, start: standard, n_eval_episodes: 2, n_test: 200, bc: {steps: 30}}
    schedules:
      - cron: "0 2 * * *"
        timezone: UTC
"""


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _one_line_error(capsys, argv, *needles):
    code = main(argv)
    err = capsys.readouterr().err.strip()
    assert code == 2, err
    assert len(err.splitlines()) == 1, err
    for needle in needles:
        assert needle in err, err
    return err


def test_serving_without_a_server_says_to_start_one(capsys):
    from prefect.settings import PREFECT_API_URL, temporary_settings

    with temporary_settings(restore_defaults={PREFECT_API_URL}):
        _one_line_error(capsys, ["serve"], "PREFECT_API_URL is not set", "prefect server start")


def test_serving_against_a_server_nobody_runs_says_to_start_one(capsys):
    from prefect.settings import PREFECT_API_URL, temporary_settings

    url = f"http://127.0.0.1:{_free_port()}/api"
    with temporary_settings(updates={PREFECT_API_URL: url}):
        _one_line_error(capsys, ["serve"], f"no Prefect server answers at {url}", "prefect server start")


def test_the_deployments_file_declares_every_study_flow_and_nightly_sweeps(tmp_path):
    from flows.cli.serve import PREFECT_YAML, load_deployments

    deployments = {d.name: d for d in load_deployments(PREFECT_YAML, out=str(tmp_path), experts=str(experts_dir()))}
    assert {"demo", "diagnosis", "confusing-mdp", "disc-interventions", "nightly-sweep-mountaincar", "nightly-sweep-hopper"} <= set(deployments)
    assert deployments["disc-interventions"].parameters["prior"] == "disc"
    for name, module in (("mutual-information", "mutual_information"), ("interventions", "intervention"), ("compare", "compare")):
        if (ROOT / "flows" / f"{module}.py").exists():  # a study flow of this version: deployed
            assert name in deployments
    for env in ("mountaincar", "hopper"):
        sweep = deployments[f"nightly-sweep-{env}"]
        assert sweep.parameters["env"] == env and len(sweep.parameters["sizes"]) >= 3
        assert sweep.parameters["out"] == str(tmp_path)  # every run writes under one results root
        (schedule,) = sweep.schedules
        assert schedule.schedule.cron.endswith("* * *")  # once a day
    assert not deployments["diagnosis"].schedules
    moved = load_deployments(PREFECT_YAML, only=["nightly-sweep-hopper"], cron="30 4 * * 1", paused=True)
    assert [d.name for d in moved] == ["nightly-sweep-hopper"] and moved[0].schedules[0].schedule.cron == "30 4 * * 1"
    assert moved[0].paused


@pytest.mark.parametrize("argv, match", [(["--cron", "nope"], "is not a cron expression"), (["--limit", "0"], "--limit must be positive")])
def test_bad_serve_options_are_refused_before_anything_starts(capsys, argv, match):
    _one_line_error(capsys, ["serve", *argv], match)


def test_unknown_deployments_and_parameters_are_refused(tmp_path):
    from flows.cli import UsageError
    from flows.cli.serve import PREFECT_YAML, load_deployments

    with pytest.raises(UsageError, match="no deployment named nosuch"):
        load_deployments(PREFECT_YAML, only=["nosuch"])
    bad = tmp_path / "bad.yaml"
    bad.write_text(TINY_YAML.replace("seeds: 2", "seedz: 2"))
    with pytest.raises(UsageError, match=r"sets parameters \['seedz'\] that diagnosis does not take"):
        load_deployments(bad)


def _stop(process: subprocess.Popen) -> None:
    """SIGTERM the process group (the server's uvicorn, the runner's flow-run children), then SIGKILL."""
    if process.poll() is not None:
        return
    for sig, wait in ((signal.SIGTERM, 20), (signal.SIGKILL, 10)):
        try:
            os.killpg(process.pid, sig)
        except ProcessLookupError:
            return
        try:
            process.wait(timeout=wait)
            return
        except subprocess.TimeoutExpired:
            continue


@pytest.mark.slow  # a Prefect server, a worker and a sweep: tens of seconds
def test_a_served_deployment_runs_a_tiny_sweep_through_the_api(tmp_path, wait_for_health):
    from prefect.client.orchestration import get_client
    from prefect.client.schemas.filters import FlowRunFilter, FlowRunFilterId
    from prefect.deployments import run_deployment
    from prefect.settings import PREFECT_API_URL, temporary_settings

    from causalcore.data.tables import read_table

    port = _free_port()
    url = f"http://127.0.0.1:{port}/api"
    out, home = tmp_path / "results", tmp_path / "prefect-home"
    (tmp_path / "tiny.yaml").write_text(TINY_YAML)
    env = {k: v for k, v in os.environ.items() if not k.startswith("PREFECT_")}
    env.update(PREFECT_HOME=str(home), PREFECT_SERVER_ANALYTICS_ENABLED="false", DO_NOT_TRACK="1")
    server_log, serve_log = tmp_path / "server.log", tmp_path / "serve.log"
    processes = []
    try:
        with open(server_log, "w") as log:
            # `ccil server`: `prefect server start --host 127.0.0.1 --port PORT` without telemetry.
            processes.append(subprocess.Popen(
                [sys.executable, "-m", "flows.cli", "server", "--port", str(port)],
                cwd=ROOT, env=env, stdout=log, stderr=subprocess.STDOUT, start_new_session=True,
            ))
        wait_for_health(url, processes[0], server_log)

        serve_env = {**env, "PREFECT_API_URL": url, "PREFECT_RUNNER_POLL_FREQUENCY": "1"}
        with open(serve_log, "w") as log:
            processes.append(subprocess.Popen(
                [sys.executable, "-m", "flows.cli", "serve", "--file", str(tmp_path / "tiny.yaml"),
                 "--out", str(out), "--experts", str(experts_dir())],
                cwd=ROOT, env=serve_env, stdout=log, stderr=subprocess.STDOUT, start_new_session=True,
            ))

        with temporary_settings(updates={PREFECT_API_URL: url}):
            with get_client(sync_client=True) as client:
                deadline = time.monotonic() + 180
                while True:  # the serve process registers its deployment once it has imported the flow
                    try:
                        deployment = client.read_deployment_by_name("diagnosis/tiny-sweep")
                        break
                    except Exception:
                        if processes[1].poll() is not None or time.monotonic() > deadline:
                            pytest.fail(f"the deployment was never registered:\n{serve_log.read_text()[-3000:]}")
                        time.sleep(1)
                assert deployment.parameters["out"] == str(out.resolve())
                assert [s.schedule.cron for s in deployment.schedules] == ["0 2 * * *"]

                run = run_deployment("diagnosis/tiny-sweep", timeout=600, poll_interval=2)
                assert run.state.is_completed(), f"{run.state}\n{serve_log.read_text()[-3000:]}"
                assert run.name == "diagnosis-mountaincar-standard-n40-80-2seeds"  # what the run is

                artifacts = client.read_artifacts(flow_run_filter=FlowRunFilter(id=FlowRunFilterId(any_=[run.id])))
        by_type = {}
        for artifact in artifacts:
            by_type.setdefault(artifact.type, []).append(artifact)
        (table,) = [a for a in by_type["table"] if a.key == "diagnosis-mountaincar"]
        summary = json.loads(table.data) if isinstance(table.data, str) else table.data
        assert len(summary) == 2 * 2 and {r["setting"] for r in summary} == {"original", "confounded"}
        (report,) = [a for a in by_type["markdown"] if a.key == "diagnosis-mountaincar-report"]
        assert "fig_3_3_mountaincar.png" in report.data
        assert report.data.count("](data:image/png;base64,") == 1 and "file://" not in report.data  # shows in the UI
        # n_test has no CLI flag, so the report gives the flow call that reproduces the run.
        assert "Reproduce: `python -c \"from flows.diagnosis import diagnosis_flow; diagnosis_flow(env='mountaincar'" in report.data
        assert "n_test=200" in report.data and f"out={str(out.resolve())!r}" in report.data
        assert by_type["progress"][-1].data == 100.0

        rows = read_table("diagnosis", out / "diagnosis", env="mountaincar")
        assert len(rows) == 2 * 2 * 2
        assert sorted(rows.n_demos.unique()) == [40, 80] and set(rows.setting) == {"original", "confounded"}
    finally:
        for process in reversed(processes):
            _stop(process)


KEBAB = r"[a-z0-9]+(?:-[a-z0-9]+)*"


def test_every_deployment_names_a_flow_by_its_real_name_as_the_readme_lists_it():
    """`prefect deployment run 'FLOW/DEPLOYMENT'` takes the flow's own name: the README's list must be the real one."""
    import re

    from flows.cli.serve import PREFECT_YAML, load_deployments, read_deployments_file

    entries = read_deployments_file(PREFECT_YAML)
    deployments = load_deployments(PREFECT_YAML)
    assert [d.name for d in deployments] == [e["name"] for e in entries]  # every entrypoint is a flow of this checkout
    real = {f"{d.flow_name}/{d.name}" for d in deployments}
    for name in real:
        assert re.fullmatch(f"{KEBAB}/{KEBAB}", name), f"{name}: flow and deployment names are kebab-case"
    readme = (ROOT / "README.md").read_text()
    section = readme[readme.index("## Prefect UI"):]
    section = section[: section.index("\n## ", 1)]
    listed = set(re.findall(rf"^\| `({KEBAB}/{KEBAB})` \|", section, flags=re.M))
    assert listed == real, f"README lists {sorted(listed - real)} that do not exist, misses {sorted(real - listed)}"
    # Every example command, in the README and in the deployments file, triggers a real deployment.
    examples = set(re.findall(r"prefect deployment run\s+'([^']+)'", readme + PREFECT_YAML.read_text())) - {"FLOW/DEPLOYMENT"}
    assert examples and examples <= real, sorted(examples - real)
