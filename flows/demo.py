"""The demo (what `make demo` runs): MountainCar's causal confusion, and its fix, in one flow run.

Two subflows on the same expert and results root: the diagnosis sweep (Fig 3.3:
the confounded imitator predicts the expert better and acts worse) and the
intervention study (chapter 4: the graph-conditional policy and targeted
intervention recover the original imitator's reward).
"""

from __future__ import annotations

from prefect import flow

from flows.diagnosis import diagnosis_flow
from flows.intervention import intervention_flow
from flows.runners import make_task_runner

# The demo's protocol (docs/protocols.md says why).
DIAGNOSIS = dict(env="mountaincar", sizes=[100, 300, 1000, 3000], seeds=7, start="standard", n_eval_episodes=50)
INTERVENTION = dict(env="mountaincar", methods=["dropout", "true-graph", "policy-execution", "expert-query", "dagger"], seeds=5, n_eval_episodes=20)


@flow(name="demo", flow_run_name="demo-mountaincar", log_prints=True)
def demo_flow(
    out: str = "results",
    experts: str | None = None,
    task_runner: str = "threads",
    diagnosis: dict | None = None,
    intervention: dict | None = None,
) -> dict:
    """Diagnose causal confusion on MountainCar, then fix it by targeted intervention.

    ``task_runner`` names the subflows' runner (flows.runners: a subflow does not inherit its
    parent's); ``diagnosis`` and ``intervention`` override the demo's protocol (tests use tiny budgets).
    """
    diagnose = diagnosis_flow.with_options(task_runner=make_task_runner(task_runner))
    diagnosed = diagnose(**{**DIAGNOSIS, **(diagnosis or {})}, out=out, experts=experts)
    intervene = intervention_flow.with_options(task_runner=make_task_runner(task_runner))
    intervened = intervene(**{**INTERVENTION, **(intervention or {})}, out=out, experts=experts)
    return {"diagnosis": diagnosed, "intervention": intervened}
