"""Pong's object reader: positions computed by hand on drawn frames, the digit read back, and the RAM of real games."""

import numpy as np
import pytest
import torch

from causalcore.data.atari_demos import load_ram, load_view, write_atari_demos
from causalcore.envs.atari_ram import object_coordinates
from causalcore.envs.digits import draw_actions
from causalcore.representation.objects import (
    BACKGROUND,
    ENEMY_COLUMNS,
    FIELD_ROWS,
    FRAME_VARIABLES,
    OBJECTS,
    PLAYER_COLUMNS,
    PongObjects,
    object_groups,
    object_suspects,
    read_digit,
    read_frame_objects,
    read_score,
    true_object_graph,
    variable_names,
)
from causalcore.representation.probes import r2_score, ridge_fit
from causalcore.representation.vae import encode
from causalcore.representation.vae_serialize import load_vae, save_vae

N_ACTIONS = 6
WALL, PADDLE, BALL = 236, 147, 236


def coordinate(pixel: float) -> float:
    return pixel / 15.5 - 1


def field(player_rows=(10, 14), enemy_rows=(20, 23), ball=((15, 10), (15, 11))) -> np.ndarray:
    """A 32x32 Pong-like frame: the grey field, both walls, the paddles in their columns, the ball's pixels (row, col)."""
    frame = np.full((32, 32), BACKGROUND, np.uint8)
    frame[3:5] = WALL
    frame[29:] = WALL
    frame[player_rows[0] : player_rows[1], 27:29] = PADDLE
    frame[enemy_rows[0] : enemy_rows[1], 3] = PADDLE + 1
    for r, c in ball:
        frame[r, c] = BALL
    return frame


def read(frame: np.ndarray) -> dict:
    values = read_frame_objects(torch.from_numpy(frame[None]))[0].numpy()
    return dict(zip(FRAME_VARIABLES, values.tolist(), strict=True))


def test_each_object_is_the_centroid_of_its_pixels():
    got = read(field())
    assert got["ball_x"] == pytest.approx(coordinate(10.5))
    assert got["ball_y"] == pytest.approx(coordinate(15.0))
    assert got["ball_present"] == 1.0
    assert got["ball_peak"] == pytest.approx((BALL - BACKGROUND) / (255 - BACKGROUND))
    assert got["ball_cells"] == pytest.approx(2 / 4)
    assert got["player_y"] == pytest.approx(coordinate(11.5))  # rows 10-13
    assert (got["player_top"], got["player_bottom"]) == pytest.approx((coordinate(10), coordinate(13)))
    assert got["enemy_y"] == pytest.approx(coordinate(21.0))  # rows 20-22
    assert (got["enemy_top"], got["enemy_bottom"]) == pytest.approx((coordinate(20), coordinate(22)))


def test_a_paddle_under_the_top_wall_keeps_its_ends_and_no_paddle_reads_the_centre():
    got = read(field(player_rows=(6, 8)))  # only the paddle's lowest rows show below the wall
    assert (got["player_y"], got["player_top"], got["player_bottom"]) == pytest.approx((coordinate(6.5), coordinate(6), coordinate(7)))
    frame = field()
    frame[FIELD_ROWS[0] : FIELD_ROWS[1], slice(*ENEMY_COLUMNS)] = BACKGROUND
    got = read(frame)
    assert (got["enemy_y"], got["enemy_top"], got["enemy_bottom"]) == (0.0, 0.0, 0.0)


def test_the_ball_in_a_paddle_column_counts_as_the_ball_not_the_paddle():
    got = read(field(ball=((12, 27),)))  # over the player's paddle, rows 10-13
    assert got["ball_x"] == pytest.approx(coordinate(27.0))
    assert got["ball_y"] == pytest.approx(coordinate(12.0))
    # The paddle's other pixels: column 27 rows 10, 11, 13 and column 28 rows 10-13, equal weights.
    assert got["player_y"] == pytest.approx(coordinate((10 + 11 + 13 + 10 + 11 + 12 + 13) / 7))


def test_no_ball_reads_absent_with_its_coordinates_at_zero():
    got = read(field(ball=()))
    assert [got[f"ball_{v}"] for v in ("x", "y", "present", "peak", "cells")] == [0.0] * 5
    assert got["player_y"] == pytest.approx(coordinate(11.5))


def test_the_digit_reads_back_each_action_and_zero_where_none_is_drawn():
    frames = np.stack([field()] * N_ACTIONS)
    drawn = draw_actions(frames, np.arange(N_ACTIONS), N_ACTIONS)
    got = read_digit(torch.from_numpy(drawn), N_ACTIONS).numpy()
    np.testing.assert_allclose(got, (np.arange(N_ACTIONS) + 1) / N_ACTIONS)
    assert read_digit(torch.from_numpy(frames), N_ACTIONS).tolist() == [0.0] * N_ACTIONS
    # The patch sits outside the field: the objects read the same with the digit drawn.
    np.testing.assert_array_equal(read_frame_objects(torch.from_numpy(drawn)), read_frame_objects(torch.from_numpy(frames)))


def test_each_score_is_its_sides_summed_brightness_and_the_digit_left_of_them_is_not():
    frame = field()
    frame[0:3, 7:10] = 148  # the enemy's "0": 9 cells
    frame[0:3, 22:24] = 148  # the player's "1": 6 cells
    frame[1, 23] = 141  # anti-aliased, as Pong's digits are
    got = read_score(torch.from_numpy(frame[None]))[0].numpy()
    unit = (148 - BACKGROUND) / (255 - BACKGROUND)
    np.testing.assert_allclose(got, [9 * unit, 5 * unit + (141 - BACKGROUND) / (255 - BACKGROUND)], rtol=1e-6)
    drawn = draw_actions(frame[None], np.array([5]), N_ACTIONS)
    np.testing.assert_array_equal(read_score(torch.from_numpy(drawn)), read_score(torch.from_numpy(frame[None])))


def test_encode_gives_both_frames_the_score_then_the_digit_grouped_by_object():
    previous, current = field(ball=((15, 10),)), field(player_rows=(12, 16), ball=((16, 12),))
    current[0:3, 20:22] = 148
    states = np.stack([previous, current])[None].repeat(2, axis=0)  # [2, 2, 32, 32]
    reader = PongObjects(N_ACTIONS)
    z = encode(reader, states, prev_action=np.array([2, 5]), n_actions=N_ACTIONS)
    names = variable_names()
    assert z.shape == (2, len(names)) == (2, 2 * 11 + 2 + 1) == (2, reader.latent_dim)
    assert z[0, names.index("prev_ball_x")] == pytest.approx(coordinate(10.0))
    assert z[0, names.index("ball_x")] == pytest.approx(coordinate(12.0))
    assert z[0, names.index("player_y")] == pytest.approx(coordinate(13.5))
    assert z[0, names.index("score_player")] == pytest.approx(6 * 61 / 168) and z[0, names.index("score_enemy")] == 0
    np.testing.assert_allclose(z[:, names.index("digit")], [3 / 6, 6 / 6])
    groups = object_groups()
    assert reader.groups == groups and len(groups) == reader.latent_dim
    assert [sum(g == i for g in groups) for i in range(len(OBJECTS))] == [10, 6, 6, 2, 1]  # ball, paddles, score, digit
    assert groups[names.index("prev_enemy_top")] == OBJECTS.index("enemy")
    assert dict(zip(OBJECTS, true_object_graph().tolist(), strict=True)) == {"ball": 1, "player": 1, "enemy": 1, "score": 1, "digit": 0}


def test_suspects_are_named_objects_or_their_indices():
    assert object_suspects("all") is None
    assert object_suspects("previous-action") == (OBJECTS.index("digit"),)
    assert object_suspects("digit, score") == object_suspects("3,4") == (3, 4)
    with pytest.raises(ValueError, match="objects by name or index .*0 ball.*got 'paddle'"):
        object_suspects("ball,paddle")
    with pytest.raises(ValueError, match="must lie in 0..4"):
        object_suspects("7")


def test_a_state_of_another_shape_is_refused():
    with pytest.raises(ValueError, match="takes states"):
        PongObjects(N_ACTIONS).encode(torch.zeros(1, 2, 64, 64, dtype=torch.uint8))


def test_the_reader_round_trips_through_the_representation_file(tmp_path):
    path = save_vae(PongObjects(N_ACTIONS), tmp_path / "objects.pt")
    loaded = load_vae(path)
    assert isinstance(loaded, PongObjects) and loaded.n_actions == N_ACTIONS


@pytest.mark.slow  # a Pong emulator: seconds
def test_the_objects_follow_the_emulators_ram_in_real_games(tmp_path):
    """Each object against the RAM (AtariARI's bytes) on the max-pooled frames of games the paddle sweeps, where drawn.

    A game's first frames draw no paddles (the RAM holds placeholders then) and between points no ball.
    """
    calls = {"n": -1}

    def sweep(frames84: np.ndarray) -> np.ndarray:  # up for 15 steps, down for 15
        calls["n"] += 1
        return np.full(len(frames84), 2 if (calls["n"] // 15) % 2 == 0 else 3)

    path = write_atari_demos("pong", sweep, 1500, seed=3, path=tmp_path / "p.parquet", max_steps=1500, view=(32, "max"))
    states, ram = load_view(path, 32, "max"), load_ram(path)
    z = encode(PongObjects(N_ACTIONS), states)
    names = variable_names()
    field = states[:, 1, FIELD_ROWS[0] : FIELD_ROWS[1]]
    drawn = {"player_y": (field[:, :, slice(*PLAYER_COLUMNS)] != BACKGROUND).any(axis=(1, 2)),
             "enemy_y": (field[:, :, slice(*ENEMY_COLUMNS)] != BACKGROUND).any(axis=(1, 2))}
    for name, (truth, present) in object_coordinates("pong", ram).items():
        ok = present.astype(bool) & ((z[:, names.index("ball_present")] > 0) if name.startswith("ball") else drawn[name])
        x = z[ok, names.index(name), None]
        r2 = r2_score(truth[ok], ridge_fit(x, truth[ok]).predict(x))
        assert ok.sum() > 200 and r2 > 0.9, (name, int(ok.sum()), r2)
