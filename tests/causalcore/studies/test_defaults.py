"""Per-environment defaults: one table of frozen configs, overrides checked by the configs themselves."""

import dataclasses

import pytest

from causalcore.studies import defaults


def test_a_budget_caps_episodes_and_queries():
    b = defaults.StudyBudget(episodes=20, query_counts=(5, 10, 20, 50), mix_episodes=10, dagger_queries=5000, dagger_rounds=15)
    capped = b.capped(15)
    assert (capped.episodes, capped.query_counts, capped.dagger_queries, capped.dagger_rounds) == (15, (5, 10, 15), 15, 15)
    assert b.capped(None) is b
    # As tasks take it: the budgets the environment has, lists for the counts; no key for what it lacks.
    atari = defaults.env_defaults("pong").budget.to_dict()
    assert "dagger_rounds" not in atari and atari["query_counts"] == [10, 20, 50, 100, 200, 500]


def test_overrides_replace_fields_and_are_validated():
    assert defaults.bc_config("mountaincar", {"batch_size": 8}).steps == 500  # the env's own steps stay
    assert defaults.bc_config("gym:CartPole-v1") == defaults.GENERIC.bc
    with pytest.raises(ValueError, match="BCConfig.steps must be positive"):
        defaults.bc_config("hopper", {"steps": 0})
    with pytest.raises(TypeError):
        defaults.gail_config("hopper", {"no_such_field": 1})


def test_the_defaults_are_frozen():
    with pytest.raises(dataclasses.FrozenInstanceError):
        defaults.env_defaults("hopper").n_demos = 1
    assert defaults.default_demonstrator("hopper-fs4") == "sampled" and defaults.default_demonstrator("mountaincar") == "greedy"
    assert defaults.default_demonstrator("hopper") == defaults.default_demonstrator("hopper-fs1") == "greedy"  # the default protocol's
    with pytest.raises(ValueError, match="unknown environment"):
        defaults.default_demonstrator("nope")


def test_policy_execution_config_travels_in_the_budget():
    from causalcore.search.policy_execution import PolicyExecutionConfig

    hopper, mountaincar = defaults.env_defaults("hopper-fs4").budget, defaults.env_defaults("mountaincar").budget
    assert hopper.policy_execution == PolicyExecutionConfig(sampler="thompson")
    assert hopper.capped(20).policy_execution == hopper.policy_execution  # a --budget keeps the search
    assert hopper.to_dict()["policy_execution"] == dict(
        sampler="thompson", temperature=0.5, temperature_end=None, episodes_per_graph=1, answer="mean", ridge=1.0
    )
    # Algorithm 3 as the thesis has it: no key, so the cache keys of these environments stay as they were.
    assert mountaincar.policy_execution is None and "policy_execution" not in mountaincar.to_dict()
    assert defaults.env_defaults("gym:CartPole-v1").budget.policy_execution is None


def test_query_answer_replaces_the_rule_and_keeps_the_other_settings():
    from causalcore.search.expert_query import ExpertQueryConfig

    mountaincar = defaults.study_defaults("mountaincar")["budget"]
    assert mountaincar.expert_query is None and defaults.answer_rule(mountaincar) == "argmin"
    # Naming the thesis's rule changes nothing: the budget, and so the files its hash names, are the default's.
    assert defaults.study_defaults("mountaincar", query_answer="argmin")["budget"] == mountaincar
    chosen = defaults.study_defaults("mountaincar", 20, "main-effects")["budget"]
    assert chosen.expert_query == ExpertQueryConfig(answer="main-effects") and chosen.episodes == 20
    assert defaults.answer_rule(chosen) == "main-effects" and chosen.to_dict()["expert_query"]["answer"] == "main-effects"
    # Hopper's own expert-query settings (pi_mix's action noise, the support filter) stay beside the new rule.
    hopper = defaults.study_defaults("hopper", query_answer="main-effects")["budget"].expert_query
    assert hopper == ExpertQueryConfig(action_noise=0.3, support_radius=1.0, answer="main-effects")
    assert defaults.study_defaults("hopper", query_answer="argmin")["budget"] == defaults.study_defaults("hopper")["budget"]
    with pytest.raises(ValueError, match="must be one of argmin, densest, main-effects"):
        defaults.study_defaults("hopper", query_answer="mode")


def test_over_few_candidates_hopper_plays_each_in_turn_and_answers_by_the_one_standard_error_rule():
    from causalcore.search.policy_execution import PolicyExecutionConfig

    few = PolicyExecutionConfig(sampler="cyclic", answer="simplest")
    # The default search, over the previous action's 8 subsets (--suspect previous-action, or the same three named).
    assert defaults.study_defaults("hopper")["budget"].policy_execution == few
    assert defaults.study_defaults("hopper", suspects="11,12,13")["budget"].policy_execution == few
    # Over every graph (2^14), the cyclic design cannot play each one: the thesis's Algorithm 3, and the other settings kept.
    over_all = defaults.study_defaults("hopper", suspects="all")["budget"]
    assert over_all.policy_execution is None
    assert over_all == dataclasses.replace(defaults.study_defaults("hopper")["budget"], policy_execution=None)
    # Environments without the setting keep their budget whatever the suspects.
    assert defaults.study_defaults("mountaincar", suspects="previous-action")["budget"] == defaults.study_defaults("mountaincar")["budget"]
