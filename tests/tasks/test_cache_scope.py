"""What the training tasks' cache keys cover: the library they compute with, not the study's registry, defaults or figures.

A task's key holds a digest of every causalcore module its file reaches (``tasks.cache.covered_modules``):
were the graph-conditional policy's file to reach the method registry, a comment edited there would
retrain every stored network. The tasks are taken from the flow that runs them, wherever they live.
"""

import importlib.util

import pytest

import flows.intervention as flow
import flows.recorded as recorded_flow
from tasks.cache import covered_modules

# Study-level code: which methods exist, their defaults, the comparison table, the figures. No network is computed from it.
STUDY_LEVEL = ("causalcore.studies.methods", "causalcore.studies.defaults", "causalcore.studies.comparison", "causalcore.plots")


def covered_by(task) -> frozenset[str]:
    """The library modules the key of ``task`` covers: those its file reaches."""
    return covered_modules(importlib.util.find_spec(task.fn.__module__).origin)


def study_level(modules: frozenset[str]) -> set[str]:
    return {m for m in modules if any(m == s or m.startswith(s + ".") for s in STUDY_LEVEL)}


# Each training task, and a library module it computes with (its key must cover that one).
COMPUTES_WITH = {
    "train_graph_policy": "causalcore.imitation.bc",
    "fit_discovery": "causalcore.search.discovery",
    "refit_graph_policy": "causalcore.studies.refit",
    "random_return": "causalcore.data.expert_score",
}
# The same on a user's recorded demonstrations (flows.recorded).
RECORDED_COMPUTES_WITH = {
    "clone_and_score_recorded_task": "causalcore.studies.recorded",
    "train_recorded_graph_policy": "causalcore.imitation.bc",
    "refit_recorded_graph": "causalcore.studies.refit",
}


@pytest.mark.parametrize(("runs", "name", "used"), [(flow, n, m) for n, m in sorted(COMPUTES_WITH.items())]
                         + [(recorded_flow, n, m) for n, m in sorted(RECORDED_COMPUTES_WITH.items())])
def test_the_training_tasks_keys_leave_out_the_registry_defaults_and_plots(runs, name, used):
    modules = covered_by(getattr(runs, name))
    assert used in modules
    assert study_level(modules) == set(), f"{name}'s key covers study-level modules"


@pytest.mark.parametrize("name", ["fit_vae", "encode_demos", "probe_vae"])
def test_the_vae_tasks_keys_leave_out_the_registry(name):
    # Their files draw figures (causalcore.plots), which no longer read the method registry.
    modules = covered_by(getattr(flow, name))
    assert "causalcore.representation.vae" in modules
    assert {"causalcore.studies.methods", "causalcore.studies.defaults"} & modules == set()


def test_the_rows_tasks_still_cover_the_registry():
    # The walk sees the registry where a task does use it (the tests above could not pass by seeing nothing).
    assert "causalcore.studies.methods" in covered_by(flow.intervention_rows)
    assert "causalcore.studies.methods" in covered_by(recorded_flow.recorded_intervention_rows)


# The searches: Algorithms 1-3 and their models. A refit is a plain BC on a graph's columns; no search computes it.
SEARCHES = ("causalcore.search.policy_execution", "causalcore.search.linear_model", "causalcore.search.expert_query",
            "causalcore.search.parsimony")


def test_the_refit_task_key_leaves_out_the_searches():
    # Before, it reached them through StudyContext and ActFor: a change to a search's sampler refitted every candidate.
    assert set(SEARCHES) & covered_by(flow.refit_graph_policy) == set()
    assert set(SEARCHES) <= covered_by(flow.intervention_rows)
