"""The method registry: the study, the CLI and the comparison read their methods from one place."""

import subprocess
import sys

import pytest

from causalcore.studies import methods
from causalcore.studies.comparison import METHODS as COMPARISON


def test_the_comparison_lists_the_references_then_every_registered_method_in_order():
    labels = [row.label for row in COMPARISON]
    assert labels == [
        "expert", "BC original", "BC confounded", "dropout", "true graph (target)", "DAgger", "GAIL original",
        "GAIL confounded", "policy execution (unif)", "policy execution (disc)", "policy execution, refits (unif)", "expert query (unif)",
        "expert query (disc)",
    ]
    registered = {row.method for m in methods.REGISTRY for row in m.comparison}
    assert registered == {t for m in methods.REGISTRY for t in m.written_as}


def test_budget_kinds_follow_from_the_registry():
    assert set(methods.NO_BUDGET) == {"dropout", "true-graph"}
    assert set(methods.EPISODE_BUDGET) == {"policy-execution", "policy-execution-refits", "gail-original", "gail-confounded"}
    assert set(methods.POLICY_ANSWERS) == {"dagger", "gail-original", "gail-confounded"}
    assert "gail" in methods.METHODS and "gail" not in methods.DEFAULT_METHODS
    assert set(methods.LATENT_METHODS) == {"policy-execution", "expert-query", "dropout"}
    # a BC refitted per candidate and seed: not in "all", not over latents
    assert methods.REFIT_METHODS == ("policy-execution-refits",) and "policy-execution-refits" not in methods.DEFAULT_METHODS


def test_unknown_methods_and_missing_inputs_are_named():
    with pytest.raises(ValueError, match="unknown method 'nope'; expected one of"):
        methods.method("nope")
    with pytest.raises(ValueError, match="its own task"):
        methods.method_rows("gail", None, None)
    inputs = methods.MethodInputs(model=None, budget={}, bc=None)
    with pytest.raises(ValueError, match="needs the expert"):
        methods.method_rows("expert-query", None, inputs)
    with pytest.raises(ValueError, match="acts with a refit per candidate graph"):
        methods.method_rows("policy-execution-refits", None, inputs)


def test_the_cli_describes_every_registered_method_without_loading_the_algorithms():
    code = "import sys, causalcore.studies.methods as m; print(m.methods_help()); print('torch' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.splitlines()
    assert out[-1] == "False", "the registry must stay light: the CLI reads it to parse --method"
    for m in methods.REGISTRY:
        assert f"{m.name}: {m.help}" in out[0]
