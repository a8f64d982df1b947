"""The intervention study's rows as curves: reward and normalized score per method and budget, over seeds.

The score's zero, R_random of a study seed, is ``causalcore.studies.random_level``'s.
"""

from __future__ import annotations

import numpy as np

from causalcore.data.expert_score import normalized
from causalcore.studies.methods import EPISODE_BUDGET, POLICY_ANSWERS


def curves(rows, random: float, expert: float):
    """Mean ± standard error over seeds of reward and normalized score, per method and budget.

    The budget axis is ``n_episodes`` for policy execution, environment steps
    (``n_steps``) for GAIL and ``n_queries`` otherwise; ``true_graph`` is the fraction of seeds whose answer is the true graph.
    """
    import pandas as pd

    from causalcore.studies.statistics import standard_error

    df = rows.copy()
    df["budget"] = np.where(df.method.isin(EPISODE_BUDGET), df.n_episodes, df.n_queries)
    if "n_steps" in df:  # GAIL checkpoints at environment steps; its episode counts differ by seed
        gail = df.method.str.startswith("gail") & df.n_steps.notna()
        df.loc[gail, "budget"] = df.n_steps[gail]
    df["normalized"] = normalized(df.reward, random, expert)
    # Over Atari latents there is no true graph: graph_hamming is missing and so is true_graph.
    # DAgger and GAIL answer with a policy, not a graph (graph_hamming -1): missing too.
    df["true_graph"] = (df.graph_hamming == 0).astype(float).where(df.graph_hamming.notna() & (df.graph_hamming >= 0))
    # DAgger's query counts differ by seed (a round labels one whole episode): average per
    # round (n_episodes) and place the point at the seeds' mean number of queries.
    dagger = df.method == "dagger"
    df["point"] = np.where(dagger, df.n_episodes, df.budget)
    # A point averages every seed of its method: where a search ran out of candidate states short of a
    # budget (expert query's support filter), or DAgger's query budget ended its rounds early on some seeds,
    # the budgets only some seeds reached are left out.
    n_method_seeds = df.groupby(["env", "method", "prior"]).seed.transform("nunique")
    n_point_seeds = df.groupby(["env", "method", "prior", "point"]).seed.transform("nunique")
    df = df[n_point_seeds == n_method_seeds]
    grouped = df.groupby(["env", "method", "prior", "point"])
    out = pd.DataFrame(
        {
            "budget": grouped.budget.mean(),
            "n_seeds": grouped.size(),
            "reward_mean": grouped.reward.mean(),
            "reward_se": grouped.reward.apply(standard_error),
            "normalized_mean": grouped.normalized.mean(),
            "normalized_se": grouped.normalized.apply(standard_error),
            "true_graph": grouped.true_graph.mean(),
        }
    )
    return out.reset_index().drop(columns="point")


def paired_by_prior(rows, learned: str = "disc", methods=("policy-execution", "expert-query")):
    """The searches' rows under the uniform prior and under ``learned``, kept to the seeds both ran.

    Per (env, n_demos, method): rows of a seed that only one prior ran are dropped; a method run under one prior only is dropped.
    ``learned`` is the ``prior`` value of the disc rows (the stored-results view labels it with its q(G)).
    """
    import pandas as pd

    searches = rows[rows.method.isin(methods) & rows.prior.isin(["uniform", learned])]
    kept = []
    for _, part in searches.groupby(["env", "n_demos", "method"]):
        seeds = part.groupby("prior").seed.agg(set)  # prior -> the seeds it ran
        if len(seeds) == 2:
            kept.append(part[part.seed.isin(set.intersection(*seeds))])
    return pd.concat(kept) if kept else searches.iloc[:0]


def budget_to_reach(curve, method: str, target: float) -> float:
    """The smallest budget at which ``method``'s mean normalized score reaches ``target`` and
    every seed answers the true graph (dagger, GAIL, and any method over latents, where
    the true graph is unknown: score only); NaN if never."""
    part = curve[curve.method == method].sort_values("budget")
    ok = part.normalized_mean >= target
    if method not in POLICY_ANSWERS and part.true_graph.notna().all():
        ok &= part.true_graph >= 1.0
    hits = part.budget[ok]
    return float(hits.iloc[0]) if len(hits) else float("nan")
