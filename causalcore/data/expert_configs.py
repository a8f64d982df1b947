"""Expert configurations: the algorithm and hyperparameters of each environment's expert.

As in the thesis: DQN for MountainCar, TRPO for Hopper, PPO for Atari, with the
RL zoo's tuned hyperparameters (``causalcore.data.zoo``) where it has them and
SB3's defaults otherwise; the source is recorded in the manifest.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

from causalcore.data.zoo import zoo_entry, zoo_source
from causalcore.envs.environments import get_spec, make_env

SB3_DEFAULTS = "SB3 defaults (the RL zoo has no entry for this environment and algorithm)"


@dataclass(frozen=True)
class ExpertConfig:
    algo: str
    steps: int
    n_envs: int = 1
    normalize_obs: bool = False
    hyperparams: dict = field(default_factory=dict)
    eval_episodes: int = 100
    linear_decay: tuple[str, ...] = ()  # hyperparameters decayed linearly to zero
    # Keep the best of periodic evaluations (as the RL zoo's EvalCallback does), not the last policy:
    # DQN on MountainCar oscillates between good and poor greedy policies late in training.
    keep_best_every: int = 0
    keep_best_episodes: int = 50  # episodes per periodic evaluation: 20 select lucky policies too often
    source: str = ""  # where the hyperparameters come from


def _linear(start: float) -> Callable[[float], float]:
    def schedule(progress_remaining: float) -> float:
        return progress_remaining * start

    return schedule


# RL-zoo hyperparameters (dqn.yml MountainCar-v0, trpo.yml Hopper-v4, ppo.yml atari).
EXPERT_CONFIGS: dict[str, ExpertConfig] = {
    "mountaincar": ExpertConfig(
        algo="dqn",
        steps=120_000,
        hyperparams=dict(
            learning_rate=4e-3,
            batch_size=128,
            buffer_size=10_000,
            learning_starts=1_000,
            gamma=0.98,
            target_update_interval=600,
            train_freq=16,
            gradient_steps=8,
            exploration_fraction=0.2,
            exploration_final_eps=0.07,
            policy_kwargs=dict(net_arch=[256, 256]),
        ),
        eval_episodes=100,
        keep_best_every=10_000,
        source="rl-baselines3-zoo hyperparams/dqn.yml MountainCar-v0",
    ),
    "hopper": ExpertConfig(
        algo="trpo",
        steps=1_000_000,
        n_envs=2,
        normalize_obs=True,
        hyperparams=dict(
            n_steps=1024,
            batch_size=128,
            gamma=0.99,
            gae_lambda=0.95,
            cg_max_steps=25,
            cg_damping=0.1,
            n_critic_updates=20,
            learning_rate=1e-3,
            sub_sampling_factor=1,
        ),
        eval_episodes=20,
        source="rl-baselines3-zoo hyperparams/trpo.yml Hopper-v4",
    ),
}


ATARI_PPO = ExpertConfig(
    algo="ppo",
    steps=10_000_000,
    n_envs=8,
    hyperparams=dict(
        n_steps=128,
        n_epochs=4,
        batch_size=256,
        learning_rate=2.5e-4,
        clip_range=0.1,
        ent_coef=0.01,
        vf_coef=0.5,
    ),
    eval_episodes=30,
    linear_decay=("learning_rate", "clip_range"),
    source="rl-baselines3-zoo hyperparams/ppo.yml atari",
)


GENERIC_DEFAULTS: dict[str, ExpertConfig] = {
    "dqn": ExpertConfig(algo="dqn", steps=100_000, source=SB3_DEFAULTS),
    "ppo": ExpertConfig(algo="ppo", steps=200_000, n_envs=4, source=SB3_DEFAULTS),
    "trpo": ExpertConfig(algo="trpo", steps=500_000, n_envs=2, normalize_obs=True, source=SB3_DEFAULTS),
    "sac": ExpertConfig(algo="sac", steps=200_000, normalize_obs=False, source=SB3_DEFAULTS),
}


def zoo_config(gym_id: str, algo: str) -> ExpertConfig | None:
    """The RL zoo's tuned hyperparameters (causalcore.data.zoo) as an expert configuration, if it has them."""
    entry = zoo_entry(gym_id, algo)
    if entry is None:
        return None
    steps = int(entry.pop("n_timesteps"))
    n_envs = int(entry.pop("n_envs", 1))
    normalize = bool(entry.pop("normalize", False))
    decayed = tuple(k for k, v in entry.items() if isinstance(v, str) and v.startswith("lin_"))
    hyperparams = {k: float(v[len("lin_"):]) if k in decayed else v for k, v in entry.items()}
    return ExpertConfig(
        algo=algo, steps=steps, n_envs=n_envs, normalize_obs=normalize, hyperparams=hyperparams,
        linear_decay=decayed, source=zoo_source(gym_id, algo),
    )


def expert_config(env: str, algo: str | None = None, steps: int | None = None) -> ExpertConfig:
    spec = get_spec(env)
    if env in EXPERT_CONFIGS and algo in (None, EXPERT_CONFIGS[env].algo):
        config = EXPERT_CONFIGS[env]
    elif spec.state == "image":
        config = ATARI_PPO
    else:
        chosen = algo or spec.expert_algo
        if chosen not in GENERIC_DEFAULTS:
            raise ValueError(f"unknown algorithm {chosen!r}; expected one of {', '.join(GENERIC_DEFAULTS)}")
        _check_action_space(env, chosen)
        config = zoo_config(spec.gym_id, chosen) or GENERIC_DEFAULTS[chosen]
    if steps is not None:
        if steps <= 0:
            raise ValueError(f"--steps must be positive, got {steps}")
        config = ExpertConfig(**{**config.__dict__, "steps": steps})
    return config


def _check_action_space(env: str, algo: str) -> None:
    """DQN acts on Discrete actions only, SAC on continuous (Box) ones; PPO and TRPO on both."""
    import gymnasium as gym

    probe = make_env(env)
    space = probe.action_space
    probe.close()
    if algo == "dqn" and not isinstance(space, gym.spaces.Discrete):
        raise ValueError(f"{env}: dqn needs a Discrete action space, not {space}; use --algo ppo, trpo or sac")
    if algo == "sac" and not isinstance(space, gym.spaces.Box):
        raise ValueError(f"{env}: sac needs a continuous (Box) action space, not {space}; use --algo dqn, ppo or trpo")


