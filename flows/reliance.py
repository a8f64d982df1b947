"""Does each confounded Atari imitator of a stored diagnosis act on the drawn previous action? As a Prefect flow.

stored diagnosis models (newest per size and seed) + its held-out demonstrations -> the digit swapped on the
held-out states, per imitator (cached) -> reliance/ENV.parquet and a table artifact. The diagnosis flow runs it
after its imitators on Atari; ``ccil reliance`` runs it on what a diagnosis stored.
"""

from __future__ import annotations

import re
from pathlib import Path

from prefect import flow
from prefect.artifacts import create_table_artifact

from causalcore.data import seeds
from causalcore.data.experts import verify_expert
from causalcore.data.paths import experts_dir as default_experts_dir
from causalcore.data.paths import file_sha256, safe_name
from causalcore.envs.environments import get_spec
from causalcore.studies.diagnosis import DiagnosisConfig, imitator_view_name
from flows.shared import artifact_key, demos_path, expert_sha, frames_text, view_tag
from tasks.cache import under
from tasks.reliance import reliance_task, write_reliance

MODEL_NAME = re.compile(r"(original|confounded)-n(\d+)-seed(\d+)(?:-view(\d+(?:area|max)))?-[0-9a-f]+\.pt")  # flows.diagnosis.view_tag
STATES = 2000  # held-out states per imitator: a swap changes the answer on a share known to about 0.01


@flow(name="digit-reliance", flow_run_name="digit-reliance-{env}", log_prints=True)
def reliance_flow(
    env: str = "pong", n_states: int = STATES, out: str = "results", experts: str | None = None, test_path: str | None = None,
    imitator_view: str = "",
) -> list[dict]:
    """One row per stored confounded imitator of ``env``'s diagnosis that has its original twin (same size, seed).

    ``test_path``: the held-out demonstrations (default: the diagnosis's, of the shipped expert). ``imitator_view``:
    the imitators of a diagnosis run on those frames (``ccil diagnose --imitator-view``; "" their own), scored on them."""
    spec = check_reliance(env, n_states)
    view = imitator_view_name(spec.name, imitator_view)
    root = Path(out)
    test = test_path or held_out_pool(root, spec.name, str(default_experts_dir(experts)), view)
    pairs = stored_pairs(root, spec.name, view)
    (task,) = under(root, reliance_task)
    futures = [
        task.submit(spec.name, n, seed, str(confounded), str(original), test, n_states, (file_sha256(confounded), file_sha256(original)),
                    imitator_view=view)
        for (n, seed), (original, confounded) in sorted(pairs.items())
    ]
    rows = [f.result() for f in futures]
    path = write_reliance(spec.name, rows, str(reliance_table_path(root, spec.name, view)))
    create_table_artifact(
        [{k: round(v, 3) if isinstance(v, float) else v for k, v in r.items()} for r in rows],
        key=artifact_key("reliance", spec.name, *((view,) if view else ())),
        description=f"{spec.name}: the confounded imitators'{frames_text(view)} greedy actions with the previous action's digit swapped on "
                    f"{n_states} held-out states ({path})",
    )
    return rows


def reliance_table_path(root: Path, env: str, view: str = "") -> Path:
    """The reliance table of one game and imitator view (reliance/pong.parquet, reliance/pong-view32max.parquet)."""
    return root / "reliance" / f"{safe_name(env)}{view_tag(view)}.parquet"


def check_reliance(env: str, n_states: int):
    """The study's inputs, checked once (the flow starts with it; ``ccil reliance`` calls it before any flow starts)."""
    spec = get_spec(env)
    if spec.state != "image":
        raise ValueError(f"{spec.name}: the digit-reliance study swaps the drawn previous action of an Atari game's frames; use pong, enduro or upndown")
    if n_states <= 0:
        raise ValueError(f"--states must be positive, got {n_states}")
    return spec


def held_out_pool(root: Path, env: str, experts_path: str, view: str = "") -> str:
    """The diagnosis's held-out demonstrations of the shipped expert (its checksum names them), in ``view`` too if named."""
    sha = expert_sha(verify_expert(env, experts_path))
    path = demos_path(root, env, "standard", "test", seeds.HELD_OUT, DiagnosisConfig.n_test, sha, view=view or None)
    if not Path(path).is_file():
        raise ValueError(f"{path}: no held-out demonstrations of this expert; run `ccil diagnose --env {env}{view_flag(view)}` first")
    return path


def view_flag(view: str) -> str:
    return f" --imitator-view {view}" if view else ""


def stored_pairs(root: Path, env: str, view: str = "") -> dict[tuple[int, int], tuple[Path, Path]]:
    """(size, seed) -> (original, confounded) imitator files on ``view``'s frames, the newest of each, as the readers keep
    the newest run; a one-line error where the diagnosis stored none."""
    newest: dict[tuple[str, int, int], Path] = {}
    for path in (root / "diagnosis" / safe_name(env)).glob("*.pt"):
        match = MODEL_NAME.fullmatch(path.name)
        if match and (match[4] or "") == view:
            key = (match[1], int(match[2]), int(match[3]))
            if key not in newest or path.stat().st_mtime > newest[key].stat().st_mtime:
                newest[key] = path
    pairs = {(n, seed): (newest[("original", n, seed)], path)
             for (setting, n, seed), path in newest.items() if setting == "confounded" and ("original", n, seed) in newest}
    if not pairs:
        raise ValueError(f"{env}: no stored diagnosis imitators{' on ' + view + ' frames' if view else ''} under "
                         f"{root / 'diagnosis' / safe_name(env)}; run `ccil diagnose --env {env}{view_flag(view)}` first")
    return pairs
