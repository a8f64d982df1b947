"""The comparison table by hand: final budgets, mean ± s.e. over seeds, modal graphs, missing rows."""

import math

import numpy as np
import pandas as pd

from causalcore.data.tables import SCHEMAS
from causalcore.studies.comparison import METHODS, comparison_rows, comparison_table, markdown_table


def _row(method, seed, n_episodes, n_queries, reward, graph="", hamming=-1, prior="uniform", n_demos=100, **extra):
    return dict(env="mountaincar", method=method, prior=prior, seed=seed, n_demos=n_demos, n_episodes=n_episodes,
                n_queries=n_queries, reward=float(reward), graph=graph, graph_hamming=hamming, **extra)


def _interventions():
    rows = []
    # Policy execution: seed 0 ends on the true graph, seed 1 on all-ones; a third seed agrees with seed 0.
    for seed, final in [(0, ("110", 0, -110)), (1, ("111", 1, -150)), (2, ("110", 0, -130))]:
        rows.append(_row("policy-execution", seed, 0, 0, -200, "000", 2))
        rows.append(_row("policy-execution", seed, 5, 0, final[2], final[0], final[1]))
    rows.append(_row("dagger", 0, 10, 500, -120))
    rows.append(_row("dagger", 0, 5, 250, -180))  # an earlier round: not the final budget
    rows.append(_row("dagger", 1, 10, 400, -130))  # the same rounds, fewer queries: still final
    rows.append(_row("dropout", 0, 0, 0, -190, "111", 1))
    rows.append(_row("true-graph", 0, 0, 0, -112, "110", 0))
    for seed, (eps, reward) in enumerate([(900, -120.0), (1100, -140.0)]):  # GAIL: episode counts differ by seed
        rows.append(_row("gail-original", seed, 0, 0, -200, prior="none", n_steps=0))
        rows.append(_row("gail-original", seed, eps, 0, reward, prior="none", n_steps=200_000))
    rows.append(_row("policy-execution", 0, 50, 0, -100, "110", 0, n_demos=999))  # another study size: ignored
    df = pd.DataFrame(rows)
    return df


def _bc():
    rows = []
    for setting, rewards in [("original", [-120.0, -124.0]), ("confounded", [-170.0, -180.0])]:
        for seed, r in enumerate(rewards):
            rows.append(dict(env="mountaincar", setting=setting, n_demos=100, seed=seed, train_loss=0.1, test_loss=0.2,
                             reward=r, reward_std=5.0, expert_reward=-115.0, n_eval_episodes=20, start="standard"))
    return pd.DataFrame(rows)


def test_every_method_in_order_with_missing_as_missing():
    empty = pd.DataFrame(columns=SCHEMAS["diagnosis"].names)
    table = comparison_table("mountaincar", _interventions(), _bc(), empty).set_index("method")
    assert list(table.index) == [m.label for m in METHODS]
    assert list(table.columns) == [c for c in SCHEMAS["comparison"].names if c != "method"]
    missing = ["GAIL confounded", "policy execution (disc)", "policy execution, refits (unif)", "expert query (unif)", "expert query (disc)"]
    assert (table.loc[missing, "status"] == "missing").all()
    assert table.loc[missing, ["reward_mean", "reward_se", "n_episodes", "n_queries"]].isna().all().all()
    assert (table.loc[missing, "n_seeds"] == 0).all()
    assert (table.drop(index=missing).status == "ok").all()
    assert (table.n_demos == 100).all()  # the study's size: the most common among interventions rows


def test_rewards_costs_and_graphs_at_the_final_budget():
    empty = pd.DataFrame(columns=SCHEMAS["diagnosis"].names)
    t = comparison_table("mountaincar", _interventions(), _bc(), empty).set_index("method")
    pe = t.loc["policy execution (unif)"]
    assert pe.n_seeds == 3 and pe.budget == 5 and pe.n_episodes == 5 and pe.n_queries == 0
    assert math.isclose(pe.reward_mean, -130.0)
    assert math.isclose(pe.reward_se, np.std([-110, -150, -130], ddof=1) / np.sqrt(3))
    assert pe.graph == "110" and pe.graph_hamming == 0 and math.isclose(pe.true_graph, 2 / 3)
    dagger = t.loc["DAgger"]
    assert dagger.n_seeds == 2 and dagger.budget == 10 and dagger.budget_unit == "rounds"
    assert dagger.reward_mean == -125.0 and dagger.n_queries == 450 and dagger.n_episodes == 10
    assert pd.isna(dagger.graph)  # DAgger answers with a policy, not a graph
    gail = t.loc["GAIL original"]
    assert gail.budget == 200_000 and gail.n_steps == 200_000 and gail.n_episodes == 1000 and gail.reward_mean == -130.0
    assert t.loc["dropout", "graph"] == "111"
    assert t.loc["true graph (target)", "graph"] == "110" and t.loc["true graph (target)", "reward_mean"] == -112.0
    bc = t.loc["BC original"]
    assert bc.source == "references" and bc.reward_mean == -122.0 and bc.n_episodes == 0 and bc.n_queries == 0
    assert t.loc["expert", "reward_mean"] == -115.0 and pd.isna(t.loc["expert", "n_episodes"])


def test_bc_falls_back_to_the_diagnosis_table():
    empty_refs = pd.DataFrame(columns=SCHEMAS["diagnosis"].names)
    t = comparison_table("mountaincar", _interventions(), empty_refs, _bc()).set_index("method")
    assert t.loc["BC confounded", "source"] == "diagnosis" and t.loc["BC confounded", "reward_mean"] == -175.0


def test_nothing_at_all_is_all_missing():
    empty_i = pd.DataFrame(columns=SCHEMAS["interventions"].names)
    empty_d = pd.DataFrame(columns=SCHEMAS["diagnosis"].names)
    table = comparison_table("hopper", empty_i, empty_d, empty_d)
    assert (table.status == "missing").all() and table.reward_mean.isna().all()
    text = markdown_table(table)
    assert text.count("missing") == len(METHODS) and " 0.0 " not in text


def test_markdown_and_rows_round_trip_nulls():
    empty = pd.DataFrame(columns=SCHEMAS["diagnosis"].names)
    table = comparison_table("mountaincar", _interventions(), _bc(), empty)
    text = markdown_table(table)
    assert "| policy execution (unif) | 3 | -130.0 ± 11.5 | — | — | 5 episodes | 5 | — | 0 | `110` (hamming 0) | 67% |" in text
    assert "| expert query (unif) | 0 | missing |" in text
    rows = comparison_rows(table)
    assert rows[-1]["reward_mean"] is None and rows[-1]["status"] == "missing"
    import pyarrow as pa

    pa.Table.from_pylist(rows, schema=SCHEMAS["comparison"])  # the schema accepts them as they are


def _refits(graphs_rewards):
    return pd.DataFrame([dict(env="mountaincar", seed=s, n_demos=100, graph=g, graph_hamming=0, reward=r, train_loss=0.1)
                         for s, g, r in graphs_rewards])


def test_a_graph_answer_shows_the_refit_of_each_seeds_own_final_graph():
    # Policy execution ends on 110, 111, 110 (seeds 0-2); the refits of those graphs, and a decoy
    # refit of seed 1's other graph, which must not be used.
    refits = _refits([(0, "110", -105.0), (1, "111", -160.0), (1, "110", -999.0), (2, "110", -115.0)])
    empty = pd.DataFrame(columns=SCHEMAS["diagnosis"].names)
    t = comparison_table("mountaincar", _interventions(), _bc(), empty, refits=refits).set_index("method")
    pe = t.loc["policy execution (unif)"]
    assert math.isclose(pe.refit_reward_mean, (-105 - 160 - 115) / 3)
    assert math.isclose(pe.refit_reward_se, np.std([-105, -160, -115], ddof=1) / np.sqrt(3))
    assert math.isclose(pe.reward_mean, -130.0)  # the shared network's reward stays the reward
    assert t.loc["true graph (target)", "refit_reward_mean"] == -105.0  # seed 0's 110
    assert pd.isna(t.loc["dropout", "refit_reward_mean"])  # seed 0's 111 was not refitted: missing, not a number
    assert pd.isna(t.loc["DAgger", "refit_reward_mean"])  # a policy answer has no graph to refit
    assert "| policy execution (unif) | 3 | -130.0 ± 11.5 | -126.7 ± 16.9 | — | 5 episodes |" in markdown_table(t.reset_index())


def test_latent_graphs_have_no_hamming_distance():
    """Over Atari latents graph_hamming is missing (no true graph): the table says so instead of inventing one."""
    rows = pd.DataFrame([
        dict(_row("policy-execution", s, 3, 0, r, "0110", None), env="pong") for s, r in [(0, -20.0), (1, -18.0)]
    ])
    empty = pd.DataFrame(columns=SCHEMAS["diagnosis"].names)
    t = comparison_table("pong", rows, empty, empty).set_index("method")
    pe = t.loc["policy execution (unif)"]
    assert pe.graph == "0110" and pd.isna(pe.graph_hamming) and pd.isna(pe.true_graph)
    assert "`0110` (no true graph)" in markdown_table(t.reset_index())


def test_a_method_over_fewer_seeds_is_set_beside_the_bc_references_of_its_own_seeds():
    """A partial run: BC rows for seeds 0-3, expert query for seeds 0-1 only. Beside the method the table gives BC
    over seeds 0 and 1 (paired), while the BC lines keep all four seeds and say so."""
    bc = []
    for setting, rewards in [("original", [100.0, 200.0, 900.0, 1000.0]), ("confounded", [50.0, 70.0, 400.0, 600.0])]:
        for seed, r in enumerate(rewards):
            bc.append(dict(env="hopper", setting=setting, n_demos=100, seed=seed, train_loss=0.1, test_loss=0.2, reward=r,
                           reward_std=5.0, expert_reward=2000.0, n_eval_episodes=10, start="standard"))
    rows = pd.DataFrame([dict(_row("expert-query", s, 10, 500, r, "110", 0), env="hopper") for s, r in [(0, 150.0), (1, 170.0)]]
                        + [dict(_row("dropout", s, 0, 0, r, "111", 1), env="hopper") for s, r in [(0, 1.0), (1, 2.0), (2, 3.0)]])
    empty = pd.DataFrame(columns=SCHEMAS["diagnosis"].names)
    t = comparison_table("hopper", rows, pd.DataFrame(bc), empty).set_index("method")
    eq = t.loc["expert query (unif)"]
    assert eq.n_seeds == 2 and eq.bc_original_paired == 150.0 and eq.bc_confounded_paired == 60.0
    assert t.loc["dropout", "bc_original_paired"] == 400.0  # seeds 0-2: (100 + 200 + 900) / 3
    assert t.loc["BC original", "n_seeds"] == 4 and t.loc["BC original", "reward_mean"] == 550.0
    assert pd.isna(t.loc["policy execution (unif)", "bc_original_paired"])  # no rows: missing
    assert "| expert query (unif) | 2 | 160.0 ± 10.0 | — | 150.0 / 60.0 | 500 queries |" in markdown_table(t.reset_index())


def test_paired_bc_is_missing_where_a_seed_of_the_method_has_no_bc_row():
    rows = _interventions()
    bc = _bc()  # seeds 0 and 1; policy execution ran seeds 0-2
    t = comparison_table("mountaincar", rows, bc, pd.DataFrame(columns=SCHEMAS["diagnosis"].names)).set_index("method")
    assert pd.isna(t.loc["policy execution (unif)", "bc_original_paired"])
    assert t.loc["DAgger", "bc_original_paired"] == -122.0  # seeds 0 and 1


def test_expert_query_that_ran_out_of_candidate_states_counts_each_seeds_final_answer():
    # The support filter left seed 0 with 535 candidate states and seed 1 with 731: their last rows
    # (asked for 1,000) stop there. The final budget is each seed's own last row, not seed 1's alone.
    rows = [_row("expert-query", 0, 20, 500, -150, "111", 1), _row("expert-query", 0, 20, 535, -120, "110", 0),
            _row("expert-query", 1, 20, 500, -160, "111", 1), _row("expert-query", 1, 20, 731, -140, "110", 0)]
    empty = pd.DataFrame(columns=SCHEMAS["diagnosis"].names)
    eq = comparison_table("mountaincar", pd.DataFrame(rows), _bc(), empty).set_index("method").loc["expert query (unif)"]
    assert eq.n_seeds == 2 and math.isclose(eq.reward_mean, -130.0)
    assert math.isclose(eq.budget, (535 + 731) / 2) and math.isclose(eq.n_queries, (535 + 731) / 2)
    assert eq.graph == "110" and eq.true_graph == 1.0
