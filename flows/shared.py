"""Small helpers that several study flows share (no tasks are defined here)."""

from __future__ import annotations

import re
from pathlib import Path

from causalcore.data.paths import safe_name
from causalcore.envs.environments import get_spec
from causalcore.imitation.bc import BCConfig
from causalcore.studies.defaults import bc_config


def expert_sha(entry: dict) -> str:
    """The checksum of a verified expert's model: it names the demonstrations it produced."""
    return entry["files"]["model.zip"]


def recorded_tag(demonstrator: str, env: str | None = None) -> tuple[str, ...]:
    """What a run's file names and cache tags add for its demonstrator and ``env``'s protocol: nothing for
    greedy demonstrations of a Gymnasium environment as registered, so those runs keep the names they had
    before demonstrators could sample and environments had protocols (``hopper`` once meant Hopper-v5 as is)."""
    protocol = get_spec(env).protocol if env else ""
    return (() if demonstrator == "greedy" else (demonstrator,)) + ((protocol,) if protocol else ())


def recorded_suffix(demonstrator: str, env: str | None = None) -> str:
    """``recorded_tag`` as a file-name suffix: "" for greedy, "-sampled" for sampled, "-fs1-h2000" for that protocol."""
    return "".join(f"-{t}" for t in recorded_tag(demonstrator, env))


def protocol_text(protocol: str) -> str:
    """How a table's heading names its environment's protocol: nothing for the Gymnasium environment as registered."""
    return f", protocol {protocol}" if protocol else ""


def frames_text(view: str) -> str:
    """An Atari imitator's frames in words (" on 32x32 max frames"): nothing for its own (32x32 area)."""
    from causalcore.envs.frame_views import frames_label, parse_view

    return f" on {frames_label(parse_view(view))} frames" if view else ""


def imitator_view_text(view: str) -> str:
    """How a heading names an Atari imitator's frames (", imitator on 32x32 max frames"): nothing for its own."""
    return f", imitator{frames_text(view)}" if view else ""


def suspects_text(suspects: str, query_answer: str = "argmin") -> str:
    """How a heading names a search over named suspects (``suspects``: their indices; "" every graph: nothing)
    and an answer rule of expert query other than the thesis's argmin."""
    searched = f", searched over the subsets of variables {suspects}" if suspects else ""
    return searched + (f", expert query answering by {query_answer}" if query_answer != "argmin" else "")


def search_tag(suspects: str, query_answer: str = "argmin", reader: str = "", pool_size: int = 0) -> str:
    """The part of a file's name that keeps searches over other hypotheses, answered by another rule, over a reader
    of Pong's frames (``reader``: "objects", "regions"; ``causalcore.studies.stored.study_reader``), or on the first
    samples of longer draws (``pool_size``, 0 for none), apart."""
    return (("_suspects" + suspects.replace(",", "-") if suspects else "") + ("_" + query_answer if query_answer != "argmin" else "")
            + (f"_{reader}" if reader else "") + (f"_pool{pool_size}" if pool_size else ""))


def demos_path(
    root: str | Path, env: str, start: str, role: str, seed: int, n_samples: int, sha: str, demonstrator: str = "greedy",
    view: str | None = None,
) -> str:
    """Where ``generate_demos`` writes one demonstration set (the diagnosis flow's naming); a file that also
    stores a frame view (Atari, ``view``) is named for it."""
    named = "" if view is None else f"-view{view}"
    return str(Path(root) / "demos" / safe_name(env) / start / f"{role}-seed{seed}-n{n_samples}-{sha[:10]}{recorded_suffix(demonstrator, env)}{named}.parquet")


def view_tag(view: str) -> str:
    """The part of a diagnosis or reliance file's name that says the imitator's frames: "" for its own, "-view32max" for another view."""
    return f"-view{view}" if view else ""


def artifact_key(*parts: str) -> str:
    """A Prefect artifact key (lowercase letters, digits, dashes): ("diagnosis", "gym:CartPole-v1") -> diagnosis-gym-cartpole-v1."""
    return re.sub(r"[^a-z0-9-]+", "-", "-".join(parts).lower()).strip("-")


def figure_markdown(path: str | Path, caption: str) -> str:
    """A figure for a markdown artifact: the PNG embedded as a data: URI, then where the file lives.

    The Prefect UI renders markdown in the browser, which loads no ``file://`` image from a web
    page; an embedded image shows wherever the UI is opened, even on another machine.
    """
    import base64

    path = Path(path)
    encoded = base64.b64encode(path.read_bytes()).decode("ascii")
    return f"![{caption}](data:image/png;base64,{encoded})\n\n{caption}: `{path}`\n\n"


def bc_flags(env: str, bc: BCConfig) -> str:
    """``ccil diagnose``'s --bc-* flags for ``bc``: its budget, and its stopping rule, named where it is early
    stopping and turned off by name where the environment's default has it."""
    epochs = f" --bc-epochs {bc.epochs:g}" if bc.epochs else ""
    stopping = (f" --bc-validation {bc.validation:g} --bc-eval-every {bc.eval_every} --bc-patience {bc.patience}" if bc.validation
                else " --bc-validation 0" if bc_config(env).validation else "")
    return f" --bc-steps {bc.steps}{epochs}{stopping}"
