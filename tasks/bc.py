"""Task: clone one imitator and score it (one row of the diagnosis table)."""

from __future__ import annotations

from pathlib import Path

import pyarrow as pa
import pyarrow.parquet as pq
from prefect import task

from causalcore.data.atari_demos import in_view
from causalcore.data.demonstrations import load_demos
from causalcore.data.tables import write_rows
from causalcore.envs.environments import get_spec
from causalcore.envs.frame_views import named_view
from causalcore.imitation.bc import BCConfig
from causalcore.imitation.serialize import save_policy
from causalcore.studies.diagnosis import ImitatorScore, clone_and_score
from tasks.cache import cached, code_key, readable

# How each imitator's training went, beside the diagnosis schema's columns (recorded demonstrations' rows too).
BC_BUDGET_EXTRA = {
    "bc_steps": pa.int64(), "bc_epochs": pa.float64(), "bc_steps_trained": pa.int64(), "bc_best_step": pa.int64(),
    "bc_stopping": pa.string(), "bc_validation_loss": pa.float64(), "bc_validation_episodes": pa.int64(),
}
DIAGNOSIS_EXTRA = {"demonstrator": pa.string(), "protocol": pa.string(), "imitator_view": pa.string(), **BC_BUDGET_EXTRA}
# The diagnosis rows also name the code that computed them (tasks.cache.code_key): ``reusable_row`` reads one back.
CLONE_EXTRA = {**DIAGNOSIS_EXTRA, "code_key": pa.string()}


def bc_budget_fields(score: ImitatorScore) -> dict:
    """The row's ``BC_BUDGET_EXTRA`` columns, from the score."""
    return {name: getattr(score, name) for name in BC_BUDGET_EXTRA}


@task(name="clone-and-score", task_run_name="bc-{env}-{setting}-n{n_demos}-seed{seed}", **cached("row_path"))
def clone_and_score_task(
    env: str,
    setting: str,
    n_demos: int,
    seed: int,
    train_path: str,
    test_path: str,
    *,
    bc: BCConfig,
    n_eval_episodes: int,
    start: str,
    expert_reward: float,
    row_path: str,
    demonstrator: str = "greedy",
    imitator_view: str = "",
) -> dict:
    """Writes the diagnosis row (and the imitator beside it); returns the row.

    The row carries ``demonstrator`` (how the expert acted while recorded), ``protocol`` (the environment's
    control step and horizon, causalcore.envs.environments), BC's budget (``bc_steps``,
    ``bc_epochs``: passes over the training samples), the steps it took and whose weights it kept
    (``bc_steps_trained``, ``bc_best_step``), its stopping rule (``bc_stopping``, ``BCConfig.stopping``) and,
    with early stopping, its best validation loss and the whole episodes it held out (``bc_validation_loss``,
    ``bc_validation_episodes``: 0 where it held out a contiguous tail instead) beside the schema's columns.

    ``imitator_view`` (Atari, a ``causalcore.envs.frame_views.view_name``; "" for the imitator's own 32x32 area
    frames): the frames it learns from, stored beside them in both demonstration files, and plays on; in the row.
    """
    view = named_view(imitator_view)
    train = in_view(load_demos(train_path, max_rows=n_demos), train_path, view)
    test = in_view(load_demos(test_path), test_path, view)
    score = clone_and_score(
        env, setting, train, test, bc=bc, seed=seed, n_eval_episodes=n_eval_episodes, start=start, view=view
    )
    row = dict(
        env=env,
        setting=setting,
        n_demos=n_demos,
        seed=seed,
        train_loss=score.train_loss,
        test_loss=score.test_loss,
        reward=score.reward,
        reward_std=score.reward_std,
        expert_reward=expert_reward,
        n_eval_episodes=n_eval_episodes,
        start=start,
        demonstrator=demonstrator,
        protocol=get_spec(env).protocol,
        imitator_view=imitator_view,
        **bc_budget_fields(score),
        code_key=code_key(clone_and_score_task),
    )
    row_path = Path(row_path)
    row_path.parent.mkdir(parents=True, exist_ok=True)
    save_policy(score.model, row_path.with_suffix(".pt"))
    write_rows("diagnosis", [row], row_path, extra=CLONE_EXTRA)
    return row


def reusable_row(row_path: str | Path) -> dict | None:
    """The diagnosis row stored at ``row_path`` if today's ``clone_and_score_task`` wrote it (same code key), else None.

    A row's file name holds its config's hash (flows.diagnosis); its ``code_key`` the code's. A row put back on a
    new machine by ``ccil results restore`` thus stands for its cell as a cache hit would, but for its imitator,
    which is not archived. Rows from before the key, from other code or unreadable are None: their cells run again.
    """
    if not readable(row_path):
        return None
    rows = pq.read_table(row_path).to_pylist()
    if len(rows) != 1 or rows[0].get("code_key") != code_key(clone_and_score_task):
        return None
    return rows[0]
