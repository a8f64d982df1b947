"""The rows task of a study on a user's recorded demonstrations: one method's rows for one seed, from the registry.

Apart from the fits (``tasks.recorded``): this file reaches the method registry and the study's budget, theirs does not.
"""

from __future__ import annotations

import pyarrow as pa
from prefect import task

from causalcore.data.experts import load_model_file
from causalcore.data.tables import write_rows
from causalcore.data.variables import parse_variables
from causalcore.imitation.bc import BCConfig
from causalcore.imitation.serialize import load_policy
from causalcore.studies import methods
from causalcore.studies.defaults import StudyBudget
from causalcore.studies.diagnosis import n_action_outputs
from causalcore.studies.interventions import StudyContext
from tasks.cache import cached
from tasks.recorded import kept_text, read_checked

# Beside the interventions schema: which file, which variables, which expert.
INTERVENTIONS_EXTRA = {"demonstrator": pa.string(), "discovery": pa.string(), "demos": pa.string(), "demos_file": pa.string(),
                       "variables": pa.string(), "kept": pa.string(), "n_eval_episodes": pa.int64(), "expert_file": pa.string()}


@task(name="intervene-recorded", task_run_name="{method}-recorded-seed{seed}", **cached("row_path"))
def recorded_intervention_rows(
    env: str, method: str, seed: int, n_demos: int, policy: dict, demos_path: str, *, demos_sha: str, env_source: str, variables: str,
    expert_path: str | None, expert_sha: str | None, budget: StudyBudget, bc: BCConfig, n_eval_episodes: int, row_path: str,
) -> list[dict]:
    """One method's rows for one seed, written to ``row_path``; each names the variables its graph keeps."""
    demos = read_checked(demos_path, env, demos_sha)
    names = parse_variables(variables, demos.obs.shape[1])
    spec = methods.method(method)
    ctx = StudyContext(env=env, seed=seed, n_demos=n_demos, n_eval_episodes=n_eval_episodes, prior="uniform", recorded=True)
    inputs = methods.MethodInputs(
        model=load_policy(policy["model_path"]), budget=budget, bc=bc,
        expert_act=load_model_file(expert_path, env).act if spec.needs_expert else None,
        demos=demos.part(False, n_demos) if spec.wants_demos(budget) else None, n_actions=n_action_outputs(demos, env),
    )
    rows = [{**row, "demonstrator": "recorded", "discovery": "", "demos": demos_sha[:12], "demos_file": demos_path, "variables": names.spec(),
             "kept": kept_text(names, row["graph"]), "n_eval_episodes": n_eval_episodes, "expert_file": expert_path or ""}
            for row in methods.method_rows(method, ctx, inputs)]
    write_rows("interventions", rows, row_path, extra=INTERVENTIONS_EXTRA)
    return rows
