"""GAIL's hyperparameters (generator and discriminator) and the per-environment defaults."""

from __future__ import annotations

from dataclasses import asdict, dataclass

REWARDS = ("logit", "gail")


@dataclass(frozen=True, kw_only=True)
class GAILConfig:
    """Hyperparameters of GAIL: the generator (PPO) first, then the discriminator."""

    # generator: PPO (Schulman et al. 2017), SB3 names
    n_envs: int = 8  # environments stepped together
    n_steps: int = 256  # steps per environment per rollout (a rollout is n_envs * n_steps)
    batch_size: int = 256
    n_epochs: int = 10
    learning_rate: float = 3e-4
    gamma: float = 0.99
    gae_lambda: float = 0.95
    clip_range: float = 0.2
    ent_coef: float = 0.0  # the generator's entropy bonus
    net_arch: tuple[int, ...] = (64, 64)
    normalize_reward: bool = True  # VecNormalize's return scaling of the discriminator reward
    # discriminator
    disc_hidden: int = 64
    disc_layers: int = 2  # hidden layers
    disc_learning_rate: float = 1e-3
    disc_updates: int = 8  # minibatch steps after each rollout
    disc_batch_size: int = 256  # pairs per side per step, at most: the steps make one pass over the rollout
    # Weight of (||grad_x logit(x_mix)|| - 1)^2 on expert-generator mixtures (Gulrajani et al. 2017;
    # DAC). 10 (WGAN-GP's weight) kept D near chance on MountainCar; 1 lets it learn and stay smooth.
    grad_penalty: float = 1.0
    disc_entropy: float = 1e-3  # bonus on the entropy of D's Bernoulli output
    reward: str = "logit"  # "logit": log D - log(1 - D); "gail": -log(1 - D)
    reward_clip: float = 10.0
    absorbing: bool = True  # terminations as transitions into a learned absorbing state
    # The absorbing state's flag input. Standardized pairs lie within a few units of 0, and all-zero
    # states and actions are the expert's mean pair: with a flag of 1, the gradient penalty's
    # Lipschitz bound would tie D(absorbing) to D(expert mean) within about one logit.
    absorbing_flag: float = 10.0

    def __post_init__(self) -> None:
        for name in ("n_envs", "n_steps", "batch_size", "n_epochs", "disc_hidden", "disc_layers", "disc_updates", "disc_batch_size"):
            if not isinstance(getattr(self, name), int) or getattr(self, name) <= 0:
                raise ValueError(f"GAILConfig.{name} must be a positive integer, got {getattr(self, name)!r}")
        for name in ("learning_rate", "disc_learning_rate", "clip_range", "reward_clip", "absorbing_flag"):
            if not getattr(self, name) > 0:
                raise ValueError(f"GAILConfig.{name} must be positive, got {getattr(self, name)!r}")
        for name in ("grad_penalty", "disc_entropy", "ent_coef"):
            if getattr(self, name) < 0:
                raise ValueError(f"GAILConfig.{name} must be non-negative, got {getattr(self, name)!r}")
        if not 0 < self.gamma < 1 or not 0 <= self.gae_lambda <= 1:
            raise ValueError(f"GAILConfig: expected 0 < gamma < 1 and 0 <= gae_lambda <= 1, got {self.gamma}, {self.gae_lambda}")
        if self.reward not in REWARDS:
            raise ValueError(f"GAILConfig.reward must be one of {REWARDS}, got {self.reward!r}")
        if self.batch_size > self.n_envs * self.n_steps:
            raise ValueError(f"GAILConfig.batch_size ({self.batch_size}) exceeds a rollout of n_envs * n_steps = {self.n_envs * self.n_steps}")
        if not self.net_arch or any(int(h) <= 0 for h in self.net_arch):
            raise ValueError(f"GAILConfig.net_arch must be positive layer sizes, got {self.net_arch!r}")
        object.__setattr__(self, "net_arch", tuple(int(h) for h in self.net_arch))

    @property
    def rollout_steps(self) -> int:
        return self.n_envs * self.n_steps

    def to_dict(self) -> dict:
        return asdict(self)
