"""A car following another on a road, with a brake light on its dashboard: the worked example of
``ccil diagnose --demos`` and ``ccil intervene --demos`` (README, "Your own demonstrations").

The car sees the gap to the car ahead, its own speed and the lead car's speed, each through a
noisy sensor, and a brake light that is lit when its previous action braked. The driver (the
scripted expert, :func:`expert_action`) brakes on the true gap and speeds alone: the light is an
effect of its actions, never a cause. In its demonstrations the light is nevertheless the best
single predictor of the next action (braking comes in runs), and the sensors are noisy, so an
imitator that sees the light learns to keep doing what it did: the brake-light confusion of the
thesis's chapter 2, in a Gymnasium environment registered by this module.

    gym:examples.braking:Braking-v0   (the module is imported before gymnasium.make)

Record the expert's demonstrations in the Parquet layout of ``causalcore.data.recorded``:

    python -m examples.braking --episodes 40 --seed 0 --out braking.parquet
"""

from __future__ import annotations

import argparse

import gymnasium as gym
import numpy as np

ENV_ID = "Braking-v0"
DT = 0.1  # seconds per step
MAX_SPEED = 20.0  # m/s
ACCELERATION, BRAKING = 2.0, 8.0  # m/s^2: action 0 speeds up, action 1 brakes
ASSUMED_BRAKING = 10.0  # m/s^2: the driver judges its braking distance as if it braked this hard
MIN_GAP = 5.0  # metres
LEAD_BRAKING = 1.5  # m/s^2
SENSOR_NOISE = 0.05  # standard deviation of each scaled sensor reading
CRASH_PENALTY = 50.0
MAX_STEPS = 200
VARIABLES = "gap=0,speed=1,lead_speed=2,light=3"  # the --variables of the README's commands


class BrakingEnv(gym.Env):
    """Observation [gap / 40, speed / 20, lead speed / 20] (noisy) and the brake light (0 or 1).

    Actions: 0 accelerate, 1 brake. Reward: the distance covered in a step over the most it could
    be (at most 1 a step); a crash (gap <= 0) costs ``CRASH_PENALTY`` and ends the episode.
    The lead car cruises and now and then brakes hard to a lower speed, then speeds up again.
    """

    metadata = {"render_modes": []}

    def __init__(self):
        self.observation_space = gym.spaces.Box(low=-np.inf, high=np.inf, shape=(4,), dtype=np.float32)
        self.action_space = gym.spaces.Discrete(2)
        self._state = np.zeros(3)
        self._lead = {}
        self._light = 0.0
        self._t = 0

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        rng = self.np_random
        cruise = rng.uniform(8.0, 16.0)
        self._state = np.array([rng.uniform(15.0, 40.0), rng.uniform(5.0, 15.0), cruise])  # gap, speed, lead speed
        self._lead = {"cruise": cruise, "target": cruise, "hold": 0}
        self._light, self._t = 0.0, 0
        return self._observe(), {}

    def step(self, action):
        gap, speed, lead = self._state
        speed = float(np.clip(speed + (-BRAKING if int(action) == 1 else ACCELERATION) * DT, 0.0, MAX_SPEED))
        lead = self._lead_speed(lead)
        gap += (lead - speed) * DT
        self._state = np.array([gap, speed, lead])
        self._light, self._t = float(int(action) == 1), self._t + 1
        crashed = gap <= 0.0
        reward = speed / MAX_SPEED - (CRASH_PENALTY if crashed else 0.0)
        return self._observe(), float(reward), bool(crashed), self._t >= MAX_STEPS, {"true_state": self._state.copy()}

    def _lead_speed(self, lead: float) -> float:
        """Cruise; with probability 0.03 a step start braking (LEAD_BRAKING) to a lower speed, hold it 20 steps, return (1 m/s^2)."""
        plan, rng = self._lead, self.np_random
        if plan["target"] == plan["cruise"] and plan["hold"] == 0 and rng.random() < 0.03:
            plan["target"], plan["hold"] = rng.uniform(0.0, 0.5 * plan["cruise"]), 20
        if lead > plan["target"]:
            return max(plan["target"], lead - LEAD_BRAKING * DT)
        if plan["hold"] > 0:
            plan["hold"] -= 1
            if plan["hold"] == 0:
                plan["target"] = plan["cruise"]
            return lead
        return min(plan["target"], lead + 1.0 * DT)

    def _observe(self) -> np.ndarray:
        gap, speed, lead = self._state
        clean = np.array([gap / 40.0, speed / MAX_SPEED, lead / MAX_SPEED])
        noisy = clean + SENSOR_NOISE * self.np_random.standard_normal(3)
        return np.append(noisy, self._light).astype(np.float32)


def expert_action(true_state: np.ndarray) -> int:
    """The driver: brake when the gap is under the distance it needs to slow to the lead's speed, plus a margin.

    It judges that distance as if it braked harder than it does (``ASSUMED_BRAKING``), so once it
    starts braking it keeps braking until it has matched the lead's speed: its actions come in runs,
    as a human driver's do, though they depend on the true state alone.
    """
    gap, speed, lead = true_state
    braking_distance = max(speed - lead, 0.0) ** 2 / (2 * ASSUMED_BRAKING)
    return int(gap < braking_distance + MIN_GAP)


def record(n_episodes: int, seed: int):
    """The expert's episodes as one table in the layout of ``causalcore.data.recorded`` (a pyarrow Table)."""
    import pyarrow as pa

    env = gym.make(ENV_ID)  # registered below, by this module
    episodes, steps, observations, actions, returns = [], [], [], [], []
    for episode in range(n_episodes):
        obs, _ = env.reset(seed=seed * 100_003 + episode)
        true_state, done, t, total = env.unwrapped._state.copy(), False, 0, 0.0
        while not done:
            action = expert_action(true_state)
            episodes.append(episode), steps.append(t), observations.append(obs), actions.append(action)
            obs, reward, terminated, truncated, info = env.step(action)
            true_state, done, t, total = info["true_state"], terminated or truncated, t + 1, total + reward
        returns.append(total)
    env.close()
    obs = np.asarray(observations, dtype=np.float32)
    table = pa.table({
        "episode": pa.array(episodes, pa.int64()),
        "step": pa.array(steps, pa.int64()),
        "obs": pa.FixedSizeListArray.from_arrays(pa.array(obs.reshape(-1)), obs.shape[1]),
        "action": pa.array(actions, pa.int64()),
    })
    return table, np.asarray(returns)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description="Record the braking expert's demonstrations to Parquet.")
    parser.add_argument("--episodes", type=int, default=40)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", default="braking.parquet")
    args = parser.parse_args(argv)
    import pyarrow.parquet as pq

    table, returns = record(args.episodes, args.seed)
    pq.write_table(table, args.out)
    print(f"{args.out}: {table.num_rows} steps of {args.episodes} expert episodes, mean return {returns.mean():.1f}")
    return 0


if ENV_ID not in gym.registry:
    gym.register(ENV_ID, entry_point=BrakingEnv)

if __name__ == "__main__":
    raise SystemExit(main())
