"""The frames a VAE may see: max-pooling keeps a one-pixel sprite at full brightness where area averaging dims it."""

import numpy as np
import pytest

from causalcore.envs.frame_views import frame_view, pair_states


def one_bright_pixel(row: int, col: int, grey: int = 87, bright: int = 236) -> np.ndarray:
    frame = np.full((1, 84, 84), grey, np.uint8)
    frame[0, row, col] = bright
    return frame


def test_max_pooling_keeps_a_one_pixel_sprite_and_area_averaging_dims_it():
    frame = one_bright_pixel(40, 50)
    pooled = frame_view(frame, 32, "max")[0]
    # adaptive pooling: output i covers rows floor(84 i / 32) .. ceil(84 (i + 1) / 32) - 1; row 40 lies in i = 15 (39..41)
    assert pooled.max() == 236 and pooled[15, 19] == 236
    assert (pooled == 87).sum() == 32 * 32 - (pooled == 236).sum()  # everything else is background
    averaged = frame_view(frame, 32, "area")[0]
    # INTER_AREA: each output pixel averages a 2.625 x 2.625 input window, so one pixel is at most 1/2.625^2 of it
    assert averaged.max() < 87 + (236 - 87) / 2.625**2 + 1
    assert frame_view(frame, 64, "max")[0].max() == 236 and frame_view(frame, 64, "max").shape == (1, 64, 64)


def test_pairs_are_previous_and_current_and_a_game_starts_with_its_frame_twice():
    frames = np.arange(5)[:, None, None].repeat(2, 1).repeat(2, 2).astype(np.uint8)  # frame t is all t
    states = pair_states(frames, np.array([0, 1, 2, 0, 1]))
    assert states[:, 0, 0, 0].tolist() == [0, 0, 1, 3, 3] and states[:, 1, 0, 0].tolist() == [0, 1, 2, 3, 4]


def test_bad_views_are_refused():
    with pytest.raises(ValueError, match="32 or 64 pixels"):
        frame_view(one_bright_pixel(0, 0), 48, "max")
    with pytest.raises(ValueError, match="downsample must be one of"):
        frame_view(one_bright_pixel(0, 0), 32, "nearest")
    with pytest.raises(ValueError, match=r"uint8 frames \[n, 84, 84\]"):
        frame_view(np.zeros((1, 32, 32), np.uint8), 32, "max")


def test_a_view_is_named_in_files_and_tables_and_the_imitator_s_own_is_not():
    from causalcore.envs.frame_views import frames_label, parse_view, view_name

    assert view_name(32, "area") is None and view_name(64, "max") == "64max" and view_name(32, "max") == "32max"
    assert all(parse_view(view_name(s, d)) == (s, d) for s, d in ((64, "max"), (64, "area"), (32, "max")))
    assert frames_label((64, "max")) == "64x64 max"
    with pytest.raises(ValueError, match="unknown frame view"):
        parse_view("84max")
