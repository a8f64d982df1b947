"""One table comparing every method of chapter 5 on one environment (pure pandas).

For each method (expert, BC original, BC confounded, dropout, DAgger, GAIL in
both settings, policy execution and expert query with the uniform or the
discovered prior) it gives the reward as mean ± standard error over seeds at
the method's final budget, what that budget cost (environment episodes and
steps, expert queries) and, where the method chooses a causal graph, the most
common final graph over seeds. A method with no rows is a row with status
``missing`` and nulls, never zeros.

Sources, all read from Parquet by the caller: ``interventions/`` for the
intervention methods and the baselines; ``references/`` (BC on the very
demonstrations of the intervention study) and, failing that, ``diagnosis/``
for BC and the expert's reward; ``refits/`` for the refit's reward beside a
graph answer (a fresh BC on each seed's final graph, ``causalcore.studies.refit``).
The ``reward`` columns are the shared graph-conditional network's.

The BC lines are over every seed their tables hold; a partial run can leave them
more seeds than a method has. So each method's line also carries BC original and
BC confounded over that method's own final seeds (``bc_*_paired``, missing unless
every one of those seeds has its BC row): the comparison a reader makes is paired.
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd

from causalcore.data.tables import SCHEMAS
from causalcore.studies.methods import REGISTRY, ComparisonRow
from causalcore.studies.statistics import standard_error

MISSING = "missing"


# The references every study is measured against, then each method's lines (``studies.methods``).
REFERENCES: tuple[ComparisonRow, ...] = (
    ComparisonRow("expert", "expert"),
    ComparisonRow("BC original", "bc", "original", budget_unit="demonstrations"),
    ComparisonRow("BC confounded", "bc", "confounded", budget_unit="demonstrations"),
)
METHODS: tuple[ComparisonRow, ...] = REFERENCES + tuple(row for m in REGISTRY for row in m.comparison)
COLUMNS = tuple(SCHEMAS["comparison"].names)


def study_n_demos(interventions: pd.DataFrame, bc: pd.DataFrame) -> int | None:
    """The demonstration count of the study: the most common among interventions rows, else the largest BC one."""
    if len(interventions):
        counts = interventions.n_demos.value_counts()
        return int(counts[counts == counts.max()].index.max())
    if len(bc):
        return int(bc.n_demos.max())
    return None


def _budget(rows: pd.DataFrame, unit: str) -> pd.Series:
    if unit in ("episodes", "rounds"):  # DAgger: one environment episode per round
        return rows.n_episodes.astype(float)
    if unit == "queries":
        return rows.n_queries.astype(float)
    if unit == "steps":  # GAIL's checkpoints; without the column, its episodes
        steps = rows["n_steps"] if "n_steps" in rows else pd.Series(np.nan, index=rows.index)
        return steps.astype(float).fillna(rows.n_episodes.astype(float))
    return pd.Series(0.0, index=rows.index)


def _select_prior(rows: pd.DataFrame, prior: str | None) -> pd.DataFrame:
    if prior is None:
        return rows
    if prior == "uniform":
        return rows[rows.prior == "uniform"]
    return rows[~rows.prior.isin(["uniform", "none", ""])]  # "disc": a discovered (learned) prior


def _over_seeds(final: pd.DataFrame, column: str) -> tuple[float, float]:
    per_seed = final.groupby("seed")[column].mean()  # duplicate runs of a seed count once
    return float(per_seed.mean()), standard_error(per_seed)


def _missing(env: str, m: ComparisonRow, n_demos: int | None) -> dict:
    row = {c: None for c in COLUMNS}
    row.update(env=env, method=m.label, status=MISSING, source="", n_demos=n_demos, n_seeds=0, budget_unit=m.budget_unit)
    return row


def _nan_to_none(value):
    return None if value is None or (isinstance(value, float) and math.isnan(value)) else value


def comparison_table(
    env: str,
    interventions: pd.DataFrame,
    references: pd.DataFrame,
    diagnosis: pd.DataFrame,
    *,
    n_demos: int | None = None,
    start: str | None = None,
    refits: pd.DataFrame | None = None,
) -> pd.DataFrame:
    """The comparison of every method of ``METHODS`` on ``env``, one row each, in that order.

    ``interventions`` has the interventions schema (an ``n_steps`` column is
    used where present); ``references`` and ``diagnosis`` the diagnosis schema.
    ``n_demos`` defaults to the study's (``study_n_demos``); BC rows and the
    intervention rows are taken at it. ``start`` filters the BC tables. ``refits`` (the refits
    schema) gives a graph answer its ``refit_reward_*``: missing unless every final seed has its refit.
    """
    interventions = interventions[interventions.env == env]
    references, diagnosis = (t[t.env == env] for t in (references, diagnosis))
    if start is not None:
        references, diagnosis = (t[t.start == start] if "start" in t else t for t in (references, diagnosis))
    if n_demos is None:
        n_demos = study_n_demos(interventions, references if len(references) else diagnosis)
    interventions = interventions[interventions.n_demos == n_demos]
    bc_source, bc = ("references", references[references.n_demos == n_demos])
    if not len(bc):
        bc_source, bc = ("diagnosis", diagnosis[diagnosis.n_demos == n_demos])

    rows = []
    for m in METHODS:
        if m.source == "expert":  # the evaluation beside the BC rows first
            rows.append(_expert_row(env, m, (bc_source, bc), (("references", references), ("diagnosis", diagnosis)), n_demos))
        elif m.source == "bc":
            rows.append(_bc_row(env, m, bc, bc_source, n_demos))
        else:
            rows.append(_intervention_row(env, m, interventions, n_demos, refits, bc))
    return pd.DataFrame(rows, columns=list(COLUMNS))


def _expert_row(env: str, m: ComparisonRow, first: tuple[str, pd.DataFrame], others, n_demos: int | None) -> dict:
    for source, table in (first, *others):
        values = table.expert_reward.dropna() if len(table) else pd.Series(dtype=float)
        if len(values):
            row = _missing(env, m, n_demos)
            # One evaluation of the expert (the flows' held-out seed): no spread over seeds.
            row.update(status="ok", source=source, n_seeds=None, reward_mean=float(values.mean()))
            return row
    return _missing(env, m, n_demos)


def _bc_row(env: str, m: ComparisonRow, bc: pd.DataFrame, source: str, n_demos: int | None) -> dict:
    rows = bc[bc.setting == m.method]
    if not len(rows):
        return _missing(env, m, n_demos)
    mean, se = _over_seeds(rows, "reward")
    row = _missing(env, m, n_demos)
    row.update(
        status="ok", source=source, n_seeds=int(rows.seed.nunique()), budget=float(n_demos), reward_mean=mean,
        reward_se=_nan_to_none(se), n_episodes=0.0, n_queries=0.0,  # BC never touches the environment or the expert
    )
    return row


def _intervention_row(
    env: str, m: ComparisonRow, interventions: pd.DataFrame, n_demos: int | None, refits: pd.DataFrame | None, bc: pd.DataFrame
) -> dict:
    rows = _select_prior(interventions[interventions.method == m.method], m.prior)
    if not len(rows):
        return _missing(env, m, n_demos)
    budget = _budget(rows, m.budget_unit)
    # Each seed's final answer: expert query with a support filter can run out of candidate states short of
    # its largest budget, so the seeds' last budgets may differ (the budget shown is their mean).
    last = (budget == budget.groupby(rows.seed).transform("max")).to_numpy()
    final = rows[last]
    mean, se = _over_seeds(final, "reward")
    row = _missing(env, m, n_demos)
    row.update(
        status="ok", source="interventions", n_seeds=int(final.seed.nunique()),
        budget=float(budget[last].mean()) if m.budget_unit else None, reward_mean=mean, reward_se=_nan_to_none(se),
        n_episodes=_over_seeds(final, "n_episodes")[0], n_queries=_over_seeds(final, "n_queries")[0],
    )
    row.update(_paired_bc(final, bc))
    if "n_steps" in final and final.n_steps.notna().any():
        row["n_steps"] = float(final.groupby("seed").n_steps.mean().mean())
    if m.graph:
        graphs = final.graph[final.graph != ""]
        if len(graphs):
            counts = graphs.value_counts()
            best = sorted(counts.index[counts == counts.max()])[0]  # ties: the smallest bit string
            hamming = final.graph_hamming[final.graph == best].iloc[0]
            known = final.graph_hamming.notna().all()  # over Atari latents there is no true graph: missing
            row.update(
                graph=best,
                graph_hamming=int(hamming) if known else None,
                true_graph=float((final.groupby("seed").graph_hamming.min() == 0).mean()) if known else None,
            )
        if refits is not None and len(refits):
            row.update(_refit_reward(final, refits))
    return row


def _paired_bc(final: pd.DataFrame, bc: pd.DataFrame) -> dict:
    """BC original and confounded over exactly the final rows' seeds; a setting missing on any of them stays missing."""
    seeds = set(final.seed)
    out = {}
    for setting in ("original", "confounded"):
        rows = bc[(bc.setting == setting) & bc.seed.isin(seeds)] if len(bc) else bc
        if len(rows) and set(rows.seed) == seeds:
            out[f"bc_{setting}_paired"] = _over_seeds(rows, "reward")[0]
    return out


def _refit_reward(final: pd.DataFrame, refits: pd.DataFrame) -> dict:
    """The refit's reward over the final rows' seeds, each seed's own graph; missing if a refit is."""
    keyed = refits[["seed", "n_demos", "graph", "reward"]].drop_duplicates(["seed", "n_demos", "graph"], keep="last")
    joined = final[["seed", "n_demos", "graph"]].merge(keyed, on=["seed", "n_demos", "graph"], how="left")
    if joined.reward.isna().any():
        return {}
    mean, se = _over_seeds(joined, "reward")
    return dict(refit_reward_mean=mean, refit_reward_se=_nan_to_none(se))


def stored_comparison(env: str, root, n_demos: int | None = None, suspects: str | None = None, representation: str = "vae",
                      pool_size: int = 0) -> pd.DataFrame:
    """``comparison_table`` of the tables stored under ``root``: the newest run of each seed (a rerun with
    another expert or config writes files of its own), under ``env``'s protocol as it is now (rows of an
    earlier default protocol under the same name are left out, not mixed in seed by seed), of one study: the
    searches over ``suspects`` (``ccil intervene --suspect``; default: the environment's) answered by the default
    rule (``--query-answer``), over Atari's ``representation`` (``--representation``: "vae" latents, or a reader,
    "objects" or "regions", whose BC lines are then the reader's own, ``latent_references/``: BC over the objects,
    the CNN on the max-pooled frames the regions lie on; not the CNN on the area frames), on demonstrations drawn at their
    own size or, ``pool_size`` (``--pool-size``), the first samples of draws that long (its BC lines its own, no diagnosis's)."""
    from pathlib import Path

    from causalcore.data.tables import read_table
    from causalcore.envs.environments import get_spec
    from causalcore.studies.defaults import answer_rule, study_defaults
    from causalcore.studies.stored import (
        READER_LEVELS_VIEW,
        READERS,
        SEARCHED,
        references_folder,
        stored_refits,
        study_reader,
    )

    root = Path(root)
    protocol = get_spec(env).protocol
    unrecorded = {"protocol": ""}  # rows written before protocols: the Gymnasium environment as registered
    reader = representation if representation in READERS else ""

    def current(df: pd.DataFrame) -> pd.DataFrame:
        return df[df.protocol == protocol].drop(columns="protocol") if len(df) else df.drop(columns="protocol", errors="ignore")

    interventions = current(read_table("interventions", root / "interventions", extra={"n_steps": float("nan"), **SEARCHED, **unrecorded},
                                       env=env, latest=("env", "method", "prior", "n_demos", "seed", "protocol", *SEARCHED)))
    if len(interventions):  # the study's search, as ``ccil intervene --env ENV --suspect ... --representation ...`` runs it
        chosen = ((interventions.suspects == study_suspects_label(env, suspects, representation))
                  & (interventions.query_answer == answer_rule(study_defaults(env)["budget"]))
                  & (interventions.representation.map(study_reader) == reader) & (interventions.pool_size == pool_size))
        interventions = interventions[chosen].drop(columns=list(SEARCHED))
    levels_view = {"imitator_view": READER_LEVELS_VIEW[reader]} if reader else {}
    references = current(read_table("diagnosis", root / references_folder(reader, pool_size), extra={**unrecorded, "imitator_view": ""}, env=env,
                                    latest=("env", "setting", "start", "n_demos", "seed", "protocol", "imitator_view"), **levels_view))
    references = references.drop(columns="imitator_view", errors="ignore")
    diagnosis = current(read_table("diagnosis", root / "diagnosis", extra={**unrecorded, "imitator_view": ""}, env=env, imitator_view="",
                                   latest=("env", "setting", "start", "n_demos", "seed", "protocol")))  # the imitator's own frames, as BC's
    diagnosis = diagnosis.drop(columns="imitator_view", errors="ignore")
    if reader or pool_size:  # the study's own BC levels alone: the diagnosis's CNN on the area frames, or its other draws, would pass for them
        diagnosis = diagnosis.iloc[0:0]
    refits = current(stored_refits(root, env))
    return comparison_table(env, interventions, references, diagnosis, n_demos=n_demos, refits=refits)


def study_suspects_label(env: str, suspects: str | None = None, representation: str = "vae") -> str:
    """The ``suspects`` column of the rows ``ccil intervene --env ENV --suspect SUSPECTS`` writes ("" for every graph;
    default: the environment's own suspects)."""
    from causalcore.search.suspects import suspects_label
    from causalcore.studies.defaults import env_suspects

    return suspects_label(env_suspects(env, suspects, representation))


# --- presentation -------------------------------------------------------------------------


def _count(value) -> str:
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return "—"
    return f"{value:.0f}" if float(value).is_integer() else f"{value:.1f}"


def _hamming_text(value) -> str:
    return "no true graph" if value is None or pd.isna(value) else f"hamming {int(value)}"


def format_reward(mean, se) -> str:
    if mean is None or (isinstance(mean, float) and math.isnan(mean)):
        return MISSING
    if se is None or (isinstance(se, float) and math.isnan(se)):
        return f"{mean:.1f}"
    return f"{mean:.1f} ± {se:.1f}"


def markdown_table(table: pd.DataFrame) -> str:
    """The comparison as a markdown table; missing runs read ``missing``, not-applicable cells ``—``.

    "reward" is the shared graph-conditional network's (policy execution, refits: the refit's, which acted in the search);
    "refit reward" a fresh BC on each seed's final graph;
    "same seeds" the BC references over the line's own seeds (the BC lines are over all theirs).
    """
    header = ("| method | seeds | reward (mean ± s.e.) | refit reward | BC original / confounded, same seeds | final budget | env episodes "
              "| env steps | expert queries | graph | true graph |")
    lines = [header, "|---|---:|---:|---:|---:|---:|---:|---:|---:|---|---:|"]
    for r in table.itertuples():
        if r.status == MISSING:
            lines.append(f"| {r.method} | 0 | missing | — | — | — | — | — | — | — | — |")
            continue
        refit = "—" if pd.isna(r.refit_reward_mean) else format_reward(r.refit_reward_mean, r.refit_reward_se)
        budget = "—" if pd.isna(r.budget) else f"{_count(r.budget)} {r.budget_unit}"
        graph = "—" if pd.isna(r.graph) or r.graph is None else f"`{r.graph}` ({_hamming_text(r.graph_hamming)})"
        true = "—" if pd.isna(r.true_graph) else f"{r.true_graph:.0%}"
        seeds = "—" if pd.isna(r.n_seeds) else f"{int(r.n_seeds)}"
        paired = "—" if pd.isna(r.bc_original_paired) and pd.isna(r.bc_confounded_paired) else (
            f"{format_reward(r.bc_original_paired, None)} / {format_reward(r.bc_confounded_paired, None)}")
        lines.append(
            f"| {r.method} | {seeds} | {format_reward(r.reward_mean, r.reward_se)} | {refit} | {paired} | {budget} | {_count(r.n_episodes)} | "
            f"{_count(r.n_steps)} | {_count(r.n_queries)} | {graph} | {true} |"
        )
    return "\n".join(lines)


def comparison_rows(table: pd.DataFrame) -> list[dict]:
    """The table as rows for ``causalcore.data.tables.write_rows("comparison", ...)`` (NaN -> null)."""
    out = []
    for record in table.to_dict("records"):
        out.append({k: _nan_to_none(v) if not isinstance(v, np.generic) else _nan_to_none(v.item()) for k, v in record.items()})
    return out
