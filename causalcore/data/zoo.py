"""The RL zoo's tuned hyperparameters for the classic-control environments.

Transcribed from rl-baselines3-zoo's ``hyperparams/{dqn,ppo,sac,trpo}.yml``
(commit 22e3ff2, April 2026), keys as in those files: ``n_timesteps``,
``n_envs``, ``normalize`` (observations and rewards, VecNormalize), and the
algorithm's own arguments; ``"lin_X"`` is the zoo's linear schedule from X to
zero. An (environment, algorithm) pair the zoo has no entry for is absent: the
caller falls back to SB3's defaults and says so.
"""

from __future__ import annotations

import copy

NET_256 = dict(net_arch=[256, 256])

ZOO_HYPERPARAMS: dict[tuple[str, str], dict] = {
    # --- hyperparams/dqn.yml ---
    ("CartPole-v1", "dqn"): dict(
        n_timesteps=50_000, learning_rate=2.3e-3, batch_size=64, buffer_size=100_000, learning_starts=1000,
        gamma=0.99, target_update_interval=10, train_freq=256, gradient_steps=128,
        exploration_fraction=0.16, exploration_final_eps=0.04, policy_kwargs=NET_256,
    ),
    ("MountainCar-v0", "dqn"): dict(
        n_timesteps=120_000, learning_rate=4e-3, batch_size=128, buffer_size=10_000, learning_starts=1000,
        gamma=0.98, target_update_interval=600, train_freq=16, gradient_steps=8,
        exploration_fraction=0.2, exploration_final_eps=0.07, policy_kwargs=NET_256,
    ),
    **{
        (gym_id, "dqn"): dict(
            n_timesteps=100_000, learning_rate=6.3e-4, batch_size=128, buffer_size=50_000, learning_starts=0,
            gamma=0.99, target_update_interval=250, train_freq=4, gradient_steps=-1,
            exploration_fraction=0.12, exploration_final_eps=0.1, policy_kwargs=NET_256,
        )
        for gym_id in ("LunarLander-v3", "Acrobot-v1")  # the same entry twice in dqn.yml
    },
    # --- hyperparams/ppo.yml ---
    ("Pendulum-v1", "ppo"): dict(
        n_envs=4, n_timesteps=100_000, n_steps=1024, gae_lambda=0.95, gamma=0.9, n_epochs=10, ent_coef=0.0,
        learning_rate=1e-3, clip_range=0.2, use_sde=True, sde_sample_freq=4,
    ),
    ("CartPole-v1", "ppo"): dict(
        n_envs=8, n_timesteps=100_000, n_steps=32, batch_size=256, gae_lambda=0.8, gamma=0.98, n_epochs=20,
        ent_coef=0.0, learning_rate="lin_0.001", clip_range="lin_0.2",
    ),
    ("MountainCar-v0", "ppo"): dict(
        normalize=True, n_envs=16, n_timesteps=1_000_000, n_steps=16, gae_lambda=0.98, gamma=0.99, n_epochs=4, ent_coef=0.0,
    ),
    ("MountainCarContinuous-v0", "ppo"): dict(
        normalize=True, n_envs=1, n_timesteps=20_000, batch_size=256, n_steps=8, gamma=0.9999, learning_rate=7.77e-05,
        ent_coef=0.00429, clip_range=0.1, n_epochs=10, gae_lambda=0.9, max_grad_norm=5, vf_coef=0.19, use_sde=True,
        policy_kwargs=dict(log_std_init=-3.29, ortho_init=False),
    ),
    ("Acrobot-v1", "ppo"): dict(
        normalize=True, n_envs=16, n_timesteps=1_000_000, n_steps=256, gae_lambda=0.94, gamma=0.99, n_epochs=4, ent_coef=0.0,
    ),
    ("LunarLander-v3", "ppo"): dict(
        n_envs=16, n_timesteps=1_000_000, n_steps=1024, batch_size=64, gae_lambda=0.98, gamma=0.999, n_epochs=4, ent_coef=0.01,
    ),
    # --- hyperparams/sac.yml ---
    ("MountainCarContinuous-v0", "sac"): dict(
        n_timesteps=50_000, learning_rate=3e-4, buffer_size=50_000, batch_size=512, ent_coef=0.1, train_freq=32,
        gradient_steps=32, gamma=0.9999, tau=0.01, learning_starts=0, use_sde=True,
        policy_kwargs=dict(log_std_init=-3.67, net_arch=[64, 64]),
    ),
    ("Pendulum-v1", "sac"): dict(n_timesteps=20_000, learning_rate=1e-3),
    # --- hyperparams/trpo.yml ---
    ("CartPole-v1", "trpo"): dict(
        n_envs=2, n_timesteps=100_000, n_steps=512, batch_size=512, cg_damping=1e-3, gae_lambda=0.98, gamma=0.99,
        learning_rate=1e-3, n_critic_updates=20,
    ),
    ("Pendulum-v1", "trpo"): dict(
        n_envs=2, n_timesteps=100_000, n_steps=1024, gamma=0.9, n_critic_updates=15, use_sde=True, sde_sample_freq=4,
    ),
    ("LunarLander-v3", "trpo"): dict(
        n_envs=2, n_timesteps=200_000, n_steps=512, cg_damping=0.01, gae_lambda=0.98, gamma=0.99, learning_rate=1e-3,
        n_critic_updates=15,
    ),
    ("Acrobot-v1", "trpo"): dict(normalize=True, n_envs=2, n_timesteps=100_000, n_steps=1024),
    ("MountainCar-v0", "trpo"): dict(normalize=True, n_envs=2, n_timesteps=100_000, n_steps=1024, n_critic_updates=20),
    ("MountainCarContinuous-v0", "trpo"): dict(normalize=True, n_envs=2, n_timesteps=50_000, use_sde=True, sde_sample_freq=4),
}

ZOO_FILES = {"dqn": "dqn.yml", "ppo": "ppo.yml", "sac": "sac.yml", "trpo": "trpo.yml"}


def zoo_entry(gym_id: str, algo: str) -> dict | None:
    """The zoo's hyperparameters for ``gym_id`` and ``algo``, or None where it has none.

    A deep copy: SB3 writes into ``policy_kwargs`` (``use_sde``), which must not change the table.
    """
    entry = ZOO_HYPERPARAMS.get((gym_id, algo))
    return None if entry is None else copy.deepcopy(entry)


def zoo_source(gym_id: str, algo: str) -> str:
    return f"rl-baselines3-zoo hyperparams/{ZOO_FILES[algo]} {gym_id}"
