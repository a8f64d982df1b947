"""Mutual information of mixed discrete/continuous variables, and Table 4.1 (thesis section 4.1).

The estimator is the mixed k-nearest-neighbour estimator of Gao, Kannan, Oh
and Viswanath, "Estimating Mutual Information for Discrete-Continuous
Mixtures" (NeurIPS 2017, Algorithm 1), with the conventions of the authors'
released code (``mixed.py``, ``Mixed_KSG``). For each sample i, in the
max-norm:

- rho_i: the distance from (x_i, y_i) to its k-th nearest neighbour in the
  joint space (i itself not counted);
- if rho_i > 0: k_i = k, and n_x,i (n_y,i) = the number of samples j, i
  included, with |x_i - x_j| < rho_i (|y_i - y_j| < rho_i);
- if rho_i = 0 (a discrete atom): k_i, n_x,i, n_y,i = the number of samples,
  i included, that tie with sample i in the joint space, in x, in y;
- I(X;Y) = mean_i [ psi(k_i) + log N - psi(n_x,i) - psi(n_y,i) ]  (nats).

Algorithm 1 of the paper, as we read it, writes the same estimator with
counts that exclude i and use ``<= rho_i``, and ``log(n + 1)`` for
``psi(n)``: both agree at the atoms up to O(1/n) and are consistent. We follow
the released code because on continuous data it is the KSG estimator of
Kraskov et al. (2004, their estimator 1; log N for psi(N)), whereas ``<=``
counts with ``log(n + 1)`` add a bias of order -1/n_x per sample, visible at
strong dependence (correlated Gaussians, n = 5000, k = 3: 0.491 against 0.519
here for a true 0.511 nats at rho = 0.8; 1.127 against 1.164 for 1.164 at 0.95).
On purely discrete data it is the plug-in estimator up to O(1/n) terms. Near
atoms of a mixture it converges slowly (tests/causalcore/test_mutual_information.py).

Conditional mutual information is estimated directly, not by the chain rule:
the same neighbourhoods in the joint (x, y, z) space (the conditional KSG
estimator of Frenzel and Pompe, 2007, with Gao et al.'s rule for atoms, as in
Mesner and Shalizi, 2021):

    I(X;Y|Z) = mean_i [ psi(k_i) - psi(n_xz,i) - psi(n_yz,i) + psi(n_z,i) ].

The chain rule I(X;Y,Z) - I(X;Z) subtracts two estimates whose biases need not
cancel; it fails worst exactly where Table 4.1 needs it, when X is a
deterministic function of Z (then I(X;Z) is infinite). When X is one of the
columns of Z the direct estimator returns 0, up to ties at distance rho_i.

Scaling: every column is standardized (zero mean, unit standard deviation;
constant columns are only centred) before the neighbour search. Mutual
information is invariant under a rescaling of each variable, but the
max-norm neighbourhoods mix dimensions, so the columns need comparable
scales. Ties survive standardization, so discrete columns stay discrete.

Estimates are in nats (``bits`` converts); like every kNN estimate they can
come out slightly negative when the true value is 0. Neighbour searches use
``scipy.spatial.cKDTree`` and are vectorized; N = 20000 samples in a few
dimensions take well under a second per estimate; in many dimensions
``conditional_mutual_information_columns`` shares the work between variables.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.spatial import cKDTree
from scipy.special import digamma

# Table 4.1 of the thesis: confounded MountainCar, in bits: variable -> (I(X;A), I(X;A|S_{t-1},A_{t-1})).
THESIS_TABLE_4_1 = {
    "position": (0.377, 0.013),
    "velocity": (0.707, 0.019),
    "prev_action": (0.654, 0.027),
}

# Above this many joint dimensions kd-trees search no faster than brute force (Table 4.1 rows).
KD_TREE_MAX_DIMS = 8


def bits(nats: float) -> float:
    """Convert an information quantity from nats to bits."""
    return nats / math.log(2.0)


def mutual_information(x: np.ndarray, y: np.ndarray, k: int = 3) -> float:
    """I(X;Y) in nats from paired samples; x: [n, dx], y: [n, dy] (1-D arrays are one column)."""
    x, y = _prepare(k, x=x, y=y)
    n = len(x)
    xy = np.hstack([x, y])
    rho, k_i = _joint_neighbourhood(xy, k)
    n_x = _count_within(x, rho)
    n_y = _count_within(y, rho)
    return float(np.mean(digamma(k_i) + math.log(n) - digamma(n_x) - digamma(n_y)))


def conditional_mutual_information(x: np.ndarray, y: np.ndarray, z: np.ndarray, k: int = 3) -> float:
    """I(X;Y|Z) in nats by the direct conditional kNN estimator (module docstring); z: [n, dz]."""
    x, y, z = _prepare(k, x=x, y=y, z=z)
    rho, k_i = _joint_neighbourhood(np.hstack([x, y, z]), k)
    n_xz = _count_within(np.hstack([x, z]), rho)
    n_yz = _count_within(np.hstack([y, z]), rho)
    n_z = _count_within(z, rho)
    return float(np.mean(digamma(k_i) - digamma(n_xz) - digamma(n_yz) + digamma(n_z)))


def conditional_mutual_information_columns(
    x: np.ndarray, y: np.ndarray, z: np.ndarray, k: int = 3, *, chunk_elements: int = 2_000_000
) -> np.ndarray:
    """I(X_c;Y|Z) in nats for every column c of x [n, m]: the same estimator, shared work.

    Brute force in blocks of rows: the max-norm distances within y and z are
    computed once per block and reused for every column, so the cost is
    O(n^2 (d_y + d_z + 8 m)) instead of m kd-tree searches, which degrade to
    brute force anyway once y and z span more than a few dimensions (Hopper:
    11 state + 3 action + 3 previous action). Gives the same numbers as
    ``conditional_mutual_information`` on each column (a test checks it).
    """
    x, y, z = _prepare(k, x=x, y=y, z=z)
    n, m = x.shape
    rows = max(1, chunk_elements // n)
    at_zero = np.nextafter(0.0, 1.0)  # "d < at_zero" is "d == 0" for distances
    xi = np.zeros((n, m))
    for start in range(0, n, rows):
        block = slice(start, min(start + rows, n))
        d_z = _max_norm_distances(z[block], z)  # [b, n]
        d_yz = np.maximum(d_z, _max_norm_distances(y[block], y))
        for c in range(m):
            d_x = np.abs(x[block, c : c + 1] - x[:, c][None, :])  # [b, n]
            d_xyz = np.maximum(d_x, d_yz)
            rho = np.partition(d_xyz, k, axis=1)[:, k : k + 1]  # k-th neighbour; i itself is at 0
            limit = np.where(rho > 0.0, rho, at_zero)
            k_i = np.where(rho[:, 0] > 0.0, float(k), (d_xyz < at_zero).sum(axis=1))
            n_xz = (np.maximum(d_x, d_z) < limit).sum(axis=1)
            n_yz = (d_yz < limit).sum(axis=1)
            n_z = (d_z < limit).sum(axis=1)
            xi[block, c] = digamma(k_i) - digamma(n_xz) - digamma(n_yz) + digamma(n_z)
    return xi.mean(axis=0)


def _max_norm_distances(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """[len(a), len(b)] max-norm distances, one coordinate at a time (no [a, b, d] temporary)."""
    out = np.abs(a[:, :1] - b[:, 0][None, :])
    for j in range(1, a.shape[1]):
        np.maximum(out, np.abs(a[:, j : j + 1] - b[:, j][None, :]), out=out)
    return out


def _prepare(k: int, **arrays: np.ndarray) -> list[np.ndarray]:
    """Validated, standardized float64 columns: [n, d] per variable."""
    if not isinstance(k, int | np.integer) or k < 1:
        raise ValueError(f"k (neighbours) must be a positive integer, got {k!r}")
    out = []
    n = None
    for name, a in arrays.items():
        a = np.asarray(a, dtype=np.float64)
        if a.ndim == 1:
            a = a[:, None]
        if a.ndim != 2 or a.shape[1] == 0:
            raise ValueError(f"{name} must be a [n, d] array with d >= 1, got shape {a.shape}")
        if n is None:
            n = len(a)
        elif len(a) != n:
            raise ValueError(f"{name} has {len(a)} samples, x has {n}: pass paired samples")
        if not np.all(np.isfinite(a)):
            raise ValueError(f"{name} holds NaN or infinite values")
        out.append(_standardize(a))
    if n <= k:
        raise ValueError(f"need more samples than k: got {n} samples for k={k}")
    return out


def _standardize(a: np.ndarray) -> np.ndarray:
    # Column by column on contiguous copies, so that equal columns of different arrays (X and
    # the same variable inside Z) come out bit-identical, and their distances tie exactly.
    out = np.empty_like(a)
    for c in range(a.shape[1]):
        column = np.ascontiguousarray(a[:, c])
        std = column.std()
        out[:, c] = (column - column.mean()) / (std if std > 0 else 1.0)
    return out


def _joint_neighbourhood(joint: np.ndarray, k: int) -> tuple[np.ndarray, np.ndarray]:
    """rho_i (k-th neighbour distance, max-norm) and k_i (k, or the tie count at atoms)."""
    tree = cKDTree(joint)
    dist, _ = tree.query(joint, k=k + 1, p=np.inf)  # [n, k+1]; i itself is at distance 0
    rho = dist[:, k]
    k_i = np.full(len(joint), float(k))
    atoms = rho == 0.0
    if atoms.any():
        k_i[atoms] = tree.query_ball_point(joint[atoms], r=0.0, p=np.inf, return_length=True)
    return rho, k_i


def _count_within(points: np.ndarray, rho: np.ndarray) -> np.ndarray:
    """Samples j (i included) with distance < rho_i, or == 0 where rho_i = 0."""
    # The largest float below rho_i turns cKDTree's inclusive ball into a strict one;
    # max-norm distances are exact differences of coordinates, so no other slack is needed.
    radius = np.where(rho > 0.0, np.nextafter(rho, 0.0), 0.0)
    tree = cKDTree(points)
    return tree.query_ball_point(points, r=radius, p=np.inf, return_length=True).astype(np.float64)
