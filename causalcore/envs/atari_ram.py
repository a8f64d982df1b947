"""Where the Atari games keep their objects in the emulator's 128 bytes of RAM: the probes' ground truth.

Each game maps a RAM snapshot ``uint8 [n, 128]`` (``ale.getRAM()``) to named
object coordinates, in the raw 160x210 screen's pixels, with a mask of the
states where the object is on screen (a coordinate of an absent object is
not something a frame can show). The indices are taken as facts from:

- Pong: AtariARI (Anand et al. 2019, "Unsupervised State Representation
  Learning in Atari", its RAM annotations): ball x 49, ball y 54, player
  paddle y 51, enemy paddle y 50; the screen offsets and the ball's presence
  test (``ram[54] != 0 and ram[49] > 49``) from OCAtari's ``ocatari/ram/pong.py``.
- Enduro: OCAtari's ``ocatari/ram/enduro.py`` (Delfosse et al. 2023): the
  player's x from byte 46 (a signed drift), its y from byte 52; the oncoming
  cars in 7 depth slots, slot i present when byte 27+i is non-zero, its y
  from byte 59, its x from the slot's side bits and the drift.
- UpNDown: OCAtari's ``ocatari/ram/upndown.py``: the player present when byte
  36 is 16, at (byte 40, byte 56 + 16); three object slots i (trucks, flags,
  collectables), type byte 37+i (16..23 and 31 up: none), at (byte 41+i, byte 57+i + 16).

OCAtari is not a dependency (it pins numpy<2); its formulas are rewritten
here on integer arrays, with the same integer arithmetic.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

RAM_SIZE = 128


@dataclass(frozen=True)
class RamCoordinate:
    """One object coordinate: ``value(ram)`` [n] float64, ``present(ram)`` [n] bool (None: always on screen)."""

    name: str
    value: Callable[[np.ndarray], np.ndarray]
    present: Callable[[np.ndarray], np.ndarray] | None = None


def _byte(index: int, offset: int = 0) -> Callable[[np.ndarray], np.ndarray]:
    return lambda ram: ram[:, index].astype(np.float64) + offset


# --- Pong (AtariARI indices, OCAtari offsets) ---------------------------------------------


def _pong_ball_present(ram: np.ndarray) -> np.ndarray:
    return (ram[:, 54] != 0) & (ram[:, 49] > 49)


PONG = (
    RamCoordinate("ball_x", _byte(49, -49), _pong_ball_present),
    RamCoordinate("ball_y", _byte(54, -14), _pong_ball_present),
    RamCoordinate("player_y", _byte(51, -13)),
    RamCoordinate("enemy_y", _byte(50, -15)),
)


# --- Enduro (OCAtari) ------------------------------------------------------------------


def _signed(byte: np.ndarray) -> np.ndarray:
    return byte.astype(np.int64) - 256 * (byte >= 128)


def _enduro_player_x(ram: np.ndarray) -> np.ndarray:
    v = ram[:, 46].astype(np.int64)
    # OCAtari: 77 + ((~v) >> 1) + 2 when the sign bit is set (~ on a uint8: 255 - v), else 77 - (v >> 1)
    return np.where(v & 128, 77 + ((255 - v) >> 1) + 2, 77 - (v >> 1)).astype(np.float64)


def _enduro_car_y(slot: int) -> Callable[[np.ndarray], np.ndarray]:
    def y(ram: np.ndarray) -> np.ndarray:
        depth = 1.2 * ((18 - slot) * slot) + (ram[:, 59].astype(np.int64) >> 3) * (0.9**slot)
        return (150 - depth.astype(np.int64)).astype(np.float64)  # int() truncates; depth >= 0

    return y


def _enduro_car_x(slot: int) -> Callable[[np.ndarray], np.ndarray]:
    def x(ram: np.ndarray) -> np.ndarray:
        kind = ram[:, 27 + slot].astype(np.int64)
        y = _enduro_car_y(slot)(ram)
        drift = _signed(ram[:, 46])  # OCAtari's (-(v)) * (-1) on a numpy<2 uint8: the byte read as signed
        right = np.trunc((2192 + 7 * y) / 30) + drift
        left = np.trunc((6498 - 23 * y) / 60) + drift
        return np.where((kind & 16) == 0, 87.0, np.where(kind & 1, right, left))

    return x


def _enduro_car_present(slot: int) -> Callable[[np.ndarray], np.ndarray]:
    return lambda ram: ram[:, 27 + slot] != 0


ENDURO = (
    RamCoordinate("player_x", _enduro_player_x),
    RamCoordinate("player_y", _byte(52, 89)),
    *(c for i in range(7) for c in (
        RamCoordinate(f"car{i}_x", _enduro_car_x(i), _enduro_car_present(i)),
        RamCoordinate(f"car{i}_y", _enduro_car_y(i), _enduro_car_present(i)),
    )),
)  # fmt: skip


# --- UpNDown (OCAtari) -----------------------------------------------------------------


def _upndown_player_present(ram: np.ndarray) -> np.ndarray:
    return ram[:, 36] == 16


def _upndown_object_present(slot: int) -> Callable[[np.ndarray], np.ndarray]:
    def present(ram: np.ndarray) -> np.ndarray:
        kind = ram[:, 37 + slot]
        return (kind < 16) | ((kind > 23) & (kind < 31))  # trucks (<8), flags (<16), collectables (24..30)

    return present


UPNDOWN = (
    RamCoordinate("player_x", _byte(40), _upndown_player_present),
    RamCoordinate("player_y", _byte(56, 16), _upndown_player_present),
    *(c for i in range(3) for c in (
        RamCoordinate(f"object{i}_x", _byte(41 + i), _upndown_object_present(i)),
        RamCoordinate(f"object{i}_y", _byte(57 + i, 16), _upndown_object_present(i)),
    )),
)  # fmt: skip


RAM_COORDINATES: dict[str, tuple[RamCoordinate, ...]] = {"pong": PONG, "enduro": ENDURO, "upndown": UPNDOWN}


def ram_coordinates(env: str) -> tuple[RamCoordinate, ...]:
    """The object coordinates of a game's RAM."""
    if env not in RAM_COORDINATES:
        raise ValueError(f"no RAM map for {env!r}; the probes know {sorted(RAM_COORDINATES)}")
    return RAM_COORDINATES[env]


def object_coordinates(env: str, ram: np.ndarray) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Every coordinate of a game from RAM snapshots [n, 128]: name -> (value [n] float64, present [n] bool)."""
    ram = np.asarray(ram)
    if ram.ndim != 2 or ram.shape[1] != RAM_SIZE:
        raise ValueError(f"expected RAM snapshots [n, {RAM_SIZE}], got shape {list(ram.shape)}")
    out = {}
    for c in ram_coordinates(env):
        present = np.ones(len(ram), bool) if c.present is None else np.asarray(c.present(ram), bool)
        out[c.name] = (np.asarray(c.value(ram), np.float64), present)
    return out
