"""Policy execution over Hopper's previous-action suspects, on returns measured there (issue 16, item 2).

The bandit (``causalcore.search.bandits.MeasuredBandit``) replays, per seed of the study, the 20
evaluation returns of a BC refitted on each of the 8 candidate graphs (``bench/hopper_pe_refits.py
--export``, 8,000 samples, the thesis's protocol). Its target is the graph the one-standard-error
rule names from exact means. On 9 of the 10 seeds that is the true graph (all three suspects
dropped); on seed 0 the true graph's refit falls (4083 against 6558) and the target keeps one.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from causalcore.search.bandits import MeasuredBandit
from causalcore.search.graphs import to_bits
from causalcore.search.parsimony import SIMPLEST_MARGIN
from causalcore.search.policy_execution import PolicyExecutionConfig, policy_execution_search

MEASURED = Path(__file__).parent / "data" / "hopper_refit_returns.json"
BUDGET = 50  # the study's episodes
CYCLIC_SIMPLEST = PolicyExecutionConfig(sampler="cyclic", answer="simplest")


def bandits() -> dict[int, MeasuredBandit]:
    table = json.loads(MEASURED.read_text())["returns"]
    return {int(seed): MeasuredBandit({bits: tuple(r) for bits, r in returns.items()}) for seed, returns in table.items()}


def hits(config: PolicyExecutionConfig | None, runs_per_seed: int = 2) -> tuple[int, int, int]:
    """(answers equal to the target, answers dropping every suspect, runs) over every seed's bandit."""
    on_target = dropped = runs = 0
    for seed, bandit in bandits().items():
        target = bandit.target(SIMPLEST_MARGIN)
        for run in range(runs_per_seed):
            history = policy_execution_search(bandit.episode_return(1000 * run + seed), bandit.n_vars, BUDGET,
                                              np.random.default_rng(1000 * run + seed), config=config)
            on_target += to_bits(history.best_graph) == target
            dropped += not history.best_graph.any()
            runs += 1
    return on_target, dropped, runs


def test_the_measured_targets():
    targets = {seed: b.target(SIMPLEST_MARGIN) for seed, b in bandits().items()}
    assert len(targets) == 10
    assert sum(t == "000" for t in targets.values()) == 9, targets
    assert targets[0] != "000"


def test_cyclic_design_with_the_simplest_answer_names_the_target_in_18_of_20_runs():
    on_target, dropped, runs = hits(CYCLIC_SIMPLEST)
    assert runs == 20
    assert on_target >= 18, f"on target in {on_target} of {runs} runs"
    assert dropped >= 16, f"every suspect dropped in {dropped} of {runs} runs"


def test_algorithm_3_misses_the_target_on_the_same_bandit():
    # The thesis's sampler and answer (the sign of each bit's effect in the linear model) on the same episodes.
    on_target, _, runs = hits(None)
    assert on_target < 18, f"Algorithm 3 on target in {on_target} of {runs} runs"
