"""The mixed kNN estimator against closed-form mutual information (nats), and the Table 4.1 rows.

Sample sizes and tolerances are stated per test; every sample is drawn from a fixed seed.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from causalcore.data.demonstrations import Demonstrations
from causalcore.representation.mutual_information import (
    bits,
    conditional_mutual_information,
    conditional_mutual_information_columns,
    mutual_information,
)
from causalcore.studies.mutual_information_table import lagged, table_4_1_rows

N = 5000


def correlated_gaussians(rng: np.random.Generator, n: int, rho: float) -> tuple[np.ndarray, np.ndarray]:
    x = rng.standard_normal(n)
    return x, rho * x + math.sqrt(1 - rho**2) * rng.standard_normal(n)


@pytest.mark.parametrize("rho", [0.5, 0.8, 0.95])
def test_correlated_gaussians(rho):
    # I = -1/2 log(1 - rho^2); n = 5000, k = 3, tolerance ±0.05 nats.
    x, y = correlated_gaussians(np.random.default_rng(0), N, rho)
    assert mutual_information(x, y, k=3) == pytest.approx(-0.5 * math.log(1 - rho**2), abs=0.05)


def test_discrete_copied_into_continuous():
    # X uniform on {0..3}, Y = X as float: I = log 4; n = 5000, tolerance ±0.02 nats.
    x = np.random.default_rng(1).integers(0, 4, N)
    assert mutual_information(x[:, None], x.astype(np.float64)[:, None]) == pytest.approx(math.log(4), abs=0.02)


def test_independent_variables():
    # Continuous-continuous and continuous-discrete: I = 0; n = 5000, tolerance ±0.03 nats.
    rng = np.random.default_rng(2)
    assert mutual_information(rng.standard_normal(N), rng.standard_normal(N)) == pytest.approx(0.0, abs=0.03)
    assert mutual_information(rng.standard_normal(N), rng.integers(0, 3, N)) == pytest.approx(0.0, abs=0.03)


def test_discrete_cause_continuous_effect():
    # X uniform on {0..3}, Y | X uniform on [X, X + 2] (overlapping supports):
    # I = h(Y) - h(Y|X) = (1/4 log 8 + 3/4 log 4) - log 2 = 0.8664 nats; n = 5000, tolerance ±0.05.
    rng = np.random.default_rng(3)
    x = rng.integers(0, 4, N)
    y = x + 2 * rng.random(N)
    truth = 0.25 * math.log(8) + 0.75 * math.log(4) - math.log(2)
    assert mutual_information(x.astype(np.float64), y) == pytest.approx(truth, abs=0.05)


def test_discrete_continuous_mixture():
    # Gao et al.'s mixture: half the pairs Gaussian (correlation 0.9), half a binary symmetric
    # channel on {-1, +1} (flip probability 0.1). I = 1/2 (-1/2 log 0.19)
    # + 1/2 (log 2 + 0.9 log 0.9 + 0.1 log 0.1) + log 2 = 1.292 nats. Near the atoms the
    # estimate converges slowly from below (measured: 1.11, 1.15, 1.21 at n = 2000, 5000, 20000),
    # so at n = 5000 the tolerance is -0.25 / +0.05 nats; noisy KSG or binning fail it far worse.
    rng = np.random.default_rng(4)
    h = N // 2
    xc, yc = correlated_gaussians(rng, h, 0.9)
    xd = rng.integers(0, 2, h)
    yd = (xd + (rng.random(h) < 0.1)) % 2
    x = np.concatenate([xc, 2.0 * xd - 1])
    y = np.concatenate([yc, 2.0 * yd - 1])
    truth = 0.5 * (-0.5 * math.log(1 - 0.81)) + 0.5 * (math.log(2) + 0.9 * math.log(0.9) + 0.1 * math.log(0.1)) + math.log(2)
    estimate = mutual_information(x, y)
    assert truth - 0.25 < estimate < truth + 0.05


def test_conditional_mi_of_a_deterministic_function_of_the_conditioning_set():
    # X = z0 + z1 (a function of Z), A = 1[z0 + noise > 0]: I(X;A) > 0.1, I(X;A|Z) = 0.
    # n = 5000, tolerance ±0.03 nats; X a column of Z itself gives exactly 0 (no ties at rho_i).
    rng = np.random.default_rng(5)
    z = rng.standard_normal((N, 2))
    x = z[:, 0] + z[:, 1]
    a = (z[:, 0] + 0.5 * rng.standard_normal(N) > 0).astype(np.float64)
    assert mutual_information(x, a) > 0.1
    assert conditional_mutual_information(x, a, z) == pytest.approx(0.0, abs=0.03)
    assert conditional_mutual_information(z[:, :1], a, z) == pytest.approx(0.0, abs=1e-12)


def test_conditional_mi_gaussian_closed_form():
    # X = Z + e1, Y = Z + e2, corr(e1, e2) = 0.8: I(X;Y|Z) = -1/2 log(1 - 0.64) = 0.511 nats;
    # with independent noises I(X;Y|Z) = 0 although I(X;Y) = 1/2 log(4/3) > 0. n = 5000, ±0.05.
    rng = np.random.default_rng(6)
    z = rng.standard_normal(N)
    e1, e2 = correlated_gaussians(rng, N, 0.8)
    assert conditional_mutual_information(z + e1, z + e2, z) == pytest.approx(-0.5 * math.log(0.36), abs=0.05)
    u, v = z + rng.standard_normal(N), z + rng.standard_normal(N)
    assert mutual_information(u, v) == pytest.approx(0.5 * math.log(4 / 3), abs=0.05)
    assert conditional_mutual_information(u, v, z) == pytest.approx(0.0, abs=0.03)


def test_conditional_mi_mixed():
    # Z uniform on {0, 1, 2}, X = Z + N(0, 1), A = 1[X > Z] (discrete): I(X;A|Z) = H(A|Z) = log 2.
    # n = 5000, tolerance ±0.05 nats.
    rng = np.random.default_rng(7)
    z = rng.integers(0, 3, N).astype(np.float64)
    x = z + rng.standard_normal(N)
    a = (x > z).astype(np.float64)
    assert conditional_mutual_information(x, a, z) == pytest.approx(math.log(2), abs=0.05)


def test_columns_path_matches_the_kd_tree_path():
    # The brute-force, shared-work path (used for Hopper) gives the kd-tree path's numbers,
    # ties included; n = 2000, agreement to 1e-12 nats.
    rng = np.random.default_rng(8)
    n = 2000
    z = np.hstack([rng.standard_normal((n, 2)), rng.integers(0, 3, (n, 1))])
    a = rng.integers(0, 3, n).astype(np.float64)
    x = np.stack([z[:, 0] + z[:, 1], rng.integers(0, 2, n), z[:, 2], rng.standard_normal(n) + a], axis=1)
    expected = [conditional_mutual_information(x[:, c], a, z) for c in range(x.shape[1])]
    got = conditional_mutual_information_columns(x, a, z, chunk_elements=50_000)  # several row blocks
    np.testing.assert_allclose(got, expected, rtol=0, atol=1e-12)


def test_bits_and_bad_input():
    assert bits(math.log(4)) == pytest.approx(2.0)
    with pytest.raises(ValueError, match="samples"):
        mutual_information(np.zeros(10), np.zeros(9))
    with pytest.raises(ValueError, match="more samples than k"):
        mutual_information(np.arange(3.0), np.arange(3.0), k=3)
    with pytest.raises(ValueError, match="positive integer"):
        mutual_information(np.arange(10.0), np.arange(10.0), k=0)
    with pytest.raises(ValueError, match="NaN"):
        mutual_information(np.array([0.0, np.nan, 1, 2, 3]), np.arange(5.0), k=1)


def fake_mountaincar(n_episodes: int = 30, length: int = 60, seed: int = 0) -> Demonstrations:
    """MountainCar-shaped demonstrations: a deterministic 2-D state driven by a state-feedback policy."""
    rng = np.random.default_rng(seed)
    parts = []
    for episode in range(n_episodes):
        p, v, prev = rng.uniform(-0.6, -0.4), 0.0, 1
        for t in range(length):
            a = int(np.clip(np.sign(v + 0.001 * rng.standard_normal()) + 1, 0, 2))
            parts.append((episode, t, p, v, prev, a))
            v = float(np.clip(v + (a - 1) * 0.001 - 0.0025 * math.cos(3 * p), -0.07, 0.07))
            p, prev = float(np.clip(p + v, -1.2, 0.6)), a
    ep, step, p, v, prev, a = (np.array(c) for c in zip(*parts, strict=True))
    return Demonstrations(
        episode=ep.astype(np.int32),
        step=step.astype(np.int32),
        obs=np.stack([p, v], axis=1).astype(np.float32),
        prev_action=prev.astype(np.float32)[:, None],
        action=a.astype(np.int64),
        reward=-np.ones(len(ep), dtype=np.float32),
    )


def test_lagged_aligns_within_episodes():
    demos = fake_mountaincar(n_episodes=3, length=5)
    x_t, a_t, s_prev, a_prev = lagged(demos)
    assert len(x_t) == 3 * 4  # each episode's first step dropped
    np.testing.assert_array_equal(a_prev[:, 0], x_t[:, 2])  # A_{t-1} is the confounded state's nuisance
    np.testing.assert_array_equal(s_prev[:4], demos.obs[:4])
    np.testing.assert_array_equal(x_t[:4, :2], demos.obs[1:5])


def test_table_4_1_rows():
    rows = table_4_1_rows(fake_mountaincar(), "mountaincar", k=3)
    assert [r["variable"] for r in rows] == ["position", "velocity", "prev_action"]
    assert [r["is_cause"] for r in rows] == [True, True, False]
    assert all(set(r) == {"env", "variable", "is_cause", "mi", "conditional_mi"} for r in rows)
    # Deterministic dynamics: every variable informs the action, none does given (S_{t-1}, A_{t-1}).
    # (The fake policy reads the velocity only, so the position informs it little.)
    mi = {r["variable"]: r["mi"] for r in rows}
    assert mi["velocity"] > 0.5 and mi["prev_action"] > 0.5 and mi["position"] > 0.0
    assert all(abs(r["conditional_mi"]) < 0.05 for r in rows)
    with pytest.raises(ValueError, match="variable names"):
        table_4_1_rows(fake_mountaincar(n_episodes=2), "mountaincar", names=["a", "b"])


def test_table_4_1_rows_continuous_actions():
    # Hopper-shaped (11-D state, 3-D torques; 18 joint dimensions: the shared-work path), n = 600.
    rng = np.random.default_rng(9)
    n, length = 600, 200
    obs = rng.standard_normal((n, 11)).astype(np.float32)
    action = np.tanh(obs[:, :3]).astype(np.float32)
    step = (np.arange(n) % length).astype(np.int32)
    prev = np.vstack([np.zeros((1, 3), np.float32), action[:-1]])
    prev[step == 0] = 0.0
    demos = Demonstrations(
        episode=(np.arange(n) // length).astype(np.int32), step=step, obs=obs,
        prev_action=prev, action=action, reward=np.zeros(n, np.float32),
    )
    rows = table_4_1_rows(demos, "hopper")
    assert [r["variable"] for r in rows] == [f"obs_{i}" for i in range(11)] + [f"prev_action_{j}" for j in range(3)]
    assert [r["is_cause"] for r in rows] == [True] * 11 + [False] * 3
    assert min(r["mi"] for r in rows[:3]) > 1.0 > max(abs(r["mi"]) for r in rows[3:])
