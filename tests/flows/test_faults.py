"""Faults: a sweep killed halfway resumes from the cache, concurrent sweeps share a results root,
and bad input (files, experts, runners, environments) is refused in one line, exit 2, no traceback.

The first two tests run the real ``ccil diagnose`` in subprocesses on a tiny
budget, against the session's test API (no server start per process); the
rest call the CLI in-process.
"""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import gymnasium as gym
import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from causalcore.data.paths import experts_dir
from causalcore.data.tables import read_table

ROOT = Path(__file__).resolve().parents[2]
# The tiny sweep (2 sizes x 2 seeds x 2 settings = 8 rows).
TINY = ["--sizes", "40,80", "--seeds", "2", "--eval-episodes", "2", "--bc-steps", "30"]
N_ROWS = 8


def _ccil(out: Path, *extra: str, bc_steps: int = 30) -> list[str]:
    tiny = [str(bc_steps) if arg == "30" else arg for arg in TINY]
    return [sys.executable, "-m", "flows.cli", "diagnose", *tiny, "--out", str(out), "--experts", str(experts_dir()), *extra]


@pytest.fixture
def api_env(prefect_harness, tmp_path) -> dict:
    """The environment of a ``ccil`` subprocess: the session's test API, a throwaway PREFECT_HOME."""
    from prefect.settings import get_current_settings

    env = {k: v for k, v in os.environ.items() if not k.startswith("PREFECT_")}
    return {
        **env, "PREFECT_API_URL": get_current_settings().api.url, "PREFECT_HOME": str(tmp_path / "prefect-home"),
        "PREFECT_SERVER_ANALYTICS_ENABLED": "false", "DO_NOT_TRACK": "1",
    }


def _row_files(out: Path) -> list[Path]:
    folder = out / "diagnosis" / "mountaincar"
    return sorted(folder.glob("*.parquet")) if folder.is_dir() else []


def _cached_rows(out: Path) -> set[tuple]:
    """(setting, n_demos, seed) of every imitator whose cache record is stored (the tasks Prefect finished)."""
    from prefect.results import ResultRecord

    done = set()
    for record in (out / ".prefect").glob("*"):
        try:
            result = ResultRecord.deserialize(record.read_bytes()).result
        except Exception:  # a record torn by the kill is a cache miss, not a finished task
            continue
        if isinstance(result, dict) and "setting" in result:
            done.add((result["setting"], int(result["n_demos"]), int(result["seed"])))
    return done


def _key(path: Path) -> tuple:
    setting, n, seed = path.stem.split("-")[:3]
    return setting, int(n.removeprefix("n")), int(seed.removeprefix("seed"))


def _run(command: list[str], env: dict, timeout: float = 600) -> subprocess.CompletedProcess:
    result = subprocess.run(command, cwd=ROOT, env=env, capture_output=True, text=True, timeout=timeout)
    assert result.returncode == 0, result.stderr[-3000:]
    return result


def test_a_sweep_killed_halfway_resumes_from_the_cache(tmp_path, api_env):
    out, env = tmp_path / "results", api_env
    # More gradient steps than the flow test's 30, so that rows land a fraction of a second
    # apart and the kill reliably falls between the first and the last.
    command = _ccil(out, bc_steps=300)
    process = subprocess.Popen(
        command, cwd=ROOT, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, start_new_session=True
    )
    try:
        deadline = time.monotonic() + 600
        # Kill as soon as the first imitator is finished: its row written and its result recorded.
        while not (_row_files(out) and _cached_rows(out)):
            assert process.poll() is None, process.stderr.read()[-3000:]
            assert time.monotonic() < deadline, "no imitator finished"
            time.sleep(0.05)
        os.killpg(process.pid, signal.SIGKILL)
        process.wait(timeout=30)
    finally:
        if process.poll() is None:
            os.killpg(process.pid, signal.SIGKILL)
        process.stderr.close()
    killed_at = {path: path.stat().st_mtime_ns for path in _row_files(out)}
    finished = _cached_rows(out)
    assert 1 <= len(finished) < N_ROWS, f"the kill fell outside the sweep: {len(finished)} rows finished"
    demos = {path: path.stat().st_mtime_ns for path in (out / "demos").rglob("*.parquet")}

    _run(command, env)  # the same command again

    after = {path: path.stat().st_mtime_ns for path in _row_files(out)}
    assert len(after) == N_ROWS
    for path, mtime in after.items():
        if _key(path) in finished:  # from the cache: the file of the killed run, untouched
            assert killed_at[path] == mtime, f"{path.name} was recomputed"
        else:  # not finished before the kill: written by the rerun
            assert path not in killed_at or killed_at[path] != mtime, f"{path.name} was not rerun"
    assert all(demos[path] == path.stat().st_mtime_ns for path in demos), "demonstrations were recollected"
    rows = read_table("diagnosis", out / "diagnosis", env="mountaincar")
    assert len(rows) == N_ROWS and not rows.duplicated(["setting", "n_demos", "seed"]).any()
    assert not list(out.rglob("*.tmp")) or all(p.name.startswith(".") for p in out.rglob("*.tmp"))


def test_two_sweeps_into_one_results_root_at_once_corrupt_nothing(tmp_path, api_env):
    out, env = tmp_path / "results", api_env
    # Overlapping sweeps: both clone the n=40 imitators, each also its own size.
    commands = [_ccil(out), _ccil(out)]
    commands[1][commands[1].index("40,80")] = "40,120"
    processes = [subprocess.Popen(c, cwd=ROOT, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True) for c in commands]
    try:
        for process in processes:
            _, err = process.communicate(timeout=600)
            assert process.returncode == 0, err[-3000:]
    finally:
        for process in processes:
            if process.poll() is None:
                process.kill()
    rows = read_table("diagnosis", out / "diagnosis", env="mountaincar")
    assert sorted(rows.n_demos.unique()) == [40, 80, 120]
    assert len(rows) == 3 * 2 * 2 and not rows.duplicated(["setting", "n_demos", "seed"]).any()
    for path in out.rglob("*.parquet"):  # every file whole
        pq.read_metadata(path)
    assert not list(out.rglob(".*.tmp")), "a temporary file was left behind"


def _files(out: Path) -> dict[Path, tuple[int, int]]:
    return {p: (p.stat().st_ino, p.stat().st_mtime_ns) for p in out.glob("[!.]*/**/*") if p.is_file()}


def test_a_deleted_or_corrupt_file_is_rebuilt_on_the_rerun(prefect_harness, tmp_path):
    # A cache hit stands for files: where one is gone or unreadable, its task runs again.
    from flows.diagnosis import diagnosis_flow

    out = tmp_path / "results"
    tiny = dict(env="mountaincar", sizes=[40, 80], seeds=2, n_eval_episodes=2, n_test=200, bc={"steps": 30}, out=str(out), experts=str(experts_dir()))
    diagnosis_flow(**tiny)
    first = read_table("diagnosis", out / "diagnosis", env="mountaincar")
    before = _files(out)
    deleted, corrupt = _row_files(out)[0], _row_files(out)[1]
    pool = next((out / "demos").rglob("train-seed1-*.parquet"))
    deleted.unlink()
    corrupt.write_bytes(corrupt.read_bytes()[: corrupt.stat().st_size // 2])
    pool.unlink()

    result = diagnosis_flow(**tiny)

    rows = read_table("diagnosis", out / "diagnosis", env="mountaincar")  # every file readable again
    assert result["rows"] == len(rows) == N_ROWS and not rows.duplicated(["setting", "n_demos", "seed"]).any()
    pd.testing.assert_frame_equal(rows, first)  # the same numbers: rebuilt, not altered
    after = _files(out)
    rebuilt = {deleted, corrupt, pool}
    assert rebuilt <= after.keys()
    assert after[corrupt] != before[corrupt]
    # Everything else came from the cache: the rows of seed 1 too (the pool rebuilt is the same pool).
    rerun = rebuilt | {deleted.with_suffix(".pt"), corrupt.with_suffix(".pt")}  # an imitator is saved beside its row
    untouched = {p for p in before if p.suffix in (".parquet", ".pt") and p not in rerun}
    assert len(untouched) == N_ROWS * 2 + 3 - len(rerun)  # rows, imitators, two pools and the held-out set
    assert {p: after[p] for p in untouched} == {p: before[p] for p in untouched}


# --- bad input: one line on stderr, exit 2, no traceback ---------------------------------------




def _copy_experts(tmp_path: Path) -> Path:
    folder = tmp_path / "experts"
    shutil.copytree(experts_dir(), folder, ignore=shutil.ignore_patterns("hopper", "pong", "enduro", "upndown", "gym_*"))
    manifest = json.loads((folder / "manifest.json").read_text())
    (folder / "manifest.json").write_text(json.dumps({"mountaincar": manifest["mountaincar"]}))
    return folder


def test_a_results_file_of_another_table_is_refused(one_line_error, tmp_path):
    folder = tmp_path / "r" / "diagnosis" / "mountaincar"
    folder.mkdir(parents=True)
    pq.write_table(pa.table({"alpha": [0.0], "beta": [1.0]}), folder / "foreign.parquet")
    one_line_error(["results", "diagnosis", "--out", str(tmp_path / "r")], "lacks the diagnosis columns")


def test_a_truncated_demonstrations_file_is_refused_before_the_sweep(one_line_error, tmp_path):
    folder = tmp_path / "r" / "demos" / "mountaincar" / "standard"
    folder.mkdir(parents=True)
    table = pa.table({"obs": np.arange(100.0)})
    pq.write_table(table, folder / "train.parquet")
    data = (folder / "train.parquet").read_bytes()
    (folder / "train.parquet").write_bytes(data[: len(data) // 2])
    one_line_error(["diagnose", *TINY, "--out", str(tmp_path / "r")], "not a readable Parquet file")


def test_an_expert_trained_for_another_environment_is_refused(one_line_error, tmp_path):
    folder = _copy_experts(tmp_path)
    manifest = json.loads((folder / "manifest.json").read_text())
    manifest["mountaincar"]["env"] = "hopper"
    (folder / "manifest.json").write_text(json.dumps(manifest))
    one_line_error(["diagnose", *TINY, "--experts", str(folder), "--out", str(tmp_path / "r")], "was trained for 'hopper'")
    manifest["mountaincar"]["env"], manifest["mountaincar"]["gym_id"] = "mountaincar", "CartPole-v1"
    (folder / "manifest.json").write_text(json.dumps(manifest))
    one_line_error(["diagnose", *TINY, "--experts", str(folder), "--out", str(tmp_path / "r")], "trained on CartPole-v1, not MountainCar-v0")
    one_line_error(["expert", "eval", "--env", "mountaincar", "--experts", str(folder)], "trained on CartPole-v1")
    assert not (tmp_path / "r").exists()


def test_a_checksum_mismatch_or_a_broken_manifest_is_refused(one_line_error, tmp_path):
    folder = _copy_experts(tmp_path)
    model = folder / "mountaincar" / "model.zip"
    model.write_bytes(model.read_bytes()[:-10] + b"0123456789")
    one_line_error(["expert", "eval", "--env", "mountaincar", "--experts", str(folder)], "checksum mismatch")
    (folder / "manifest.json").write_text("{ not json")
    one_line_error(["diagnose", *TINY, "--experts", str(folder), "--out", str(tmp_path / "r")], "not valid JSON")
    model.unlink()
    (folder / "manifest.json").write_text("{}")
    one_line_error(["expert", "eval", "--env", "mountaincar", "--experts", str(folder)], "no expert for 'mountaincar'")


@pytest.mark.parametrize("table", ["diagnosis", "mdp", "interventions"])
def test_a_missing_results_root_is_refused(one_line_error, tmp_path, table):
    one_line_error(["results", table, "--out", str(tmp_path / "none")], "does not exist")


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.mark.parametrize(
    "runner, match",
    [
        ("spark", "unknown task runner 'spark'"),
        ("dask://", "expected dask://HOST:PORT"),
        ("dask://localhost", "expected dask://HOST:PORT"),
        ("dask://127.0.0.1:{port}", "no Dask scheduler answers at 127.0.0.1:{port}"),
    ],
)
@pytest.mark.parametrize("command", ["demo", "diagnose"])
def test_an_unknown_or_unreachable_task_runner_is_refused(one_line_error, tmp_path, command, runner, match):
    port = _free_port()
    one_line_error([command, "--task-runner", runner.format(port=port), "--out", str(tmp_path / "r")], match.format(port=port))
    assert not (tmp_path / "r").exists()


# --- any Gymnasium environment: unsupported spaces are named -----------------------------------


class _SpacesEnv(gym.Env):
    def __init__(self, observation_space, action_space):
        self.observation_space, self.action_space = observation_space, action_space

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        return self.observation_space.sample(), {}

    def step(self, action):
        return self.observation_space.sample(), 0.0, True, False, {}


_BOX = gym.spaces.Box(-1.0, 1.0, (3,))
_TEST_ENVS = {
    "ccil-test/DictObs-v0": (gym.spaces.Dict({"a": _BOX, "b": _BOX}), gym.spaces.Discrete(2)),
    "ccil-test/ImageObs-v0": (gym.spaces.Box(0, 255, (32, 32, 3), np.uint8), gym.spaces.Discrete(2)),
    "ccil-test/MultiDiscrete-v0": (_BOX, gym.spaces.MultiDiscrete([2, 3])),
}
for _id, (_obs, _act) in _TEST_ENVS.items():
    if _id not in gym.registry:
        gym.register(_id, entry_point=_SpacesEnv, kwargs=dict(observation_space=_obs, action_space=_act))


@pytest.mark.parametrize(
    "env, match",
    [
        ("gym:ccil-test/DictObs-v0", "unsupported observation space Dict("),
        ("gym:ccil-test/ImageObs-v0", "unsupported observation space Box(0, 255, (32, 32, 3), uint8)"),
        ("gym:ccil-test/MultiDiscrete-v0", "unsupported action space MultiDiscrete([2 3])"),
        ("gym:FrozenLake-v1", "unsupported observation space Discrete(16)"),
        ("gym:NoSuchEnv-v0", "unknown Gymnasium environment 'NoSuchEnv-v0'"),
    ],
)
@pytest.mark.parametrize("command", ["expert train", "diagnose"])
def test_an_unsupported_gymnasium_environment_is_named(one_line_error, tmp_path, command, env, match):
    err = one_line_error([*command.split(), "--env", env, "--experts", str(tmp_path / "e")], match)
    if "unsupported" in match:
        assert "supported: a 1-D Box observation (a vector state) and a Discrete or 1-D Box action space" in err
    assert not (tmp_path / "e").exists()


@pytest.mark.parametrize(
    "env, algo, match",
    [("gym:Pendulum-v1", "dqn", "dqn needs a Discrete action space"), ("gym:CartPole-v1", "sac", "sac needs a continuous (Box) action space")],
)
def test_an_algorithm_that_cannot_act_in_the_environment_is_refused(one_line_error, tmp_path, env, algo, match):
    one_line_error(["expert", "train", "--env", env, "--algo", algo, "--steps", "100", "--experts", str(tmp_path / "e")], match)
    assert not (tmp_path / "e").exists()


# --- nothing of the project outlives a command, however it ends ---------------------------------


def _descendants(pid: int) -> set[int]:
    """Every process below ``pid`` (from /proc)."""
    children: dict[int, list[int]] = {}
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        children.setdefault(int(fields[1]), []).append(int(stat.parent.name))
    found, todo = set(), [pid]
    while todo:
        for child in children.get(todo.pop(), []):
            found.add(child)
            todo.append(child)
    return found


def _alive(pid: int) -> bool:
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] != "Z"  # a zombie is gone
    except OSError:
        return False


def _wait_until_gone(pids: set[int], timeout: float) -> set[int]:
    deadline = time.monotonic() + timeout
    while (alive := {p for p in pids if _alive(p)}) and time.monotonic() < deadline:
        time.sleep(0.2)
    return alive


def _no_api_env(tmp_path: Path) -> dict:
    """A ``ccil`` subprocess on its own embedded API (no PREFECT_API_URL), with a throwaway PREFECT_HOME."""
    env = {k: v for k, v in os.environ.items() if not k.startswith("PREFECT_")}
    return {**env, "PREFECT_HOME": str(tmp_path / "prefect-home"), "PREFECT_SERVER_ANALYTICS_ENABLED": "false", "DO_NOT_TRACK": "1"}


def _listening(port: int) -> bool:
    with socket.socket() as s:
        return s.connect_ex(("127.0.0.1", port)) == 0


@pytest.mark.slow  # a ccil run in a subprocess, killed, and its server awaited
def test_a_sigkilled_diagnose_leaves_no_server_behind(tmp_path):
    log = tmp_path / "ccil.log"
    with open(log, "w") as stream:
        process = subprocess.Popen(_ccil(tmp_path / "results", bc_steps=3000), cwd=ROOT, env=_no_api_env(tmp_path),
                                   stdout=stream, stderr=subprocess.STDOUT, start_new_session=True)
    try:
        deadline = time.monotonic() + 300
        while "Beginning flow run" not in log.read_text():  # its API answers: a flow runs on it
            assert process.poll() is None, log.read_text()[-3000:]
            assert time.monotonic() < deadline, log.read_text()[-3000:]
            time.sleep(0.2)
        children = _descendants(process.pid)
        assert children, "the embedded API runs in a child process"
        os.kill(process.pid, signal.SIGKILL)  # ccil alone, as the OOM killer would
        process.wait(timeout=30)
        assert not _wait_until_gone(children, timeout=10), f"left running: {_wait_until_gone(children, 0)}"
    finally:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(process.pid, signal.SIGKILL)


@pytest.mark.slow  # a Prefect server started, signalled and awaited
def test_sigterm_to_ccil_server_stops_its_server(tmp_path):
    import httpx

    port = _free_port()
    process = subprocess.Popen([sys.executable, "-m", "flows.cli", "server", "--port", str(port)], cwd=ROOT,
                               env=_no_api_env(tmp_path), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    try:
        deadline = time.monotonic() + 240
        while True:
            assert process.poll() is None and time.monotonic() < deadline, "ccil server did not start"
            with contextlib.suppress(httpx.HTTPError):
                if httpx.get(f"http://127.0.0.1:{port}/api/health", timeout=5).status_code == 200:
                    break
            time.sleep(1)
        children = _descendants(process.pid)
        os.kill(process.pid, signal.SIGTERM)  # ccil alone, as a service manager would
        process.wait(timeout=60)
        assert not _wait_until_gone(children, timeout=10), "a child of ccil server outlived it"
        assert not _listening(port), f"something still listens on 127.0.0.1:{port}"
    finally:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(process.pid, signal.SIGKILL)


@pytest.mark.slow  # two ccil runs in subprocesses, each starting Prefect
def test_a_successful_run_ends_quietly_twice(tmp_path):
    """The second run is all cache hits: many events right before exit, once met by tracebacks of the
    embedded API's shutdown (``Error flushing 1 events``, ``CancelledError``) after the results.

    Those came from the API's own loggers (``prefect.server``) writing onto ccil's stderr. Here they
    log at DEBUG, so that any line of theirs reaching the terminal shows, race or not.
    """
    env = {**_no_api_env(tmp_path), "PREFECT_SERVER_LOGGING_LEVEL": "DEBUG"}
    command = [sys.executable, "-m", "flows.cli", "mdp", "--resolution", "5", "--range", "4", "--out", str(tmp_path / "results")]
    for attempt in range(2):
        run = subprocess.run(command, cwd=ROOT, env=env, capture_output=True, text=True, timeout=600)
        assert run.returncode == 0, run.stderr[-3000:]
        for word in ("Traceback", "ERROR", "DEBUG"):
            assert word not in run.stderr, f"run {attempt + 1}:\n{run.stderr[-3000:]}"
        assert "reward/step" in run.stdout
    assert not list((tmp_path / "prefect-home").glob("ccil-embedded-api-*.log")), "the API's log outlived a clean stop"
