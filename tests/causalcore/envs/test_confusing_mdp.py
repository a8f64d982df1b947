"""The confusing MDP of chapter 2: exact values against hand derivations and an independent simulation.

Notation: f = flip probability, s(x) = sigmoid(x), states ordered
(P, L) = (-,-), (-,+), (+,-), (+,+) as in the module. Two facts used throughout:

* P evolves on its own (a symmetric two-state chain), whatever the policy, so
  its stationary marginal is (1/2, 1/2) for every policy.
* Any eq. 2.2 imitator is symmetric under (P, L, B) -> (-P, -L, not B):
  pi(not brake | P, L) = s(-aP - bL) = pi(brake | -P, -L), the dynamics are
  unchanged and so is the expert. Hence its stationary distribution satisfies
  pi(P, L) = pi(-P, -L), and q1 = P(person, no brake) equals q2 = P(no person,
  brake). Disagreeing with the expert is exactly q1 + q2, so
  rollout accuracy = 1 - 2q and reward = r1 q + r2 q = (r1 + r2)/2 (1 - rollout accuracy).
"""

from __future__ import annotations

import math
import subprocess
import sys

import numpy as np
import pytest

from causalcore.envs import confusing_mdp as cm

MDP = cm.ConfusingMDP()


def s(x: float) -> float:
    return 1.0 / (1.0 + math.exp(-x))


# --- the expert -------------------------------------------------------------


@pytest.mark.parametrize("f", [0.01, 0.2, 0.5, 0.9])
def test_expert_stationary_distribution_by_hand(f):
    # The expert brakes iff P_t = +1, so L_{t+1} = P_t. The stationary pair
    # (P_{t+1}, L_{t+1}) = (P_{t+1}, P_t): P_t is +-1 with probability 1/2 and
    # P_{t+1} = P_t with probability 1 - f. So pi(P = L) = (1 - f)/2 each and
    # pi(P != L) = f/2 each. The chain is ergodic for f in (0, 1): every state
    # reaches both values of P in one step, and (+,+) -> (+,+) has probability
    # 1 - f > 0 (aperiodic), so this distribution is the unique one.
    pi = cm.expert_stationary(cm.ConfusingMDP(flip_prob=f))
    np.testing.assert_allclose(pi, [(1 - f) / 2, f / 2, f / 2, (1 - f) / 2], rtol=1e-13, atol=1e-15)


def test_expert_metrics_and_its_limit_in_the_class():
    # The expert agrees with itself and never pays: accuracy 1, reward 0.
    m = cm.evaluate_policy(MDP, cm.expert_policy())
    assert (float(m.demo_accuracy), float(m.rollout_accuracy), float(m.reward)) == (1.0, 1.0, 0.0)
    # pi_{inf,0} of eq. 2.2 is the expert itself.
    np.testing.assert_array_equal(cm.imitator_policy(np.inf, 0.0), cm.expert_policy())
    m = cm.evaluate(MDP, np.inf, 0.0)
    assert (float(m.demo_accuracy), float(m.rollout_accuracy), float(m.reward)) == (1.0, 1.0, 0.0)


# --- constant policies ------------------------------------------------------


@pytest.mark.parametrize("f", [0.01, 0.3])
def test_always_and_never_brake_by_hand(f):
    mdp = cm.ConfusingMDP(flip_prob=f)
    # Always brake: pays -10 exactly when no person, P(no person) = 1/2 -> -5.
    # It agrees with the expert exactly when a person is present: accuracy 1/2
    # on the demonstrations (P marginal 1/2 there too) and on its roll-outs.
    m = cm.evaluate_policy(mdp, cm.constant_policy(1.0))
    np.testing.assert_allclose([m.demo_accuracy, m.rollout_accuracy, m.reward], [0.5, 0.5, -5.0], atol=1e-12)
    # Never brake: pays -100 whenever a person is present -> -50; accuracies 1/2.
    m = cm.evaluate_policy(mdp, cm.constant_policy(0.0))
    np.testing.assert_allclose([m.demo_accuracy, m.rollout_accuracy, m.reward], [0.5, 0.5, -50.0], atol=1e-12)
    # Its stationary distribution: the light is always off, P uniform.
    pi = cm.stationary_distribution(cm.transition_matrix(mdp, cm.constant_policy(0.0)))
    np.testing.assert_allclose(pi, [0.5, 0.0, 0.5, 0.0], atol=1e-12)


def test_rewards_are_parameters():
    mdp = cm.ConfusingMDP(reward_no_brake_person=-7.0, reward_brake_no_person=-3.0)
    # Same derivation as above with the new penalties: -3/2 and -7/2.
    assert float(cm.evaluate_policy(mdp, cm.constant_policy(1.0)).reward) == pytest.approx(-1.5)
    assert float(cm.evaluate_policy(mdp, cm.constant_policy(0.0)).reward) == pytest.approx(-3.5)
    # The anti-expert pi_{-inf,0} pays both penalties, each half the time.
    assert float(cm.evaluate(mdp, -np.inf, 0.0).reward) == pytest.approx(-5.0)


# --- imitators of eq. 2.2 ---------------------------------------------------


@pytest.mark.parametrize("alpha,beta", [(-8.0, 10.0), (10.0, 0.0), (0.0, 10.0), (2.0, -3.0), (-1.0, -1.0)])
@pytest.mark.parametrize("f", [0.01, 0.25])
def test_demo_accuracy_closed_form(alpha, beta, f):
    # Over the expert's distribution ((1-f)/2 on P = L, f/2 on P != L):
    #   (+,+): expert brakes, agreement s(a + b);  (-,-): coasts, 1 - s(-a - b) = s(a + b);
    #   (+,-): brakes, s(a - b);                   (-,+): coasts, 1 - s(-a + b) = s(a - b).
    # So demo accuracy = (1 - f) s(a + b) + f s(a - b).
    m = cm.evaluate(cm.ConfusingMDP(flip_prob=f), alpha, beta)
    assert float(m.demo_accuracy) == pytest.approx((1 - f) * s(alpha + beta) + f * s(alpha - beta), rel=1e-12)


@pytest.mark.parametrize("alpha", [-10.0, -2.0, 0.5, 3.0, 10.0])
def test_imitators_that_ignore_the_light(alpha):
    # pi_{a,0} brakes with s(a) given a person and s(-a) without; its agreement
    # with the expert is s(a) in every state, whatever the light: both
    # accuracies are s(a). Reward: 1/2 (-100) s(-a) + 1/2 (-10) s(-a) = -55 s(-a).
    m = cm.evaluate(MDP, alpha, 0.0)
    assert float(m.demo_accuracy) == pytest.approx(s(alpha), rel=1e-12)
    assert float(m.rollout_accuracy) == pytest.approx(s(alpha), rel=1e-12)
    assert float(m.reward) == pytest.approx(-55.0 * s(-alpha), rel=1e-12)


@pytest.mark.parametrize("beta", [0.5, 4.0, 10.0, 40.0, -6.0])
def test_imitators_that_ignore_the_person(beta):
    # pi_{0,b} depends on the light only: L is then a symmetric two-state chain
    # of its own, independent of P, so pi_I is 1/4 on every state. Agreement is
    # s(b) on P = L and s(-b) on P != L: rollout accuracy (s(b) + s(-b))/2 = 1/2
    # and reward -55 * 1/2 = -27.5. At b = 40 the chain is nearly decomposable
    # (the light changes with probability ~4e-18); solving (T^T - I) pi = 0
    # directly loses the digits there, the exact answer must not.
    pi = cm.stationary_distribution(cm.transition_matrix(MDP, cm.imitator_policy(0.0, beta)))
    np.testing.assert_allclose(pi, 0.25, rtol=1e-12)
    m = cm.evaluate(MDP, 0.0, beta)
    assert float(m.rollout_accuracy) == pytest.approx(0.5, rel=1e-12)
    assert float(m.reward) == pytest.approx(-27.5, rel=1e-12)


def test_symmetry_of_every_imitator():
    rng = np.random.default_rng(0)
    alpha, beta = rng.uniform(-12, 12, size=(2, 500))
    pi = cm.stationary_distribution(cm.transition_matrix(MDP, cm.imitator_policy(alpha, beta)))
    # pi(P, L) = pi(-P, -L): state 0 <-> 3 and 1 <-> 2.
    np.testing.assert_allclose(pi, pi[:, ::-1], atol=1e-12)
    # reward = (r1 + r2)/2 (1 - rollout accuracy) = -55 (1 - rollout accuracy).
    m = cm.evaluate(MDP, alpha, beta)
    np.testing.assert_allclose(m.reward, -55.0 * (1.0 - m.rollout_accuracy), atol=1e-10)
    # Every number is a probability / within the reward range.
    for acc in (m.demo_accuracy, m.rollout_accuracy):
        assert ((acc >= 0) & (acc <= 1)).all()
    assert ((m.reward <= 0) & (m.reward >= -55.0 - 1e-9)).all()


def test_the_confused_imitator_of_section_2_3():
    # (-8, 10): demo accuracy 0.99 s(2) + 0.01 s(-18) = 0.872 (the thesis: "90%");
    # on its own roll-outs it mostly disagrees, and reward = -55 (1 - rollout accuracy).
    m = cm.evaluate(MDP, -8.0, 10.0)
    assert float(m.demo_accuracy) == pytest.approx(0.99 * s(2) + 0.01 * s(-18), rel=1e-12)
    assert float(m.rollout_accuracy) < 0.1
    assert -55.0 < float(m.reward) < -45.0
    assert cm.causally_confused(m.demo_accuracy, m.rollout_accuracy)
    assert not cm.causally_confused(*cm.evaluate(MDP, 10.0, 0.0)[:2])


# --- the stationary solver --------------------------------------------------


def test_stationary_distribution_of_random_chains_against_least_squares():
    # An independent method on well-conditioned chains: least squares on
    # [(T^T - I); 1^T] pi = [0; 1].
    rng = np.random.default_rng(1)
    t = rng.uniform(0.05, 1.0, size=(50, 5, 5))
    t /= t.sum(axis=-1, keepdims=True)
    pi = cm.stationary_distribution(t)
    for chain, p in zip(t, pi, strict=True):
        system = np.vstack([chain.T - np.eye(5), np.ones(5)])
        target = np.r_[np.zeros(5), 1.0]
        np.testing.assert_allclose(p, np.linalg.lstsq(system, target, rcond=None)[0], atol=1e-12)
        np.testing.assert_allclose(p @ chain, p, atol=1e-14)


def test_grid_matches_pointwise_and_is_alpha_major():
    g = cm.evaluate_grid(MDP, resolution=7, half_range=3.0)
    assert set(g) == {"alpha", "beta", "demo_accuracy", "rollout_accuracy", "reward"}
    assert len(g["alpha"]) == 49
    np.testing.assert_allclose(np.unique(g["alpha"]), np.linspace(-3, 3, 7))
    assert g["alpha"][0] == g["alpha"][6] == -3.0 and g["beta"][1] > g["beta"][0]
    for i in (0, 17, 48):
        m = cm.evaluate(MDP, g["alpha"][i], g["beta"][i])
        assert g["reward"][i] == pytest.approx(float(m.reward), rel=1e-13)
        assert g["rollout_accuracy"][i] == pytest.approx(float(m.rollout_accuracy), rel=1e-13)


def test_largest_grid_range_still_solves():
    # The corners of the largest allowed grid have |logit| = 600, sigmoid tails ~1e-261.
    g = cm.evaluate_grid(MDP, resolution=3, half_range=cm.MAX_RANGE)
    assert np.isfinite(g["reward"]).all()
    # The centre (0, 0) brakes with probability 1/2 everywhere: reward -27.5.
    assert g["reward"][4] == pytest.approx(-27.5)


# --- an independent check: a long simulated chain ---------------------------


def simulate(mdp: cm.ConfusingMDP, alpha: float, beta: float, rng, n_chains=3000, burn_in=1500, steps=3000):
    """Sample the story of section 2.3 directly (no transition matrix): the three metrics as averages."""

    def brake_prob(p, light):
        return 1.0 / (1.0 + np.exp(-(alpha * p + beta * light)))

    def run(expert: bool):
        person = rng.choice([-1, 1], size=n_chains)
        light = rng.choice([-1, 1], size=n_chains)
        agree = reward = 0.0
        for t in range(burn_in + steps):
            imitator_brakes = rng.random(n_chains) < brake_prob(person, light)
            expert_brakes = person > 0
            if t >= burn_in:
                agree += np.mean(imitator_brakes == expert_brakes)
                reward += np.mean(np.where((person > 0) & ~imitator_brakes, mdp.reward_no_brake_person, 0.0)
                                  + np.where((person < 0) & imitator_brakes, mdp.reward_brake_no_person, 0.0))
            acted = expert_brakes if expert else imitator_brakes
            light = np.where(acted, 1, -1)  # the light shows the last action
            person = np.where(rng.random(n_chains) < mdp.flip_prob, -person, person)
        return agree / steps, reward / steps

    demo_accuracy, _ = run(expert=True)
    rollout_accuracy, reward = run(expert=False)
    return demo_accuracy, rollout_accuracy, reward


@pytest.mark.parametrize(
    "f,alpha,beta,reward_tol",
    [(0.05, -8.0, 10.0, 0.5), (0.05, 1.0, 2.0, 0.5), (0.05, -2.0, -1.0, 0.5), (0.01, -8.0, 10.0, 1.0)],
)
def test_exact_metrics_match_a_long_simulation(f, alpha, beta, reward_tol):
    # 3000 chains x 3000 steps after a burn-in; correlation times are ~1/f
    # steps, so ~1e5 (f = 0.05) or ~4e4 (f = 0.01) effective samples: standard
    # errors ~0.003 on accuracies and ~0.1 / ~0.25 on the reward; the
    # tolerances are about 4 standard errors.
    mdp = cm.ConfusingMDP(flip_prob=f)
    demo, rollout, reward = simulate(mdp, alpha, beta, np.random.default_rng(2), burn_in=int(15 / f))
    exact = cm.evaluate(mdp, alpha, beta)
    assert demo == pytest.approx(float(exact.demo_accuracy), abs=0.01)
    assert rollout == pytest.approx(float(exact.rollout_accuracy), abs=0.01)
    assert reward == pytest.approx(float(exact.reward), abs=reward_tol)


# --- Fig 2.5 samples --------------------------------------------------------


def test_sampled_trajectories_follow_the_dynamics():
    policies = {"expert": cm.expert_policy(), "confused": cm.imitator_policy(-8.0, 10.0)}
    a = cm.sample_trajectories(MDP, policies, 400, np.random.default_rng(3))
    b = cm.sample_trajectories(MDP, policies, 400, np.random.default_rng(3))
    for name in cm.TRAJECTORY_COLUMNS:
        np.testing.assert_array_equal(a[name], b[name])  # the Generator alone decides
    expert, confused = (a["policy"] == "expert"), (a["policy"] == "confused")
    np.testing.assert_array_equal(a["person"][expert], a["person"][confused])  # one person path
    np.testing.assert_array_equal(a["brake"][expert], a["person"][expert])  # brake iff a person
    for rows in (expert, confused):
        np.testing.assert_array_equal(a["light"][rows][1:], a["brake"][rows][:-1])  # L_{t+1} = B_t


# --- bad input --------------------------------------------------------------


def one_line(exc_info) -> str:
    message = str(exc_info.value)
    assert "\n" not in message
    return message


@pytest.mark.parametrize("flip", [0.0, 1.0, -0.1, 1.5, float("nan"), float("inf")])
def test_flip_probability_outside_the_open_unit_interval(flip):
    with pytest.raises(ValueError) as exc:
        cm.ConfusingMDP(flip_prob=flip)
    assert "flip probability" in one_line(exc)


def test_bad_rewards_and_policies():
    with pytest.raises(ValueError) as exc:
        cm.ConfusingMDP(reward_brake_no_person=float("nan"))
    assert "reward_brake_no_person" in one_line(exc)
    with pytest.raises(ValueError) as exc:
        cm.imitator_policy(np.inf, -np.inf)
    assert "infinite" in one_line(exc)
    with pytest.raises(ValueError) as exc:
        cm.imitator_policy(float("nan"), 0.0)
    assert "NaN" in one_line(exc)
    with pytest.raises(ValueError):
        cm.transition_matrix(MDP, np.ones((3, 2)))
    # Brake probabilities rounded to exactly 1 (light on) and 0 (light off):
    # two closed classes, no unique stationary distribution.
    with pytest.raises(ValueError) as exc:
        cm.evaluate(MDP, 0.0, 1000.0)
    assert "closed classes" in one_line(exc)


@pytest.mark.parametrize(
    "resolution,half_range,words",
    [(0, 10.0, "positive"), (-3, 10.0, "positive"), (1, 10.0, "at least 2"), (cm.MAX_RESOLUTION + 1, 10.0, "at most"),
     (11, 0.0, "positive"), (11, -1.0, "positive"), (11, float("nan"), "positive"), (11, 1e4, "at most")],
)
def test_bad_grids(resolution, half_range, words):
    with pytest.raises(ValueError) as exc:
        cm.evaluate_grid(MDP, resolution, half_range)
    assert words in one_line(exc)


def test_the_modules_stay_free_of_prefect():
    code = "import sys, causalcore.envs.confusing_mdp, causalcore.plots.mdp; print('prefect' in sys.modules)"
    assert subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.strip() == "False"
