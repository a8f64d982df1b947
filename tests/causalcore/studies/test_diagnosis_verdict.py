"""The diagnosis's verdict per size: the gap with the settings' standard errors combined, and paired by seed."""

import math

import pandas as pd
import pytest

from causalcore.studies.diagnosis import confusion_verdict, diagnosis_summary, paired_gaps


def rows(rewards: dict[str, list[float]], n_demos: int = 100) -> pd.DataFrame:
    return pd.DataFrame([dict(env="pong", setting=setting, n_demos=n_demos, seed=seed, train_loss=0.1, test_loss=0.2, reward=r)
                         for setting, values in rewards.items() for seed, r in enumerate(values)])


def test_seeds_far_apart_hide_a_gap_that_every_seed_shows():
    # Gaps 4, 3, 2 on seeds whose levels differ by 10: mean 3, standard deviation 1.
    df = rows({"original": [10.0, 0.0, 5.0], "confounded": [6.0, -3.0, 3.0]})
    verdict = confusion_verdict(diagnosis_summary(df), df).iloc[0]
    combined = math.hypot(5 / math.sqrt(3), math.sqrt(21) / math.sqrt(3))  # sample std 5 and sqrt(21), 3 seeds each
    assert verdict.reward_gap == pytest.approx(3.0) and verdict.gap_se == pytest.approx(combined) and not verdict.confused
    assert verdict.paired_gap == pytest.approx(3.0) and verdict.paired_se == pytest.approx(1 / math.sqrt(3))
    assert verdict.confused_paired and verdict.seeds_lower == 3 and verdict.paired_seeds == 3


def test_a_seed_with_one_setting_is_left_out_of_the_pairs_and_sizes_stay_apart():
    df = pd.concat([rows({"original": [1.0, 2.0, 9.0], "confounded": [1.0, 4.0]}), rows({"original": [5.0], "confounded": [1.0]}, n_demos=300)])
    gaps = paired_gaps(df).set_index("n_demos")
    assert gaps.loc[100, "paired_seeds"] == 2 and gaps.loc[100, "paired_gap"] == pytest.approx(-1.0) and gaps.loc[100, "seeds_lower"] == 0
    assert gaps.loc[100, "paired_se"] == pytest.approx(1.0)  # gaps 0 and -2: std sqrt(2), over sqrt(2) seeds
    # One pair has no standard error: never called confused.
    assert gaps.loc[300, "paired_gap"] == 4.0 and math.isnan(gaps.loc[300, "paired_se"]) and not gaps.loc[300, "confused_paired"]


def test_without_rows_the_verdict_is_the_combined_one_alone():
    df = rows({"original": [10.0, 0.0, 5.0], "confounded": [6.0, -3.0, 3.0]})
    assert "paired_gap" not in confusion_verdict(diagnosis_summary(df)).columns
