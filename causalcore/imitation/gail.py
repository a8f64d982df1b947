"""Generative Adversarial Imitation Learning (Ho and Ermon, 2016) on SB3's PPO.

The baseline of chapter 5 that, unlike behavioural cloning, executes the
imitator in the environment: a discriminator D(s, a) = P(expert | s, a) learns
to tell expert state-action pairs from the generator's, and the generator (a
PPO policy) is trained on a reward computed from D instead of the
environment's. Read top to bottom:

1. ``GAILConfig`` (``gail_config``): the generator's PPO and the discriminator's hyperparameters.
2. ``PairEncoder`` (``gail_discriminator``, as 3 and 4): a discriminator input from (state, action): the state
   standardized with the *demonstration* statistics, a discrete action one-hot,
   a continuous one scaled to [-1, 1] by its bounds, and an absorbing-state flag.
3. ``Discriminator`` and ``discriminator_loss``: an MLP giving D's logit;
   binary cross-entropy (expert = 1), an entropy bonus and a gradient penalty.
4. ``DiscriminatorReward``: an SB3 ``VecEnvWrapper`` that replaces the
   environment's reward by the discriminator's, keeps the rollout's raw pairs
   for the discriminator, and counts the environment steps and episodes.
5. ``GAIL`` (here, as 6): PPO (with ``VecNormalize`` on the generator's side) whose
   rollouts end with a few discriminator updates (a callback); ``learn``
   continues training, ``evaluate`` runs the deterministic policy on the TRUE
   environment reward with ``causalcore.envs.rollout.run_episodes``.
6. ``train_gail`` and ``gail_rows``: checkpoints of a step budget, as rows of
   the ``interventions`` table.

The reward is the discriminator's logit, r = log D - log(1 - D), clipped to
[-reward_clip, reward_clip]. With D at its optimum the logit is
log(p_expert / p_policy), so the return is the (negative) reverse KL between
the occupancies and carries no sign of its own. The original -log(1 - D) is
always positive: a survival bonus that helps Hopper (falling ends an episode)
and defeats MountainCar (reaching the goal ends it; the imitator is paid to
dawdle), while log D, always negative, has the opposite bias. The logit alone
still hides the reward of what follows a termination, so terminations are
treated as transitions into an absorbing state (Kostrikov et al. 2019,
Discriminator-Actor-Critic): the absorbing state is an input of D like any
other (one sample per terminated episode on both sides) and a terminal step
earns, on top of its own reward, the discounted value of staying absorbed,
gamma / (1 - gamma) * r(absorbing). D thereby learns that the expert's
MountainCar episodes end (at the goal) and its Hopper episodes do not (it
never falls), from the demonstrations alone. ``reward="gail"`` and
``absorbing=False`` give the original formulation.

Two traps, both met on Hopper: (1) the absorbing state must sit far from every
real pair. Standardized pairs lie within a few units of 0, and all-zero
states and actions are the expert's *mean* pair; with a flag of 1 the gradient
penalty's Lipschitz bound kept D(absorbing) within a logit of D(expert mean),
so falling looked expert-like and the imitator learned to fall in 6 steps.
The flag is therefore 10 (``absorbing_flag``). (2) With -log(1 - D) and
absorbing states, an undecided D (logit near 0) pays gamma / (1 - gamma) *
log 2 (about 69) for every termination: the same fall. The logit pays nothing
for an undecided absorbing state.

Measured (``ccil intervene --method gail``, deterministic policy, 50 evaluation
episodes, 2-core CPU): MountainCar, 200k steps (~1,300 episodes, ~75 CPU-s per
run), original -130 ± 2, confounded -157 ± 30 over 2 seeds (expert -115); its
greedy policy flips between reaching the goal and stalling from checkpoint to
checkpoint. Hopper, 400k steps (~6 CPU-min per run), seed 0: original 3346
after 2,583 episodes (expert 3378; 3290 already at 240k steps), confounded 1202
after 3,703 episodes.

Determinism: the same seed and config give the same numbers on the CPU. SB3
draws from the *global* generators (torch: actions; numpy: minibatch order),
so runs sharing a process (a thread task runner) would consume each other's
draws. Each GAIL therefore keeps its own copy of both global states and
installs it, under a module lock, only while its PPO runs: runs of one
process take turns chunk by chunk and each sees only its own stream (a
process-based runner, Dask, runs them in parallel).
"""

from __future__ import annotations

import threading
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Any

import gymnasium as gym
import numpy as np
import torch

from causalcore.data import seeds
from causalcore.data.demonstrations import Demonstrations
from causalcore.envs.environments import check_setting, make_env
from causalcore.envs.rollout import Episodes, run_episodes
from causalcore.imitation.gail_config import GAILConfig
from causalcore.imitation.gail_discriminator import (
    Discriminator,
    PairBuffer,
    PairEncoder,
    _vec_env_wrapper,
    discriminator_loss,
    reward_from_logits,
)

_SB3_GLOBAL_RNG = threading.Lock()  # SB3 draws from torch's and numpy's global generators


# --- GAIL ---------------------------------------------------------------------------------


@dataclass(frozen=True)
class GAILCheckpoint:
    """The generator after ``n_steps`` environment steps (``n_episodes`` episodes)."""

    n_steps: int
    n_episodes: int
    reward: float  # mean TRUE return of the deterministic policy over the evaluation episodes
    reward_std: float
    metrics: dict[str, float]


def expert_pairs(demos: Demonstrations, setting: str, max_episode_steps: int | None) -> tuple[np.ndarray, np.ndarray, int]:
    """(states [n, d], actions, number of terminated episodes) of the demonstrations in a setting.

    An episode terminated (rather than ran out of time) when it is shorter than
    the time limit; the last episode of the set may be cut short by the sample
    count and is never counted.
    """
    states = demos.states(setting)
    episodes, lengths = np.unique(demos.episode, return_counts=True)
    last = demos.episode[-1]
    limit = max_episode_steps or np.inf
    n_terminated = int(sum(1 for e, n in zip(episodes, lengths, strict=True) if e != last and n < limit))
    return states, demos.action, n_terminated


class GAIL:
    """GAIL on one environment and setting: ``learn(steps)`` as often as wanted, then ``evaluate``."""

    def __init__(
        self, env: str, setting: str, demos: Demonstrations, *, config: GAILConfig, seed: int, start: str = "standard"
    ):
        from stable_baselines3 import PPO
        from stable_baselines3.common.callbacks import BaseCallback
        from stable_baselines3.common.env_util import make_vec_env
        from stable_baselines3.common.vec_env import VecNormalize

        check_setting(setting)
        if len(demos) == 0:
            raise ValueError("GAIL needs demonstrations, got none")
        self.env, self.setting, self.config, self.seed, self.start = env, setting, config, seed, start
        probe = make_env(env, setting, start=start)
        self.action_space = probe.action_space
        max_steps = probe.spec.max_episode_steps if probe.spec else None
        if probe.observation_space.shape[0] != demos.states(setting).shape[1]:
            raise ValueError(
                f"{env} {setting}: the demonstrations have {demos.states(setting).shape[1]} state variables, "
                f"the environment {probe.observation_space.shape[0]}"
            )
        probe.close()
        self.action_dim = 1 if isinstance(self.action_space, gym.spaces.Discrete) else int(self.action_space.shape[0])

        # The expert's side of the discriminator, standardized with its own statistics.
        states, actions, n_terminated = expert_pairs(demos, setting, max_steps)
        self.encoder = PairEncoder.fit(states, self.action_space, config.absorbing_flag)
        self.expert_x = self.encoder.encode(states, actions)  # [n, in]
        self.expert_absorbing = n_terminated if config.absorbing else 0
        self.generator = torch.Generator().manual_seed(seed)
        self.rng = np.random.default_rng(seed)
        in_dim = self.encoder.size(self.action_dim)
        self.disc = Discriminator(in_dim, config.disc_hidden, config.disc_layers, self.generator)
        self.disc_opt = torch.optim.Adam(self.disc.parameters(), lr=config.disc_learning_rate)
        self.metrics: dict[str, float] = {}

        # The generator: raw envs (Monitor: true returns) -> discriminator reward -> VecNormalize -> PPO.
        self.buffer = PairBuffer()
        venv = make_vec_env(lambda: make_env(env, setting, start=start), n_envs=config.n_envs, seed=seed)
        self.reward_env = _vec_env_wrapper()(venv, self._reward, self.buffer)
        self.venv = VecNormalize(self.reward_env, norm_obs=True, norm_reward=config.normalize_reward, gamma=config.gamma)
        with _SB3_GLOBAL_RNG:
            outer = torch.get_rng_state(), np.random.get_state()
            self.model = PPO(
                "MlpPolicy", self.venv, seed=seed, device="cpu", verbose=0,
                n_steps=config.n_steps, batch_size=config.batch_size, n_epochs=config.n_epochs,
                learning_rate=config.learning_rate, gamma=config.gamma, gae_lambda=config.gae_lambda,
                clip_range=config.clip_range, ent_coef=config.ent_coef,
                policy_kwargs=dict(net_arch=list(config.net_arch)),
            )  # seeds the global generators: keep their states as this run's own
            self._global_rng = torch.get_rng_state(), np.random.get_state()
            torch.set_rng_state(outer[0])
            np.random.set_state(outer[1])

        gail = self

        class DiscriminatorUpdate(BaseCallback):
            """After each rollout (rewards already computed with the current D): train D on it."""

            def _on_step(self) -> bool:
                return True

            def _on_rollout_end(self) -> None:
                gail.update_discriminator()
                for key, value in gail.metrics.items():
                    self.logger.record(key, value)

        self.callback = DiscriminatorUpdate()

    # The reward the generator sees, computed with the current discriminator.
    def _reward(self, states: np.ndarray, actions: np.ndarray, terminated: np.ndarray) -> np.ndarray:
        with torch.no_grad():
            reward = reward_from_logits(self.disc(self.encoder.encode(states, actions)), self.config.reward, self.config.reward_clip)
            if self.config.absorbing and terminated.any():
                r_abs = reward_from_logits(self.disc(self.encoder.absorbing(1, self.action_dim)), self.config.reward, self.config.reward_clip)[0]
                reward = reward + terminated * (self.config.gamma / (1 - self.config.gamma)) * r_abs
        return reward.astype(np.float32)

    def update_discriminator(self) -> None:
        """A few minibatch steps on the last rollout's pairs against the demonstrations."""
        cfg = self.config
        policy_x = self.encoder.encode(np.concatenate(self.buffer.states), np.concatenate(self.buffer.actions))  # [T*E, in]
        if self.config.absorbing and self.buffer.n_absorbing:
            policy_x = torch.cat([policy_x, self.encoder.absorbing(self.buffer.n_absorbing, self.action_dim)])
        expert_x = self.expert_x
        if self.expert_absorbing:
            expert_x = torch.cat([expert_x, self.encoder.absorbing(self.expert_absorbing, self.action_dim)])
        self.buffer.clear()
        order = self.rng.permutation(len(policy_x))
        per_step = max(1, min(cfg.disc_batch_size, len(policy_x) // cfg.disc_updates))
        for k in range(cfg.disc_updates):
            p = policy_x[order[np.arange(k * per_step, (k + 1) * per_step) % len(order)]]  # [B, in]
            e = expert_x[self.rng.integers(0, len(expert_x), size=len(p))]
            loss, self.metrics = discriminator_loss(self.disc, e, p, cfg, self.generator)
            self.disc_opt.zero_grad()
            loss.backward()
            self.disc_opt.step()

    @property
    def n_steps(self) -> int:
        """Environment steps consumed so far (evaluation episodes excluded)."""
        return self.reward_env.n_steps

    @property
    def n_episodes(self) -> int:
        """Environment episodes finished so far (evaluation episodes excluded)."""
        return self.reward_env.n_episodes

    def learn(self, steps: int) -> None:
        """Train on ``steps`` more environment steps, rounded up to whole rollouts."""
        if steps <= 0:
            return
        with _own_global_rng(self):
            self.model.learn(total_timesteps=steps, callback=self.callback, reset_num_timesteps=self.model.num_timesteps == 0)

    def act(self, obs: np.ndarray) -> np.ndarray:
        """The generator's deterministic actions for a batch of raw states."""
        action, _ = self.model.predict(self.venv.normalize_obs(np.asarray(obs, dtype=np.float32)), deterministic=True)
        return action

    def evaluate(self, n_episodes: int, seed: int) -> Episodes:
        """Episodes of the deterministic policy on the true reward (never counted in ``n_episodes``)."""
        return run_episodes(lambda: make_env(self.env, self.setting, start=self.start), self.act, n_episodes, seed)

    def close(self) -> None:
        self.venv.close()


@contextmanager
def _own_global_rng(gail: GAIL):
    """Install ``gail``'s own global torch and numpy generator states while SB3 runs, then restore."""
    with _SB3_GLOBAL_RNG:
        outer = torch.get_rng_state(), np.random.get_state()
        torch.set_rng_state(gail._global_rng[0])
        np.random.set_state(gail._global_rng[1])
        try:
            yield
        finally:
            gail._global_rng = torch.get_rng_state(), np.random.get_state()
            torch.set_rng_state(outer[0])
            np.random.set_state(outer[1])


# --- a budget of steps, as rows -----------------------------------------------------------


def train_gail(
    env: str,
    setting: str,
    demos: Demonstrations,
    budget: int,
    *,
    config: GAILConfig,
    seed: int,
    n_checkpoints: int = 5,
    n_eval_episodes: int = 50,
    eval_seed: int | None = None,
    start: str = "standard",
    progress=None,
) -> list[GAILCheckpoint]:
    """GAIL for ``budget`` environment steps, evaluated at 0 and ``n_checkpoints`` points of it."""
    targets = checkpoint_steps(budget, n_checkpoints)
    eval_seed = seeds.evaluation_seed(seed) if eval_seed is None else eval_seed
    gail = GAIL(env, setting, demos, config=config, seed=seed, start=start)
    out = []
    try:
        for target in targets:
            if out and gail.n_steps >= target:
                continue  # already passed: whole rollouts overshoot small checkpoints
            gail.learn(target - gail.n_steps)
            episodes = gail.evaluate(n_eval_episodes, eval_seed)
            out.append(GAILCheckpoint(gail.n_steps, gail.n_episodes, episodes.mean_return, float(np.std(episodes.returns)), dict(gail.metrics)))
            if progress is not None:
                progress(out[-1])
    finally:
        gail.close()
    return out


def gail_rows(
    ctx: Any,
    demos: Demonstrations,
    budget: int,
    *,
    settings: tuple[str, ...] = ("original", "confounded"),
    config: GAILConfig,
    n_checkpoints: int = 5,
) -> list[dict]:
    """``interventions`` rows of GAIL in each setting, one per checkpoint of a ``budget`` of steps.

    ``ctx`` is a ``causalcore.studies.interventions.StudyContext``. The method is
    ``gail-{setting}``; ``n_episodes`` counts the environment episodes consumed
    so far, ``n_queries`` is 0, there is no graph (``""``, hamming -1) and no
    prior (``"none"``). The extra column ``n_steps`` counts environment steps.
    """
    rows = []
    for setting in settings:
        for c in train_gail(
            ctx.env, setting, demos, budget, config=config, seed=ctx.seed, n_checkpoints=n_checkpoints,
            n_eval_episodes=ctx.n_eval_episodes, eval_seed=ctx.eval_seed, start=ctx.start,
        ):
            row = ctx.row(f"gail-{setting}", c.n_episodes, 0, c.reward, None)
            rows.append({**row, "prior": "none", "n_steps": c.n_steps})
    return rows


def checkpoint_steps(budget: int, n_checkpoints: int) -> list[int]:
    """0 and ``n_checkpoints`` evenly spaced step counts up to ``budget``."""
    if budget <= 0:
        raise ValueError(f"the GAIL budget (environment steps) must be positive, got {budget}")
    if n_checkpoints <= 0:
        raise ValueError(f"the number of GAIL checkpoints must be positive, got {n_checkpoints}")
    return sorted({0, *(int(round(budget * k / n_checkpoints)) for k in range(1, n_checkpoints + 1))})
