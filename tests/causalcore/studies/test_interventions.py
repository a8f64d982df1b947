import numpy as np
import pandas as pd
import torch

from causalcore.studies.curves import budget_to_reach, curves, normalized
from causalcore.studies.interventions import StudyContext


def test_normalized_score_ends():
    assert normalized(-200.0, -200.0, -100.0) == 0.0
    assert normalized(-100.0, -200.0, -100.0) == 1.0
    assert normalized(-150.0, -200.0, -100.0) == 0.5


def test_rows_carry_graph_and_hamming_to_the_truth():
    ctx = StudyContext(env="mountaincar", seed=3, n_demos=100)
    row = ctx.row("policy-execution", 4, 0, -120.0, np.array([1, 1, 1], dtype=np.int8))
    assert row["graph"] == "111" and row["graph_hamming"] == 1  # the previous action is the nuisance
    assert ctx.row("dagger", 1, 200, -110.0, None)["graph_hamming"] == -1


def _rows():
    # Two seeds, policy execution after 0, 1, 2 episodes; rewards chosen so means are easy by hand.
    rows = []
    for seed, rewards, graphs in [(0, [-200, -150, -100], ["000", "110", "110"]), (1, [-200, -100, -100], ["000", "111", "110"])]:
        for i, (r, g) in enumerate(zip(rewards, graphs, strict=True)):
            rows.append(dict(env="mountaincar", method="policy-execution", prior="uniform", seed=seed, n_demos=10, n_episodes=i,
                             n_queries=0, reward=float(r), graph=g, graph_hamming=0 if g == "110" else 1))
    return pd.DataFrame(rows)


def test_curves_and_budget_to_reach_by_hand():
    curve = curves(_rows(), random=-200.0, expert=-100.0)
    pe = curve.set_index("budget")
    # Budget 1: rewards -150 and -100 -> mean -125, normalized 0.75, s.e. = std([-150,-100], ddof=1)/sqrt(2) = 25.
    assert pe.loc[1, "reward_mean"] == -125.0 and pe.loc[1, "normalized_mean"] == 0.75
    assert np.isclose(pe.loc[1, "reward_se"], 25.0)
    assert pe.loc[1, "true_graph"] == 0.5 and pe.loc[2, "true_graph"] == 1.0
    # 0.7 is reached at budget 1 by the score, but only at 2 with every seed on the true graph.
    assert budget_to_reach(curve, "policy-execution", 0.7) == 2.0
    assert np.isnan(budget_to_reach(curve, "policy-execution", 1.1))


def test_dagger_points_average_rounds_across_seeds():
    rows = pd.DataFrame(
        [
            dict(env="mountaincar", method="dagger", prior="uniform", seed=s, n_demos=10, n_episodes=r, n_queries=q,
                 reward=rew, graph="", graph_hamming=-1)
            for s, r, q, rew in [(0, 0, 0, -200.0), (1, 0, 0, -180.0), (0, 1, 150, -120.0), (1, 1, 110, -100.0)]
        ]
    )
    curve = curves(rows, random=-200.0, expert=-100.0).set_index("budget")
    # Round 1: queries 150 and 110 -> placed at 130, reward mean -110 over both seeds.
    assert list(curve.index) == [0.0, 130.0]
    assert curve.loc[130.0, "n_seeds"] == 2 and curve.loc[130.0, "reward_mean"] == -110.0


class _PlantedMountainCarPolicy(torch.nn.Module):
    """Pumps energy (push along the velocity) unless the previous action is a cause; then always pushes left."""

    n_vars = 3
    discrete = True

    def forward(self, x, graph):
        pump = torch.where(x[..., 1] > 0, 2, 0)  # [B]
        action = torch.where(torch.as_tensor(graph)[..., 2] > 0, torch.zeros_like(pump), pump)
        return torch.nn.functional.one_hot(action, 3).float()  # [B, 3] logits


def test_true_graph_row_is_what_finding_the_graph_gives():
    from causalcore.studies.methods import dropout_rows, true_graph_rows

    ctx = StudyContext(env="mountaincar", seed=0, n_demos=10, n_eval_episodes=2)
    model = _PlantedMountainCarPolicy()
    (truth,) = true_graph_rows(ctx, model)
    (dropout,) = dropout_rows(ctx, model)
    assert truth["method"] == "true-graph" and truth["graph"] == "110" and truth["graph_hamming"] == 0
    assert truth["n_episodes"] == 0 and truth["n_queries"] == 0
    # Pumping energy reaches the flag in about 100-120 steps; always pushing left never does (-200).
    assert -130.0 < truth["reward"] < -80.0 and dropout["reward"] == -200.0


def test_paired_by_prior_keeps_the_seeds_both_priors_ran():
    from causalcore.studies.curves import paired_by_prior

    def row(method, prior, seed, n_demos=10):
        return dict(env="hopper", method=method, prior=prior, seed=seed, n_demos=n_demos, n_episodes=0, n_queries=0,
                    reward=1.0, graph="1", graph_hamming=0)

    rows = pd.DataFrame(
        [row("policy-execution", "uniform", s) for s in range(10)]
        + [row("policy-execution", "disc", s) for s in (3, 4, 5, 11)]
        + [row("expert-query", "uniform", s) for s in range(5)]  # never run with disc: dropped
        + [row("dropout", p, 0) for p in ("uniform", "disc")]  # not a search: dropped
        + [row("policy-execution", "uniform", 3, n_demos=99)]  # another study size, no disc rows: dropped
    )
    paired = paired_by_prior(rows)
    assert set(paired.method) == {"policy-execution"} and set(paired.n_demos) == {10}
    assert sorted(paired[paired.prior == "uniform"].seed) == [3, 4, 5]
    assert sorted(paired[paired.prior == "disc"].seed) == [3, 4, 5]
    assert paired_by_prior(rows[rows.prior == "uniform"]).empty


def test_curve_points_average_every_seed_of_the_method():
    # Expert query with a support filter: both seeds answer at 10 and 500 queries; seed 0 then ran out of
    # candidate states at 535 and seed 1 at 731. Points reached by one seed alone are left out.
    rows = pd.DataFrame([
        dict(env="hopper", method="expert-query", prior="uniform", seed=s, n_demos=10, n_episodes=20, n_queries=q,
             reward=r, graph="1", graph_hamming=0)
        for s, q, r in [(0, 10, 100.0), (1, 10, 200.0), (0, 500, 300.0), (1, 500, 500.0), (0, 535, 900.0), (1, 731, 50.0)]
    ])
    curve = curves(rows, random=0.0, expert=1000.0).set_index("budget")
    assert list(curve.index) == [10.0, 500.0]
    assert (curve.n_seeds == 2).all() and curve.loc[500.0, "reward_mean"] == 400.0


def test_dagger_rounds_that_only_some_seeds_reached_are_left_out():
    # The query budget ended seed 1's rounds after round 1; seed 0 ran a round 2.
    rows = pd.DataFrame([
        dict(env="hopper", method="dagger", prior="uniform", seed=s, n_demos=10, n_episodes=r, n_queries=q, reward=rew,
             graph="", graph_hamming=-1)
        for s, r, q, rew in [(0, 0, 0, 10.0), (1, 0, 0, 20.0), (0, 1, 150, 30.0), (1, 1, 110, 50.0), (0, 2, 200, 90.0)]
    ])
    curve = curves(rows, random=0.0, expert=100.0).set_index("budget")
    assert list(curve.index) == [0.0, 130.0] and curve.loc[130.0, "reward_mean"] == 40.0
