"""The games' RAM maps: OCAtari's formulas on hand-made RAM, and the mask of objects on screen."""

import numpy as np
import pytest

from causalcore.envs.atari_ram import RAM_COORDINATES, object_coordinates


def _ram(**bytes_: int) -> np.ndarray:
    ram = np.zeros((1, 128), np.uint8)
    for key, value in bytes_.items():
        ram[0, int(key[1:])] = value
    return ram


def test_pong_ball_is_absent_until_served():
    on = object_coordinates("pong", _ram(b49=100, b54=80, b51=60, b50=70))
    assert on["ball_x"][0][0] == 51 and on["ball_y"][0][0] == 66 and on["ball_x"][1][0]
    assert on["player_y"][0][0] == 47 and on["enemy_y"][0][0] == 55 and on["player_y"][1][0]
    off = object_coordinates("pong", _ram(b49=100, b54=0))
    assert not off["ball_x"][1][0] and not off["ball_y"][1][0]


def test_enduro_reads_byte_46_as_a_signed_drift():
    # OCAtari: x = 77 - (v >> 1) for v < 128, else 77 + ((255 - v) >> 1) + 2
    for byte, x in ((0, 77), (10, 72), (255, 79), (250, 81)):
        assert object_coordinates("enduro", _ram(b46=byte))["player_x"][0][0] == x
    # A car in slot 0 on the right (bits 16 and 1) at y = 150 - (b59 >> 3): x = int((2192 + 7 y) / 30) + drift
    car = object_coordinates("enduro", _ram(b27=17, b59=80, b46=254))  # y = 140, drift = -2
    assert car["car0_y"][0][0] == 140 and car["car0_x"][0][0] == (2192 + 7 * 140) // 30 - 2 and car["car0_x"][1][0]
    assert not car["car1_x"][1][0]  # byte 28 is zero: no car in slot 1


def test_upndown_objects_by_type():
    ram = _ram(b36=16, b40=30, b56=50, b37=3, b41=60, b57=70, b38=23, b39=27)
    got = object_coordinates("upndown", ram)
    assert got["player_x"][0][0] == 30 and got["player_y"][0][0] == 66 and got["player_x"][1][0]
    assert got["object0_x"][0][0] == 60 and got["object0_y"][0][0] == 86 and got["object0_x"][1][0]  # a truck
    assert not got["object1_x"][1][0] and got["object2_x"][1][0]  # 23: nothing; 27: a collectable


def test_every_game_of_the_study_has_a_map_and_others_get_a_clear_error():
    assert set(RAM_COORDINATES) == {"pong", "enduro", "upndown"}
    with pytest.raises(ValueError, match="no RAM map for 'hopper'"):
        object_coordinates("hopper", np.zeros((1, 128), np.uint8))
    with pytest.raises(ValueError, match=r"RAM snapshots \[n, 128\]"):
        object_coordinates("pong", np.zeros((1, 64), np.uint8))
