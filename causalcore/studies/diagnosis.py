"""The diagnosis of chapter 3 (Fig 3.3): behavioural cloning, original vs confounded.

For each dataset size and seed, an imitator is cloned from the first ``n``
expert samples in each setting, then measured three ways: its loss on the
training samples, its loss on held-out expert samples, and its mean return in
the environment. Causal confusion is the confounded imitator predicting the
expert as well or better (losses) while acting worse (reward).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from causalcore.data import seeds
from causalcore.data.demonstrations import Demonstrations
from causalcore.envs.atari import MAX_EPISODE_STEPS, check_image_env, check_start, n_actions
from causalcore.envs.environments import START_DISTRIBUTIONS, check_setting, get_spec, make_env
from causalcore.envs.frame_views import IMITATOR_VIEW, parse_view, view_name
from causalcore.imitation.bc import (
    FIXED_BUDGET,
    BCConfig,
    BCResult,
    Imitator,
    atari_dataset_loss,
    train_atari_bc,
    train_bc,
)
from causalcore.imitation.evaluation import evaluate_atari_imitator, evaluate_imitator
from causalcore.imitation.losses import dataset_loss
from causalcore.studies.statistics import standard_error, summarize


@dataclass(frozen=True, kw_only=True)
class DiagnosisConfig:
    """One diagnosis sweep, checked when it is built (the demo's own protocol is ``flows.demo.DIAGNOSIS``)."""

    env: str = "mountaincar"
    sizes: tuple[int, ...] = (300, 1000, 3000)
    seeds: int = 5
    start: str = "wide"
    n_test: int = 5000
    n_eval_episodes: int = 50
    bc: BCConfig = field(default_factory=BCConfig)

    def __post_init__(self) -> None:
        if not self.sizes or any(int(n) <= 0 for n in self.sizes):
            raise ValueError(f"dataset sizes must be positive integers, got {list(self.sizes)}")
        if self.seeds <= 0:
            raise ValueError(f"the number of seeds must be positive, got {self.seeds}")
        if self.n_eval_episodes <= 0 or self.n_test <= 0:
            raise ValueError("n_eval_episodes and n_test must be positive")
        if self.start not in START_DISTRIBUTIONS:
            raise ValueError(f"unknown start distribution {self.start!r}; expected one of {START_DISTRIBUTIONS}")


def imitator_view_name(env: str, view: str | None) -> str:
    """The frames an imitator of ``env`` learns from and plays on, as the rows name them: "" for its own (32x32
    area; also every non-Atari environment's states), else a ``causalcore.envs.frame_views.view_name`` ("32max")."""
    if not view:
        return ""
    size, downsample = parse_view(view)
    if get_spec(env).state != "image":
        raise ValueError(f"{get_spec(env).name}: --imitator-view chooses an Atari imitator's frames; this environment's states are not frames")
    if size != IMITATOR_VIEW[0]:
        raise ValueError(f"the CNN imitator reads {IMITATOR_VIEW[0]}x{IMITATOR_VIEW[0]} states; {view} frames do not fit it (32area or 32max)")
    return view_name(size, downsample) or ""


def n_action_outputs(demos: Demonstrations, env: str) -> int:
    """Logits for a discrete action space, else the action dimension."""
    if demos.discrete:
        probe = make_env(env)
        n = int(probe.action_space.n)
        probe.close()
        return n
    return demos.action.shape[1]


@dataclass(frozen=True)
class ImitatorScore:
    train_loss: float
    test_loss: float
    reward: float
    reward_std: float
    model: Imitator
    bc_steps: int = 0  # BC's budget (BCConfig.steps_for): optimizer steps
    bc_epochs: float = 0.0  # and passes over the training samples
    bc_steps_trained: int = 0  # the steps it took: the budget, or fewer where early stopping ended it
    bc_best_step: int = 0  # the step whose weights the imitator holds
    bc_stopping: str = FIXED_BUDGET  # the rule (BCConfig.stopping)
    bc_validation_loss: float = float("nan")  # early stopping's best loss on the training episodes it held out
    bc_validation_episodes: int | None = None  # early stopping: how many whole episodes it held out (0: a contiguous tail)


def imitator_score(result: BCResult, test_loss: float, returns: np.ndarray, bc: BCConfig) -> ImitatorScore:
    """One imitator's measurements, with the budget it had and how its training ended."""
    return ImitatorScore(
        result.train_loss, test_loss, float(np.mean(returns)), float(np.std(returns)), result.model, result.steps, result.epochs,
        result.steps_trained, result.best_step, bc.stopping, result.validation_loss,
        None if bc.validation is None else result.validation_episodes,
    )


def clone_and_score(
    env: str,
    setting: str,
    train: Demonstrations,
    test: Demonstrations,
    *,
    bc: BCConfig,
    seed: int,
    n_eval_episodes: int,
    start: str,
    view: tuple[int, str] = IMITATOR_VIEW,
) -> ImitatorScore:
    """Train one imitator in one setting and measure its losses and reward.

    ``view`` (Atari): the frames the states are in and the imitator plays on (``clone_and_score_atari``).
    """
    check_setting(setting)
    if get_spec(env).state == "image":  # 32x32 two-frame states, a CNN (causalcore.envs.atari)
        return clone_and_score_atari(env, setting, train, test, bc=bc, seed=seed, n_eval_episodes=n_eval_episodes, start=start, view=view)
    if tuple(view) != IMITATOR_VIEW:
        raise ValueError(f"{env}: a frame view is for Atari games, whose states are frames")
    result = train_bc(
        train.states(setting),
        train.action,
        discrete=train.discrete,
        n_actions=n_action_outputs(train, env),
        config=bc,
        seed=seed,
        episodes=train.episode,
    )
    test_loss = dataset_loss(result.model, test.states(setting), test.action)
    returns = evaluate_imitator(result.model, env, setting, n_eval_episodes, seed=eval_seed(seed), start=start)
    return imitator_score(result, test_loss, returns, bc)


def eval_seed(seed: int) -> int:
    # Shared by every imitator of a seed: settings and sizes meet the same start states.
    return seeds.evaluation_seed(seed)


# BC's budget and the steps it trained, where the rows record them (the validation loss: where every row stopped early)
BUDGET_COLUMNS = ("bc_steps", "bc_epochs", "bc_steps_trained", "bc_best_step", "bc_validation_loss", "bc_validation_episodes")


def diagnosis_summary(df: pd.DataFrame) -> pd.DataFrame:
    """Mean and standard error over seeds per setting and size; ``bc_stopping``: the rules the rows stopped by, joined."""
    by = ["env", "setting", "n_demos"]
    budget = [c for c in BUDGET_COLUMNS if c in df.columns and df[c].notna().all()]
    summary = summarize(df, by, ["train_loss", "test_loss", "reward", *budget])
    if "bc_stopping" in df.columns:
        rules = df.groupby(by, sort=True).bc_stopping.agg(lambda s: "; ".join(sorted(set(s)))).rename("bc_stopping").reset_index()
        summary = summary.merge(rules, on=by)
    return summary


def confusion_verdict(summary: pd.DataFrame, rows: pd.DataFrame | None = None) -> pd.DataFrame:
    """Per size: is the confounded reward more than two standard errors below the original's?

    The gap's standard error combines both settings' standard errors (``confused``). With the summary's ``rows``,
    the gap paired by seed too (``paired_gaps``): both imitators of a seed learn from the same samples and play the
    same games, so the seeds' spread, which can dwarf the settings' difference, cancels from it.
    """
    verdicts = []
    for (env, n), group in summary.groupby(["env", "n_demos"]):
        by = group.set_index("setting")
        if not {"original", "confounded"} <= set(by.index):
            continue
        o, c = by.loc["original"], by.loc["confounded"]
        gap = o["reward_mean"] - c["reward_mean"]
        se = float(np.hypot(o["reward_se"], c["reward_se"]))
        verdicts.append(
            dict(
                env=env,
                n_demos=n,
                reward_gap=gap,
                gap_se=se,
                confused=bool(gap > 2 * se),
                # One seed has no standard error: compare the means alone.
                test_loss_no_worse=bool(c["test_loss_mean"] <= o["test_loss_mean"] + 2 * np.nan_to_num(np.hypot(o["test_loss_se"], c["test_loss_se"]))),
            )
        )
    verdict = pd.DataFrame(verdicts)
    if rows is None or verdict.empty:
        return verdict
    verdict = verdict.merge(paired_gaps(rows), on=["env", "n_demos"], how="left")
    verdict["confused_paired"] = verdict.confused_paired.astype("boolean").fillna(False).astype(bool)  # no pairs: not shown
    return verdict


def paired_gaps(rows: pd.DataFrame) -> pd.DataFrame:
    """Per size, original minus confounded reward paired by seed: its mean and standard error over the seeds that
    have both settings, how many seeds score lower confounded (``seeds_lower``), and ``confused_paired`` (the mean
    gap more than two of its standard errors above zero)."""
    out = []
    for (env, n), group in rows.groupby(["env", "n_demos"]):
        by = group.pivot_table(index="seed", columns="setting", values="reward")
        if not {"original", "confounded"} <= set(by.columns):
            continue
        gap = (by["original"] - by["confounded"]).dropna()
        se = standard_error(gap)
        out.append(dict(env=env, n_demos=n, paired_gap=float(gap.mean()), paired_se=se, paired_seeds=len(gap),
                        seeds_lower=int((gap > 0).sum()), confused_paired=bool(gap.mean() > 2 * se)))  # fmt: skip
    return pd.DataFrame(out, columns=["env", "n_demos", "paired_gap", "paired_se", "paired_seeds", "seeds_lower", "confused_paired"])


def clone_and_score_atari(
    env: str,
    setting: str,
    train: Demonstrations,
    test: Demonstrations,
    *,
    bc: BCConfig,
    seed: int,
    n_eval_episodes: int,
    start: str = "standard",
    max_steps: int = MAX_EPISODE_STEPS,
    view: tuple[int, str] = IMITATOR_VIEW,
):
    """:func:`clone_and_score` for a game: train, held-out loss, reward.

    ``view``: the frames the states of ``train`` and ``test`` are in (``atari_demos.load_view``), which the imitator also plays on.
    """
    check_image_env(env)
    check_start(start)
    actions = n_actions(env)
    result = train_atari_bc(train, setting, n_actions=actions, config=bc, seed=seed)
    test_loss = atari_dataset_loss(result.model, test, setting)
    returns = evaluate_atari_imitator(result.model, env, setting, n_eval_episodes, eval_seed(seed), start, max_steps=max_steps, view=view)
    return imitator_score(result, test_loss, returns, bc)
