"""The stored tables as every reader of a results root sees them: the newest run of each seed, protocols never pooled.

One study's seed can be stored by several runs (another expert, config or budget, each in files of
its own): only the newest file of a key counts. Rows written before a column existed get the value
it stood for then (``RECORDED``). The ``ccil results`` printers and the results document read here.
"""

from __future__ import annotations

from pathlib import Path

import pandas as pd

from causalcore.data.tables import read_table
from causalcore.imitation.bc import FIXED_BUDGET

# Stored rows carry their demonstrator and their environment's protocol (causalcore.envs.environments); rows
# written before demonstrators could sample were greedy, and before protocols, of the Gymnasium environment as
# registered (""). Read with them, so that two protocols under one name (hopper, before and after its
# default changed) are never pooled.
RECORDED = {"demonstrator": "greedy", "protocol": ""}
# An Atari imitator's frames ("32max"; "" its own, as every row from before the choice existed). A study's own
# table and heading: rows differing in any of these never pool.
DIAGNOSIS_STUDY = ["demonstrator", "start", "protocol", "imitator_view"]
DIAGNOSIS_KEY = ("env", "setting", "n_demos", "seed", *DIAGNOSIS_STUDY)
INTERVENTIONS_KEY = ("env", "method", "prior", "discovery", "n_demos", "seed", "demonstrator", "protocol", "suspects", "query_answer",
                     "representation", "pool_size")
# What makes one intervention study of an environment, in the readers' tables and headings: rows differing in any of
# these never pool (rows from before expert query's answer rule could be chosen answered by the argmin).
# ``representation``: what an Atari study's variables are ("" the state's own, rows from before it was written).
# ``pool_size``: the draw whose first ``n_demos`` samples each seed's demonstrations are (0: a draw of ``n_demos``, as
# every row from before the choice existed).
STUDY_COLUMNS = ["demonstrator", "protocol", "n_demos", "suspects", "query_answer", "representation", "pool_size"]
SEARCHED = {"suspects": "", "query_answer": "argmin", "representation": "", "pool_size": 0}


def stored_diagnosis(root: str | Path, env: str | None = None, folder: str = "diagnosis") -> pd.DataFrame:
    """The ``diagnosis`` rows under ``root/folder`` (``references`` holds the intervention studies' BC levels)."""
    nan = float("nan")
    extra = {**RECORDED, "imitator_view": "", "bc_steps": nan, "bc_epochs": nan, "bc_steps_trained": nan, "bc_best_step": nan, "bc_validation_loss": nan,
             "bc_validation_episodes": nan, "bc_stopping": FIXED_BUDGET}  # rows from before early stopping trained their whole budget
    df = read_table("diagnosis", Path(root) / folder, extra=extra, env=env, latest=DIAGNOSIS_KEY)
    for column in ("bc_steps_trained", "bc_best_step"):
        df[column] = df[column].fillna(df.bc_steps)
    return df


def stored_interventions(root: str | Path, env: str | None = None) -> pd.DataFrame:
    """The ``interventions`` rows; ``prior`` names a disc run's q(G) (``disc:categorical-w100-l0.5``),
    because runs with different q(G) are different studies and never pool; nor do searches over different
    hypotheses (``suspects``: "" every graph, rows from before suspects could be named) or under different answer
    rules (``query_answer``)."""
    df = read_table("interventions", Path(root) / "interventions", extra={**RECORDED, "discovery": "", **SEARCHED}, env=env,
                    latest=INTERVENTIONS_KEY)
    df["prior"] = df.prior.where(df.discovery == "", df.prior + ":" + df.discovery)
    return df


def stored_refits(root: str | Path, env: str | None = None) -> pd.DataFrame:
    """The ``refits`` rows (a fresh BC on each seed's final graph, ``causalcore.studies.refit``), newest run of each
    seed and graph, protocols apart (rows from before protocols: "")."""
    return read_table("refits", Path(root) / "refits", extra={"protocol": ""}, env=env, latest=("env", "n_demos", "seed", "graph", "protocol"))


# The readers a study can run over instead of a VAE (``ccil intervene --representation``), by the ``representation``
# label its rows carry, and the frames their BC levels (``latent_references``) see: BC over Pong's objects
# (``imitator_view`` the reader's label), or the CNN on the 32x32 max-pooled frames the regions lie on.
READERS = {"objects": "pong-objects", "regions": "pong-regions"}
READER_LEVELS_VIEW = {"objects": "pong-objects", "regions": "32max"}


def study_reader(representation: str) -> str:
    """Which reader a study's rows (their ``representation``) ran over: "objects", "regions", or "" (a VAE's latents, or
    the state's own variables)."""
    return next((reader for reader, label in READERS.items() if representation.startswith(label)), "")


def study_levels(root: str | Path, refs: pd.DataFrame, env: str, demonstrator: str, n_demos: int, protocol: str = "",
                 representation: str = "", pool_size: int = 0) -> dict[str, float]:
    """``reference_levels``; over a reader (Pong's objects or regions) its own BC levels (``latent_references``), the
    CNN's on the imitator's area frames beside. ``refs``: the ``references`` rows, of studies drawn at their own size;
    a study on the first samples of longer draws (``pool_size``) has its own (``references_folder``)."""
    levels = reference_levels(pooled_references(root, env, refs, pool_size), env, demonstrator, n_demos, protocol)
    reader = study_reader(representation)
    if not reader:
        return levels
    over = reference_levels(reader_references(root, env, reader, pool_size), env, demonstrator, n_demos, protocol)
    return with_frames_levels(over, levels)


def pooled_references(root: str | Path, env: str | None, refs: pd.DataFrame, pool_size: int = 0) -> pd.DataFrame:
    """A study's ``references`` rows: ``refs`` (of the studies drawn at their own size), or for a study on the first
    samples of longer draws (``pool_size``) the rows of its own folder (``references_folder``)."""
    return stored_diagnosis(root, env, folder=references_folder("", pool_size)) if pool_size else refs


def reader_references(root: str | Path, env: str | None, reader: str, pool_size: int = 0) -> pd.DataFrame:
    """The stored BC levels of the studies over ``reader`` ("objects", "regions"): ``latent_references`` rows of its view
    (``pool_size``: of the studies on the first samples of draws that long)."""
    stored = stored_diagnosis(root, env, folder=references_folder(reader, pool_size))
    return stored[stored.imitator_view == READER_LEVELS_VIEW[reader]]


def references_folder(reader: str = "", pool_size: int = 0) -> str:
    """Where a study's BC levels are stored: for a study over a reader (``study_reader``) its own BC levels
    (``latent_references``, told apart by ``imitator_view``), else BC on the study's own states (``references``).
    A study on the first samples of longer draws (``pool_size``) keeps its own (``references_pool200000``): the
    diagnosis rows they are carry no pool size, and the same seed and size drawn another way is another dataset."""
    base = "latent_references" if reader else "references"
    return f"{base}_pool{pool_size}" if pool_size else base


def with_frames_levels(over: dict[str, float], frames: dict[str, float]) -> dict[str, float]:
    """The levels over a representation's variables, the CNN's BC levels on the frames beside them ("CNN BC original (frames)")."""
    return {**over, **{f"CNN {name} (frames)": value for name, value in frames.items() if name.startswith("BC ")}}


def reference_levels(refs: pd.DataFrame, env: str, demonstrator: str, n_demos: int, protocol: str = "") -> dict[str, float]:
    """The expert's and the two BC imitators' mean rewards on one intervention study's own pools."""
    ref = refs[(refs.env == env) & (refs.demonstrator == demonstrator) & (refs.n_demos == n_demos) & (refs.protocol == protocol)]
    levels = {"expert": float(ref.expert_reward.mean())} if len(ref) else {}
    levels.update({f"BC {s}": float(ref[ref.setting == s].reward.mean()) for s in ("original", "confounded") if (ref.setting == s).any()})
    return levels
