"""GAIL's discriminator: its inputs (state-action pairs, absorbing states), the network, its loss and reward."""

from __future__ import annotations

from dataclasses import dataclass, field

import gymnasium as gym
import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from causalcore.imitation.gail_config import GAILConfig
from causalcore.imitation.init import seeded_init_


@dataclass(frozen=True)
class PairEncoder:
    """(state, action) or the absorbing state -> the discriminator's input [B, d + k + 1].

    States are standardized with the demonstration statistics (so D sees the
    same scale whatever the generator visits); a pair's last entry is 0, the
    absorbing state is zeros with ``absorbing_flag`` last.
    """

    state_mean: np.ndarray  # [d]
    state_std: np.ndarray  # [d]
    n_actions: int | None  # discrete: the number of actions; None: continuous
    action_low: np.ndarray | None = None  # continuous: the bounds of the Box
    action_high: np.ndarray | None = None
    absorbing_flag: float = 1.0

    @classmethod
    def fit(cls, states: np.ndarray, space: gym.Space, absorbing_flag: float = 1.0) -> PairEncoder:
        mean = states.mean(axis=0).astype(np.float32)
        std = np.maximum(states.std(axis=0), 1e-3).astype(np.float32)
        if isinstance(space, gym.spaces.Discrete):
            return cls(mean, std, int(space.n), absorbing_flag=absorbing_flag)
        low, high = space.low.astype(np.float32), space.high.astype(np.float32)
        if not (np.all(np.isfinite(low)) and np.all(np.isfinite(high))):
            low, high = None, None  # unbounded actions enter as they are
        return cls(mean, std, None, low, high, absorbing_flag)

    def size(self, action_dim: int) -> int:
        return len(self.state_mean) + (self.n_actions or action_dim) + 1

    def encode(self, states: np.ndarray, actions: np.ndarray) -> torch.Tensor:
        """states [B, d], actions [B] (discrete) or [B, k] -> [B, d + k + 1]."""
        s = (np.asarray(states, dtype=np.float32) - self.state_mean) / self.state_std  # [B, d]
        if self.n_actions is not None:
            a = np.eye(self.n_actions, dtype=np.float32)[np.asarray(actions, dtype=np.int64).reshape(-1)]  # [B, n]
        else:
            a = np.asarray(actions, dtype=np.float32).reshape(len(s), -1)  # [B, k]
            if self.action_low is not None:
                a = 2 * (np.clip(a, self.action_low, self.action_high) - self.action_low) / np.maximum(self.action_high - self.action_low, 1e-6) - 1
        return torch.from_numpy(np.concatenate([s, a, np.zeros((len(s), 1), dtype=np.float32)], axis=1))

    def absorbing(self, n: int, action_dim: int) -> torch.Tensor:
        """``n`` absorbing-state inputs: [n, d + k + 1]."""
        x = torch.zeros(n, self.size(action_dim))
        x[:, -1] = self.absorbing_flag
        return x


class Discriminator(nn.Module):
    """D(s, a) as a logit: an MLP of ``layers`` tanh hidden layers on the encoded pair."""

    def __init__(self, in_dim: int, hidden: int, layers: int, generator: torch.Generator):
        super().__init__()
        sizes = [in_dim] + [hidden] * layers
        modules: list[nn.Module] = []
        for fan_in, fan_out in zip(sizes[:-1], sizes[1:], strict=True):
            modules += [nn.Linear(fan_in, fan_out), nn.Tanh()]
        modules.append(nn.Linear(sizes[-1], 1))
        self.net = nn.Sequential(*modules)
        seeded_init_(self, generator)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.net(x).squeeze(-1)  # [B, in] -> [B] logits


def discriminator_loss(
    disc: Discriminator, expert_x: torch.Tensor, policy_x: torch.Tensor, config: GAILConfig, generator: torch.Generator
) -> tuple[torch.Tensor, dict[str, float]]:
    """BCE (expert = 1, generator = 0) - entropy bonus + gradient penalty on mixed pairs."""
    logits_e, logits_p = disc(expert_x), disc(policy_x)  # [B], [B]
    bce = F.binary_cross_entropy_with_logits(logits_e, torch.ones_like(logits_e)) + F.binary_cross_entropy_with_logits(
        logits_p, torch.zeros_like(logits_p)
    )
    logits = torch.cat([logits_e, logits_p])
    entropy = F.binary_cross_entropy_with_logits(logits, torch.sigmoid(logits))  # mean Bernoulli entropy
    loss = bce - config.disc_entropy * entropy
    penalty = torch.zeros(())
    if config.grad_penalty > 0:
        n = min(len(expert_x), len(policy_x))
        eps = torch.rand(n, 1, generator=generator)
        mixed = (eps * expert_x[:n] + (1 - eps) * policy_x[:n]).requires_grad_(True)  # [n, in]
        (grad,) = torch.autograd.grad(disc(mixed).sum(), mixed, create_graph=True)
        penalty = ((grad.norm(dim=1) - 1) ** 2).mean()
        loss = loss + config.grad_penalty * penalty
    with torch.no_grad():
        metrics = {
            "losses/discriminator": float(bce),
            "losses/grad_penalty": float(penalty),
            "discriminator/entropy": float(entropy),
            "discriminator/expert_accuracy": float((logits_e > 0).float().mean()),
            "discriminator/generator_accuracy": float((logits_p < 0).float().mean()),
        }
    return loss, metrics


def reward_from_logits(logits: torch.Tensor, kind: str, clip: float) -> np.ndarray:
    """logit: log D - log(1 - D) = the logit itself; gail: -log(1 - D) = softplus(logit)."""
    r = logits if kind == "logit" else F.softplus(logits)
    return r.clamp(-clip, clip).numpy().astype(np.float32)


@dataclass
class PairBuffer:
    """The raw pairs of the current rollout, for the discriminator."""

    states: list[np.ndarray] = field(default_factory=list)
    actions: list[np.ndarray] = field(default_factory=list)
    n_absorbing: int = 0

    def clear(self) -> None:
        self.states.clear()
        self.actions.clear()
        self.n_absorbing = 0


def _vec_env_wrapper():
    from stable_baselines3.common.vec_env import VecEnvWrapper

    class DiscriminatorReward(VecEnvWrapper):
        """Replaces the environment reward by the discriminator's and counts steps and episodes.

        Sits below ``VecNormalize``: it sees raw states and the (clipped) actions
        the environments execute. The true reward stays in ``info["env_reward"]``
        (and in the episode returns of the ``Monitor`` below this wrapper).
        """

        def __init__(self, venv, reward_fn, buffer: PairBuffer):
            super().__init__(venv)
            self.reward_fn, self.buffer = reward_fn, buffer
            self.n_steps = 0
            self.n_episodes = 0
            self._obs: np.ndarray | None = None
            self._actions: np.ndarray | None = None

        def reset(self):
            self._obs = self.venv.reset()
            return self._obs

        def step_async(self, actions: np.ndarray) -> None:
            self._actions = np.asarray(actions)
            self.venv.step_async(actions)

        def step_wait(self):
            obs, env_reward, dones, infos = self.venv.step_wait()
            truncated = np.array([info.get("TimeLimit.truncated", False) for info in infos])
            terminated = dones & ~truncated
            states, actions = self._obs, self._actions  # the pairs (s_t, a_t) of this step
            reward = self.reward_fn(states, actions, terminated)
            self.buffer.states.append(np.array(states, dtype=np.float32))
            self.buffer.actions.append(np.array(actions))
            self.buffer.n_absorbing += int(terminated.sum())
            self.n_steps += len(dones)
            self.n_episodes += int(dones.sum())
            for info, r in zip(infos, env_reward, strict=True):
                info["env_reward"] = float(r)
            self._obs = obs
            return obs, reward, dones, infos

    return DiscriminatorReward
