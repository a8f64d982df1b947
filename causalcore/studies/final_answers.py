"""Each search's final answer, and beside it the reward of the BC refitted on it (``causalcore.studies.refit``).

Which methods answer with a graph, and which act with refits already, is the
method registry's to say (``causalcore.studies.methods``): the tables of final
answers live here, apart from the refit itself, so that the refit's training
task is not keyed by the registry.
"""

from __future__ import annotations

import pandas as pd

from causalcore.studies.methods import BY_NAME
from causalcore.studies.statistics import standard_error


def final_rows(rows: pd.DataFrame) -> pd.DataFrame:
    """Each (method, prior, seed, n_demos) series' final row (its largest budget).

    A method spends episodes or queries, never both in one series (policy execution's queries are 0,
    expert query's exploration episodes fixed), so the last row in (n_episodes, n_queries) order is the final one.
    """
    last = rows.sort_values(["n_episodes", "n_queries"], kind="stable").groupby(["method", "prior", "seed", "n_demos"]).tail(1)
    return last.reset_index(drop=True)


def final_answers(rows: pd.DataFrame) -> pd.DataFrame:
    """:func:`final_rows` of the methods that answer with a graph."""
    graph_methods = [name for name, m in BY_NAME.items() if m.answers_graph]
    return final_rows(rows[rows.method.isin(graph_methods) & (rows.graph != "")])


def refit_summary(rows: pd.DataFrame, refits: pd.DataFrame) -> pd.DataFrame:
    """Per (method, prior): the shared network's and the refit's reward over seeds at the final answers.

    ``rows``: the interventions table; ``refits``: the refits table (a row per seed and graph).
    Columns method, prior, n_seeds, reward_mean, reward_se (shared network), refit_mean, refit_se.
    A final answer without its refit row makes the refit missing (NaN), never zero. Methods that act with refits
    (``needs_refits``) are left out: their rows' reward is the refit's already, no shared network's to set beside it.
    """
    columns = ["method", "prior", "n_seeds", "reward_mean", "reward_se", "refit_mean", "refit_se"]
    keyed = refits[["seed", "n_demos", "graph", "reward"]].drop_duplicates(["seed", "n_demos", "graph"], keep="last")
    shared = final_answers(rows)
    shared = shared[~shared.method.isin([name for name, m in BY_NAME.items() if m.needs_refits])]
    joined = shared.merge(keyed.rename(columns={"reward": "refit"}), on=["seed", "n_demos", "graph"], how="left")
    out = []
    for (method, prior), part in joined.groupby(["method", "prior"]):
        whole = bool(part.refit.notna().all())
        out.append(dict(
            method=method, prior=prior, n_seeds=int(part.seed.nunique()),
            reward_mean=float(part.reward.mean()), reward_se=standard_error(part.reward),
            refit_mean=float(part.refit.mean()) if whole else float("nan"),
            refit_se=standard_error(part.refit) if whole else float("nan"),
        ))
    return pd.DataFrame(out, columns=columns)
