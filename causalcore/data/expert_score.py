"""How good is an expert? Its normalized score against a random policy.

score = (R - R_random) / (R_reference - R_random): 0 is a uniformly random
policy, 1 an expert at the reference level. R_random is measured by the same
evaluation as R (the same episodes, start states and step cap). The
reference is the environment's own "solved" level (Gymnasium's
``reward_threshold``) where it declares one, else a published level below.
An expert scoring under ``LOW_SCORE`` gets a one-line warning: imitating a
weak expert measures the expert, not causal confusion.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from causalcore.envs.environments import get_spec, import_env_module, make_env
from causalcore.envs.rollout import random_policy, run_episodes

LOW_SCORE = 0.8

# Levels for environments that declare no reward_threshold.
REFERENCE_RETURNS: dict[str, tuple[float, str]] = {
    # Human scores of Mnih et al. 2015 (Nature, DQN), the level the Atari literature normalizes by.
    "PongNoFrameskip-v4": (9.3, "human score, Mnih et al. 2015"),
    "EnduroNoFrameskip-v4": (309.6, "human score, Mnih et al. 2015"),
    "UpNDownNoFrameskip-v4": (9082.0, "human score, Mnih et al. 2015"),
    # The RL zoo's PPO agent (rl-baselines3-zoo benchmark.md); Pendulum has no reward_threshold.
    "Pendulum-v1": (-172.2, "rl-baselines3-zoo benchmark, PPO"),
}


def reference_return(env: str) -> tuple[float, str] | None:
    """(R_reference, where it comes from) for ``env``, or None where none is known."""
    import gymnasium as gym

    gym_id = get_spec(env).gym_id
    if get_spec(env).protocol:
        return None  # the levels above are of the environment as registered, not of another control step or horizon
    if gym_id in REFERENCE_RETURNS:
        return REFERENCE_RETURNS[gym_id]
    if get_spec(env).state == "image":
        return None
    threshold = gym.spec(import_env_module(gym_id)).reward_threshold  # a user's module:id as registered
    if threshold is None:
        return None
    return float(threshold), "Gymnasium reward_threshold"


def normalized(reward, random, reference):
    """(R - R_random) / (R_reference - R_random): 0 is random, 1 is the reference."""
    return (reward - random) / (reference - random)


def random_policy_return(
    env: str, n_episodes: int, seed: int, start: str = "standard", *, max_steps: int | None = None, policy_seed: int | None = None,
    registered: bool = False,
) -> float:
    """R_random: the mean return of a uniformly random policy, episode j reset with ``episode_seed(seed, j)``.

    Pass the seed of the evaluation it is compared with: both then meet the same start states.
    The actions are drawn with ``policy_seed`` (default: ``seed``). Under ``env``'s protocol, or (``registered``)
    in the Gymnasium environment as registered, as an expert's manifest entry scores it.
    Atari: full games of the evaluation environment (``causalcore.envs.atari``), capped at ``max_steps``.
    """
    policy_seed = seed if policy_seed is None else policy_seed
    if get_spec(env).state == "image":
        from causalcore.envs.atari import MAX_EPISODE_STEPS, check_start, n_actions
        from causalcore.envs.atari_rollout import run_atari_episodes

        check_start(start)
        rng = np.random.default_rng(policy_seed)
        act = lambda obs: rng.integers(0, n_actions(env), size=len(obs.frames))  # noqa: E731
        steps = MAX_EPISODE_STEPS if max_steps is None else max_steps
        return float(run_atari_episodes(env, act, n_episodes, seed, max_steps=steps, expert_view=False).returns.mean())
    probe = make_env(env)
    space = probe.action_space
    probe.close()
    return run_episodes(lambda: make_env(env, start=start, registered=registered), random_policy(space, policy_seed), n_episodes, seed).mean_return


@dataclass(frozen=True)
class ExpertScore:
    """An expert's return, a random policy's under the same evaluation, and the reference level."""

    env: str
    expert: float
    random: float
    reference: float | None = None
    reference_source: str = ""

    @property
    def normalized(self) -> float | None:
        if self.reference is None or not self.reference > self.random:
            return None
        return float(normalized(self.expert, self.random, self.reference))

    def report(self) -> str:
        """One line: the three returns and the normalized score."""
        head = f"{self.env} expert: return {self.expert:.1f}, random policy {self.random:.1f}"
        if self.reference is None:
            protocol = get_spec(self.env).protocol
            known = get_spec(self.env).gym_id + (f" under protocol {protocol}" if protocol else "")
            return f"{head}; no reference return known for {known}: normalized score not available"
        if self.normalized is None:
            return f"{head}, reference {self.reference:g} ({self.reference_source}) not above random: normalized score not available"
        return f"{head}, reference {self.reference:g} ({self.reference_source}): normalized score {self.normalized:.2f}"

    def warning(self) -> str | None:
        """One line when the expert is weak (normalized score below ``LOW_SCORE``), else None."""
        score = self.normalized
        if score is None or score >= LOW_SCORE:
            return None
        return (
            f"warning: the {self.env} expert's normalized score is {score:.2f} (below {LOW_SCORE}): it is far from "
            f"the reference level; train it longer (--steps) or with tuned hyperparameters before imitating it"
        )


def score_expert(env: str, expert_return: float, random_return: float) -> ExpertScore:
    reference = reference_return(env)
    if reference is None:
        return ExpertScore(env, float(expert_return), float(random_return))
    return ExpertScore(env, float(expert_return), float(random_return), reference[0], reference[1])
