"""The results document's section on recorded demonstrations (``ROOT/recorded/``): the worked example's, or a user's.

Per recording (its file, content hash, variables and suspects): the diagnosis table and its verdict, the
Fig 3.3 panel, and each intervention method's answer with the variables its graph keeps, every number
read from the stored rows, each part with the command that reproduces it.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from causalcore.data.paths import safe_name
from causalcore.data.tables import read_table
from causalcore.data.variables import variables_from_spec
from causalcore.studies.defaults import bc_config, study_defaults
from causalcore.studies.diagnosis import confusion_verdict, diagnosis_summary
from flows.markdown import mean_se, table
from flows.recorded import answer_summary, diagnosis_command, intervention_command

RECORDING = ("env", "demos", "demos_file", "variables")
DIAGNOSIS_EXTRA = {"demos": "", "demos_file": "", "variables": "", "suspects": ""}
INTERVENTIONS_EXTRA = {"demos": "", "demos_file": "", "variables": "", "kept": "", "n_eval_episodes": np.nan, "expert_file": ""}
REFITS_EXTRA = {"demos": "", "demos_file": "", "variables": ""}
WORKED_EXAMPLE = ("python -m examples.braking --episodes 40 --seed 0 --out braking.parquet && ccil diagnose --env gym:examples.braking:Braking-v0 "
                  '--demos braking.parquet --variables "gap=0,speed=1,lead_speed=2,light=3" --suspect light')


def stored_recorded(root) -> tuple[pd.DataFrame, pd.DataFrame, pd.DataFrame]:
    """The newest run of each seed of each recording's diagnosis, interventions and refits."""
    diagnosed = read_table("diagnosis", root / "recorded" / "diagnosis", extra=DIAGNOSIS_EXTRA,
                           latest=("env", "setting", "n_demos", "seed", "demos", "variables", "suspects"))
    fixed = read_table("interventions", root / "recorded" / "interventions", extra=INTERVENTIONS_EXTRA,
                       latest=("env", "method", "n_demos", "seed", "demos", "variables"))
    refits = read_table("refits", root / "recorded" / "refits", extra=REFITS_EXTRA, latest=("env", "n_demos", "seed", "graph", "demos", "variables"))
    return diagnosed, fixed, refits


def recorded_section(doc) -> list[str]:
    lines = ["## Your own demonstrations: a recording, its suspects, the diagnosis and the fix (`--demos`)", ""]
    diagnosed, fixed, refits = stored_recorded(doc.root)
    if diagnosed.empty and fixed.empty:
        return lines + ["Not in this results root: the worked example (README, Your own demonstrations). "
                        f"`{WORKED_EXAMPLE} --out {doc.shown_root}` produces its diagnosis.", ""]
    keys = sorted({tuple(r) for r in pd.concat([diagnosed, fixed])[list(RECORDING)].itertuples(index=False)})
    for key in keys:
        env, sha, file, variables = key
        lines += [f"### {env}: `{file}` (SHA-256 {sha}…), variables {variables}", ""]
        lines += recording_diagnosis(doc, of_recording(diagnosed, key))
        lines += recording_interventions(doc, of_recording(fixed, key), of_recording(refits, key))
        lines += doc.figure(f"fig_3_3_{safe_name(env)}_recorded.png", f"Fig 3.3 for {env} on its recording, as its newest diagnosis run drew it")
    return lines


def of_recording(rows: pd.DataFrame, key: tuple) -> pd.DataFrame:
    """The rows of one recording (its ``RECORDING`` columns equal to ``key``)."""
    match = pd.Series(True, index=rows.index)
    for column, value in zip(RECORDING, key, strict=True):
        match &= rows[column] == value
    return rows[match]


def recording_diagnosis(doc, rows: pd.DataFrame) -> list[str]:
    lines = []
    for suspects, part in sorted(rows.groupby("suspects")):
        env, first = part.env.iloc[0], part.iloc[0]
        lines += [f"#### Diagnosis, suspects: {suspects}", ""]
        names = variables_from_spec(first.variables)
        lines += doc.code(diagnosis_command(env, first.demos_file, names, suspects.split(","), sorted(int(n) for n in part.n_demos.unique()),
                                            int(part.seed.max()) + 1, int(part.n_eval_episodes.max()), bc_config(env), doc.shown_root))
        summary = diagnosis_summary(part)
        body = [[r.setting, f"{int(r.n_demos):,}", str(int(r.n_seeds)), mean_se(r.train_loss_mean, r.train_loss_se, ".3g", ".2g"),
                 mean_se(r.test_loss_mean, r.test_loss_se, ".3g", ".2g"), mean_se(r.reward_mean, r.reward_se, ".1f")]
                for r in summary.sort_values(["setting", "n_demos"]).itertuples()]
        lines += ["Original: every variable but the suspects; confounded: every variable, as recorded.", ""]
        lines += table(["setting", "samples", "seeds", "train loss", "held-out loss", "reward"], body, "lrrrrr")
        verdict = confusion_verdict(summary)
        body = [[f"{int(v.n_demos):,}", mean_se(v.reward_gap, v.gap_se, ".1f"), "yes" if v.confused else "no",
                 "no worse" if v.test_loss_no_worse else "worse"] for v in verdict.itertuples()]
        lines += table(["samples", "reward gap (original − confounded)", "confused", "confounded held-out loss"], body, "rrll")
    return lines


def recording_interventions(doc, rows: pd.DataFrame, refits: pd.DataFrame) -> list[str]:
    if rows.empty:
        return []
    env, first = rows.env.iloc[0], rows.iloc[0]
    names = variables_from_spec(first.variables)
    methods = sorted(rows.method.unique())
    searched = rows[rows.method == "policy-execution"]
    budget = int(searched.n_episodes.max()) if len(searched) else None
    command = intervention_command(env, first.demos_file, names, methods, int(rows.seed.max()) + 1,
                                   None if budget == study_defaults(env)["budget"].episodes else budget, int(rows.n_demos.max()),
                                   int(rows.n_eval_episodes.max()), first.expert_file or None, doc.shown_root)
    answers = answer_summary(rows, refits)
    body = [[r.method, str(r.budget), str(int(r.n_seeds)), mean_se(r.reward_mean, r.reward_se, ".1f"),
             "—" if np.isnan(r.refit_mean) else mean_se(r.refit_mean, r.refit_se, ".1f"), r.kept] for r in answers.itertuples()]
    return ["#### The fix: the graph-conditional policy over these variables", "", *doc.code(command),
            "Each method's answer at its final budget (episodes for policy execution, none for dropout): the graph-conditional "
            "policy's reward acting with it, a fresh BC's on the variables it keeps (the refit, the imitator to keep), and those "
            "variables, with the number of seeds that chose them.", "",
            *table(["method", "budget", "seeds", "reward", "refit reward", "variables kept (seeds)"], body, "lrrrrl")]
