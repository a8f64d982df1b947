"""The confusing MDP of thesis chapter 2 (sections 2.3-2.4, Fig 2.4-2.6), solved exactly.

State: P, a person in front of the car, and L, the brake light, each coded
+1 (True) / -1 (False). Action: B, brake or not. Dynamics: P flips with
probability ``flip_prob`` (1/100) per step, else stays; L at t+1 is on exactly
when the action at t was to brake. Reward: -100 when a person is present and
the car does not brake, -10 when it brakes with no person, 0 otherwise.

The expert brakes exactly when a person is present (pi_{inf,0}); the imitators
are pi_{alpha,beta}(B | P, L) = sigmoid(alpha * P + beta * L) (eq. 2.2). For
each imitator three numbers, all from exact linear algebra on the two Markov
chains over (P, L), no sampling:

- ``demo_accuracy``: P(imitator's action = expert's action), states drawn from
  the *expert's* stationary distribution (accuracy on demonstrations);
- ``rollout_accuracy``: the same agreement over the *imitator's* own stationary
  distribution (accuracy on roll-outs);
- ``reward``: the imitator's stationary mean reward per step.

Stationary distributions come from the GTH algorithm (Grassmann, Taksar and
Heyman 1985), Gaussian elimination on the chain that only adds and multiplies
non-negative numbers. A saturated sigmoid makes a chain nearly decomposable
(the light stays on with probability 1 - 1e-9, say), where solving
``(T^T - I) pi = 0`` directly loses every digit; GTH keeps full relative
accuracy there. A chain that is exactly reducible in float64 (a brake
probability rounded to exactly 0 or 1) falls back to least squares with the
normalisation row, and one with two closed classes (no unique stationary
distribution) is refused with a one-line error.

State index ``s = 2 * [P = +1] + [L = +1]``; action index ``a = [B = brake]``.
A policy is an array ``(..., 4, 2)`` of probabilities ``pi[..., s, a]``.
Only :func:`sample_trajectories` (for the Fig 2.5-style figure) samples, with
a numpy ``Generator`` passed in.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

# (P, L) of each state index, coded +1 / -1.
PERSON = np.array([-1.0, -1.0, 1.0, 1.0])
LIGHT = np.array([-1.0, 1.0, -1.0, 1.0])
STATE_NAMES = ("P=-1,L=-1", "P=-1,L=+1", "P=+1,L=-1", "P=+1,L=+1")
N_STATES = 4
NOT_BRAKE, BRAKE = 0, 1
# The expert's action in each state: brake iff a person is present.
EXPERT_ACTION = np.array([NOT_BRAKE, NOT_BRAKE, BRAKE, BRAKE])
# Beyond |logit| ~ 745 the sigmoid's tail underflows to exactly 0 in float64 and
# chains split in two; a grid's corner has |logit| = 2 * range.
MAX_RANGE = 300.0
MAX_RESOLUTION = 2001
_CHUNK = 1 << 16  # imitators per vectorised batch (bounded memory on big grids)
# The causally confused region of section 2.3: high accuracy on demonstrations, low on roll-outs.
CONFUSED_DEMO_MIN = 0.8
CONFUSED_ROLLOUT_MAX = 0.2


@dataclass(frozen=True, kw_only=True)
class ConfusingMDP:
    """The parameters of the confusing MDP; defaults are the thesis's (section 2.3)."""

    flip_prob: float = 0.01
    reward_no_brake_person: float = -100.0  # a person is present and the car does not brake
    reward_brake_no_person: float = -10.0  # the car brakes with no person

    def __post_init__(self) -> None:
        p = self.flip_prob
        if not isinstance(p, int | float) or not math.isfinite(p) or not 0.0 < p < 1.0:
            raise ValueError(
                f"flip probability must lie strictly between 0 and 1 (the person chain must mix), got {p!r}"
            )
        for name in ("reward_no_brake_person", "reward_brake_no_person"):
            value = getattr(self, name)
            if not isinstance(value, int | float) or not math.isfinite(value):
                raise ValueError(f"{name} must be a finite number, got {value!r}")

    def person_kernel(self) -> np.ndarray:
        """(4, 4): P(P' | P) between state indices; P evolves regardless of the action."""
        same = PERSON[:, None] == PERSON[None, :]
        return np.where(same, 1.0 - self.flip_prob, self.flip_prob)

    def rewards(self) -> np.ndarray:
        """(4, 2): r[s, a]."""
        r = np.zeros((N_STATES, 2))
        r[PERSON > 0, NOT_BRAKE] = self.reward_no_brake_person
        r[PERSON < 0, BRAKE] = self.reward_brake_no_person
        return r


class Metrics(NamedTuple):
    """The three answers of section 2.3 for each imitator (arrays of the imitators' shape)."""

    demo_accuracy: np.ndarray
    rollout_accuracy: np.ndarray
    reward: np.ndarray


def sigmoid(x: np.ndarray) -> np.ndarray:
    """1 / (1 + exp(-x)) without overflow; tiny tails stay tiny (not rounded via 1 - sigmoid(-x))."""
    return np.exp(-np.logaddexp(0.0, -np.asarray(x, dtype=float)))


def imitator_policy(alpha, beta) -> np.ndarray:
    """eq. 2.2: pi[..., s, a] with P(brake | P, L) = sigmoid(alpha P + beta L); ``(..., 4, 2)``.

    Infinite parameters are allowed where the logits stay defined: (inf, 0) is the expert.
    """
    alpha = np.asarray(alpha, dtype=float)
    beta = np.asarray(beta, dtype=float)
    if np.isnan(alpha).any() or np.isnan(beta).any():
        raise ValueError("alpha and beta must be numbers, got NaN")
    with np.errstate(invalid="ignore"):
        logits = alpha[..., None] * PERSON + beta[..., None] * LIGHT  # (..., 4)
    if np.isnan(logits).any():
        raise ValueError("alpha and beta cannot both be infinite: the brake probability is undefined")
    return np.stack([sigmoid(-logits), sigmoid(logits)], axis=-1)  # (..., 4, 2)


def expert_policy() -> np.ndarray:
    """(4, 2): brake iff a person is present (pi_{inf,0})."""
    return np.eye(2)[EXPERT_ACTION]


def constant_policy(brake_prob: float) -> np.ndarray:
    """(4, 2): brake with the same probability in every state (1: always, 0: never)."""
    if not 0.0 <= brake_prob <= 1.0:
        raise ValueError(f"a brake probability lies in [0, 1], got {brake_prob!r}")
    return np.tile([1.0 - brake_prob, brake_prob], (N_STATES, 1))


def transition_matrix(mdp: ConfusingMDP, policy: np.ndarray) -> np.ndarray:
    """T[..., s, s'] = P(P' | P) * pi(B = [L' = +1] | s): the light shows the last action."""
    policy = np.asarray(policy, dtype=float)
    if policy.shape[-2:] != (N_STATES, 2):
        raise ValueError(f"a policy has shape (..., 4, 2), got {policy.shape}")
    light_next = (LIGHT > 0).astype(int)  # the action that puts the light of s' where it is
    return mdp.person_kernel() * policy[..., :, light_next]  # (..., 4, 4)


def stationary_distribution(transition: np.ndarray) -> np.ndarray:
    """The unique stationary distribution of each chain in ``(..., n, n)``; ``(..., n)``.

    GTH state reduction (no subtractions, so nearly decomposable chains keep
    their digits); an exactly reducible chain falls back to least squares on
    ``[(T^T - I); 1^T] pi = [0; 1]``, and two closed classes raise ValueError.
    """
    a = np.array(transition, dtype=float)  # a copy: reduced in place
    n = a.shape[-1]
    if a.shape[-2] != n or n < 1:
        raise ValueError(f"a transition matrix is square, got shape {a.shape}")
    zero_pivot = np.zeros(a.shape[:-2], dtype=bool)
    for k in range(n - 1, 0, -1):
        out = a[..., k, :k].sum(axis=-1)  # probability of leaving k for a lower state
        zero_pivot |= out <= 0.0
        out = np.where(out > 0.0, out, 1.0)
        a[..., :k, k] /= out[..., None]
        a[..., :k, :k] += a[..., :k, k, None] * a[..., k, None, :k]
    pi = np.zeros(a.shape[:-1])
    pi[..., 0] = 1.0
    for k in range(1, n):
        pi[..., k] = (pi[..., :k] * a[..., :k, k]).sum(axis=-1)
    pi /= pi.sum(axis=-1, keepdims=True)
    if zero_pivot.any():
        pi[zero_pivot] = _stationary_lstsq(np.asarray(transition, dtype=float)[zero_pivot])
    return pi


def _stationary_lstsq(transition: np.ndarray) -> np.ndarray:
    """For chains with exact zeros that GTH cannot reduce: (batch, n, n) -> (batch, n)."""
    n = transition.shape[-1]
    system = np.swapaxes(transition, -1, -2) - np.eye(n)  # (batch, n, n)
    singular = np.linalg.svd(system, compute_uv=False)  # descending
    if (singular[..., -2] < 1e-10).any():
        raise ValueError(
            "a policy splits the chain into two closed classes (no unique stationary distribution): "
            "its brake probabilities round to exactly 0 and 1; use smaller parameters"
        )
    augmented = np.concatenate([system, np.ones((len(system), 1, n))], axis=-2)  # (batch, n+1, n)
    target = np.zeros((n + 1, 1))
    target[-1] = 1.0
    pi = np.stack([np.linalg.lstsq(m, target, rcond=None)[0][:, 0] for m in augmented])
    pi = np.clip(pi, 0.0, None)
    return pi / pi.sum(axis=-1, keepdims=True)


def agreement(policy: np.ndarray, states: np.ndarray) -> np.ndarray:
    """P(policy's action = expert's action) with states drawn from ``states`` (..., 4)."""
    agree = policy[..., np.arange(N_STATES), EXPERT_ACTION]  # (..., 4): pi(expert's action | s)
    return (states * agree).sum(axis=-1)


def mean_reward(mdp: ConfusingMDP, policy: np.ndarray, states: np.ndarray) -> np.ndarray:
    """E[r(s, a)] with s ~ ``states`` and a ~ policy(s)."""
    return (states * (policy * mdp.rewards()).sum(axis=-1)).sum(axis=-1)


def expert_stationary(mdp: ConfusingMDP) -> np.ndarray:
    """(4,): the expert's state distribution, the demonstrations' (L_{t+1} = P_t)."""
    return stationary_distribution(transition_matrix(mdp, expert_policy()))


def evaluate_policy(mdp: ConfusingMDP, policy: np.ndarray) -> Metrics:
    """The three metrics of any policies ``(..., 4, 2)`` (not only those of eq. 2.2)."""
    policy = np.asarray(policy, dtype=float)
    demos = expert_stationary(mdp)
    rollouts = stationary_distribution(transition_matrix(mdp, policy))  # (..., 4)
    return Metrics(
        demo_accuracy=agreement(policy, demos),
        rollout_accuracy=agreement(policy, rollouts),
        reward=mean_reward(mdp, policy, rollouts),
    )


def evaluate(mdp: ConfusingMDP, alpha, beta) -> Metrics:
    """The metrics of the imitators pi_{alpha,beta} (eq. 2.2); alpha and beta broadcast."""
    return evaluate_policy(mdp, imitator_policy(alpha, beta))


def check_grid(resolution: int, half_range: float) -> None:
    """A grid needs two points a side (for contours) and a range whose sigmoids stay above zero."""
    if isinstance(resolution, bool) or not isinstance(resolution, int | np.integer) or resolution <= 0:
        raise ValueError(f"the grid resolution must be a positive integer, got {resolution!r}")
    if resolution < 2:
        raise ValueError(f"the grid resolution must be at least 2 points a side (contours), got {resolution}")
    if resolution > MAX_RESOLUTION:
        raise ValueError(f"the grid resolution is at most {MAX_RESOLUTION} points a side, got {resolution}")
    if not isinstance(half_range, int | float) or not math.isfinite(half_range) or half_range <= 0:
        raise ValueError(f"the grid range must be a positive number, got {half_range!r}")
    if half_range > MAX_RANGE:
        raise ValueError(
            f"the grid range is at most {MAX_RANGE:g} (beyond it sigmoids underflow to exactly 0 "
            f"in float64), got {half_range:g}"
        )


def evaluate_grid(mdp: ConfusingMDP, resolution: int = 101, half_range: float = 10.0) -> dict[str, np.ndarray]:
    """Fig 2.6: all imitators on a ``resolution`` x ``resolution`` grid over [-R, R]^2.

    Returns flat columns ``alpha, beta, demo_accuracy, rollout_accuracy, reward``
    (alpha-major order), computed in bounded-memory batches.
    """
    check_grid(resolution, half_range)
    axis = np.linspace(-half_range, half_range, resolution)
    alpha, beta = (g.ravel() for g in np.meshgrid(axis, axis, indexing="ij"))
    columns = {"alpha": alpha, "beta": beta}
    parts = [evaluate(mdp, alpha[i : i + _CHUNK], beta[i : i + _CHUNK]) for i in range(0, len(alpha), _CHUNK)]
    for name in Metrics._fields:
        columns[name] = np.concatenate([getattr(m, name) for m in parts])
    return columns


def causally_confused(
    demo_accuracy, rollout_accuracy, demo_min: float = CONFUSED_DEMO_MIN, rollout_max: float = CONFUSED_ROLLOUT_MAX
) -> np.ndarray:
    """The region of section 2.3: imitators that mostly agree with the expert on the
    demonstrations (``>= demo_min``) yet mostly disagree on their own roll-outs (``<= rollout_max``)."""
    return (np.asarray(demo_accuracy) >= demo_min) & (np.asarray(rollout_accuracy) <= rollout_max)


def named_imitators() -> dict[str, np.ndarray]:
    """The policies a summary reports, by name: the expert, an expert-like and a confused imitator, constants."""
    return {
        "expert (inf, 0)": expert_policy(),
        "expert-like (10, 0)": imitator_policy(10.0, 0.0),
        "confused (-8, 10)": imitator_policy(-8.0, 10.0),
        "always brake": constant_policy(1.0),
        "never brake": constant_policy(0.0),
    }


# Fig 2.5 data: one row per policy and time step.
TRAJECTORY_COLUMNS = ("policy", "t", "person", "light", "brake")


def sample_trajectories(
    mdp: ConfusingMDP,
    policies: dict[str, np.ndarray],
    steps: int,
    rng: np.random.Generator,
    start: tuple[int, int] = (-1, -1),
) -> dict[str, np.ndarray]:
    """Fig 2.5: sampled trajectories of each policy, all under the same person path.

    P evolves independently of the actions, so one P path serves every policy
    (common random numbers: the rows differ only by how each policy reacts).
    ``start`` is (P_0, L_0) in +1/-1. Returns flat columns ``TRAJECTORY_COLUMNS``.
    """
    if steps <= 0:
        raise ValueError(f"a trajectory needs a positive number of steps, got {steps}")
    if any(v not in (-1, 1) for v in start):
        raise ValueError(f"the start state is (P, L) in +1/-1, got {start}")
    flips = rng.random(steps - 1) < mdp.flip_prob
    person = start[0] * np.cumprod(np.concatenate([[1], np.where(flips, -1, 1)]))  # (steps,)
    columns: dict[str, list] = {name: [] for name in TRAJECTORY_COLUMNS}
    for name, policy in policies.items():
        policy = np.asarray(policy, dtype=float)
        light = np.empty(steps, dtype=int)
        brake = np.empty(steps, dtype=bool)
        light[0] = start[1]
        uniforms = rng.random(steps)
        for t in range(steps):
            s = 2 * int(person[t] > 0) + int(light[t] > 0)
            brake[t] = uniforms[t] < policy[s, BRAKE]
            if t + 1 < steps:
                light[t + 1] = 1 if brake[t] else -1
        columns["policy"] += [name] * steps
        columns["t"] += list(range(steps))
        columns["person"] += list(person > 0)
        columns["light"] += list(light > 0)
        columns["brake"] += list(brake)
    return {name: np.asarray(values) for name, values in columns.items()}
