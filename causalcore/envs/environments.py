"""The study environments and their two settings (thesis chapter 3).

``original``: the environment's own state. ``confounded``: the state plus the
previous action, the nuisance that plays the brake light of chapter 2. For
vector states the previous action is appended (discrete actions as their
index, continuous actions as the vector); at reset it is the documented
``reset_action`` of the environment (MountainCar: 1, "do not push").

Which state variables are true causes is known here: every variable of the
original state is a cause, the previous-action variables are nuisances. That
is the ground truth against which recovered graphs are scored.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field

import gymnasium as gym
import numpy as np

SETTINGS = ("original", "confounded")
START_DISTRIBUTIONS = ("standard", "wide")


@dataclass(frozen=True)
class EnvSpec:
    """What the project knows about one study environment."""

    name: str
    gym_id: str
    state: str  # "vector" or "image"
    expert_algo: str  # "dqn", "trpo", "ppo", "sac"
    reset_action: float | tuple[float, ...] = 0.0
    make_kwargs: dict = field(default_factory=dict)  # the protocol: Gymnasium's make() arguments (control step, horizon)
    description: str = ""
    expert_env: str = ""  # the manifest entry whose expert acts here ("": its own); one expert serves every protocol of a task
    protocol: str = ""  # the protocol's name in rows, file names and cache tags ("": the Gymnasium environment as registered)

    def __post_init__(self) -> None:
        if self.state not in ("vector", "image"):
            raise ValueError(f"state must be 'vector' or 'image', got {self.state!r}")
        if self.make_kwargs and not self.protocol:
            raise ValueError(f"{self.name}: make_kwargs {self.make_kwargs} change the environment; name the protocol (protocol=...)")

    @property
    def expert_name(self) -> str:
        """The experts' manifest entry of this environment: ``hopper`` for every Hopper protocol."""
        return self.expert_env or self.name


def _hopper(name: str, *, thesis: bool) -> EnvSpec:
    """Hopper-v5 under one of its protocols, each acting with the one ``hopper`` expert (trained as registered).

    ``thesis``: control at every simulator step (frame skip 1, as the copycat line of work built on the
    authors' code does) for 2,000 steps, the simulated time of the thesis's 500 standard steps; returns are
    raw, about four times those of frame skip 4. Else Hopper-v5 as registered: frame skip 4, 1,000 steps.
    """
    common = dict(name=name, gym_id="Hopper-v5", state="vector", expert_algo="trpo", reset_action=(0.0, 0.0, 0.0),
                  expert_env="" if name == "hopper" else "hopper")
    if thesis:
        return EnvSpec(**common, make_kwargs={"frame_skip": 1, "max_episode_steps": 2000}, protocol="fs1-h2000",
                       description="Hopper controlled at every simulator step (frame skip 1), 2,000-step episodes; 11-D joint state; 3-D torques")
    return EnvSpec(**common, description="Hopper-v5 as registered (frame skip 4, 1,000-step episodes); 11-D joint state; 3-D torques")

REGISTRY: dict[str, EnvSpec] = {
    "mountaincar": EnvSpec(
        name="mountaincar",
        gym_id="MountainCar-v0",
        state="vector",
        expert_algo="dqn",
        reset_action=1.0,
        description="position, velocity; actions push left / none / right",
    ),
    # Hopper's default protocol, and each protocol under a name that never changes meaning (docs/protocols.md).
    # The thesis's: the only one where BC confounded falls more than two standard errors below BC original
    # over 10 seeds on the study's pools (RESULTS.md; issue 16). Hopper-v5 as registered is hopper-fs4.
    "hopper": _hopper("hopper", thesis=True),
    "hopper-fs4": _hopper("hopper-fs4", thesis=False),
    "hopper-fs1": _hopper("hopper-fs1", thesis=True),
    **{
        game.lower(): EnvSpec(
            name=game.lower(),
            gym_id=f"{game}NoFrameskip-v4",
            state="image",
            expert_algo="ppo",
            reset_action=0.0,
            description=f"Atari {game}: 32x32 grey frames, two stacked; previous action drawn as a digit",
        )
        for game in ("Pong", "Enduro", "UpNDown")
    },
}


def name_for_protocol(env: str, protocol: str) -> str:
    """The name that runs ``env``'s task under ``protocol`` now: ``env`` where that is its protocol, else the
    registered name of the same task that has it (rows written under ``hopper`` before its default changed
    are reproduced by ``hopper-fs4``), else ``env``."""
    spec = get_spec(env)
    if spec.protocol == protocol:
        return env
    same_task = [n for n, s in REGISTRY.items() if s.expert_name == spec.expert_name and s.protocol == protocol]
    return same_task[0] if same_task else env


def register_atari() -> None:
    """Make the ALE's environments known to Gymnasium (the ROMs ship inside ale-py)."""
    import ale_py

    gym.register_envs(ale_py)


def known_envs() -> list[str]:
    return sorted(REGISTRY) + ["gym:ENV_ID"]


def get_spec(name: str) -> EnvSpec:
    """The spec of a study environment, or of ``gym:ENV_ID`` for any Gymnasium id."""
    if name in REGISTRY:
        return REGISTRY[name]
    if name.startswith("gym:") and len(name) > 4:
        gym_id = name[4:]
        if gym_id.startswith("ALE/"):
            register_atari()  # so that the answer is about its image frames, not an unknown id
        registered = import_env_module(gym_id)
        try:
            gym.spec(registered)
        except Exception as exc:  # gymnasium raises several error types here
            raise ValueError(f"unknown Gymnasium environment {gym_id!r}: {exc}") from None
        check_gym_spaces(gym_id)
        # PPO serves discrete and continuous actions; the previous action at reset is 0 (zeros).
        return EnvSpec(name=name, gym_id=gym_id, state="vector", expert_algo="ppo")
    raise ValueError(f"unknown environment {name!r}; known: {', '.join(known_envs())}")


def import_env_module(gym_id: str) -> str:
    """``mypkg.envs:Braking-v0``: import ``mypkg.envs`` (which registers its ids), return ``Braking-v0``.

    The module is looked up among the installed packages, then in the current directory (a
    console script such as ``ccil`` does not put it on ``sys.path``). An id without a module is
    returned as it is. Gymnasium's own ``make`` accepts the same ``module:id`` form.
    """
    if ":" not in gym_id:
        return gym_id
    module, registered = gym_id.split(":", 1)
    if not module or not registered:
        raise ValueError(f"gym:{gym_id}: expected gym:MODULE:ENV_ID (a module that registers ENV_ID), e.g. gym:mypkg.envs:Braking-v0")
    try:
        _import_with_cwd(module)
    except Exception as exc:  # the user's module may fail in any way as it imports
        first = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise ValueError(f"gym:{gym_id}: cannot import module {module!r} ({first}); install it or run from the folder that holds it") from None
    return registered


def env_source_digest(name: str) -> str:
    """The SHA-256 of the module that registers a ``gym:MODULE:ENV_ID`` environment ("" for any other).

    The library's own environments are in the cache keys already (their source); a user's module
    is not, so the studies on it add this: an edited environment is a new study, not a stale hit.
    """
    import hashlib
    import importlib.util

    gym_id = get_spec(name).gym_id
    if ":" not in gym_id:
        return ""
    found = importlib.util.find_spec(gym_id.split(":", 1)[0])
    if found is None or not found.origin or not found.has_location:
        return ""
    with open(found.origin, "rb") as f:
        return hashlib.sha256(f.read()).hexdigest()


def _import_with_cwd(module: str) -> None:
    import importlib
    import os
    import sys

    try:
        importlib.import_module(module)
    except ModuleNotFoundError as exc:
        cwd = os.getcwd()
        if cwd in sys.path or not (exc.name and module.startswith(exc.name)):
            raise  # missing below the module itself (its own imports), or the current directory was searched
        sys.path.append(cwd)
        importlib.import_module(module)


SUPPORTED_SPACES = "a 1-D Box observation (a vector state) and a Discrete or 1-D Box action space"


@functools.cache
def check_gym_spaces(gym_id: str) -> bool:
    """Refuse a Gymnasium environment the study cannot run; True when its actions are discrete.

    The imitators read vector states, and the previous action (the nuisance) is
    appended to them, so the observation must be a 1-D Box and the action a
    Discrete or a 1-D Box. Images, Dict or Tuple observations and MultiDiscrete
    or MultiBinary actions are refused in one line naming what is supported.
    """
    try:
        env = gym.make(gym_id)
    except Exception as exc:  # missing extras (box2d, mujoco), bad kwargs
        first = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise ValueError(f"gym:{gym_id}: cannot be made ({first})") from None
    try:
        obs, act = env.observation_space, env.action_space
    finally:
        env.close()
    if not (isinstance(obs, gym.spaces.Box) and len(obs.shape) == 1):
        atari = " (Atari games: the study environments pong, enduro, upndown)" if gym_id.startswith("ALE/") else ""
        raise ValueError(f"gym:{gym_id}: unsupported observation space {obs}; supported: {SUPPORTED_SPACES}{atari}")
    if not (isinstance(act, gym.spaces.Discrete) or (isinstance(act, gym.spaces.Box) and len(act.shape) == 1)):
        raise ValueError(f"gym:{gym_id}: unsupported action space {act}; supported: {SUPPORTED_SPACES}")
    return isinstance(act, gym.spaces.Discrete)


def check_setting(setting: str) -> str:
    if setting not in SETTINGS:
        raise ValueError(f"unknown setting {setting!r}; expected one of {', '.join(SETTINGS)}")
    return setting


def action_dim(space: gym.Space) -> int:
    """How many numbers the previous action adds to the state."""
    if isinstance(space, gym.spaces.Discrete):
        return 1
    if isinstance(space, gym.spaces.Box) and len(space.shape) == 1:
        return int(space.shape[0])
    raise ValueError(
        f"unsupported action space {space}; supported: Discrete, or a 1-D Box (continuous)"
    )


def reset_action_vector(spec: EnvSpec, space: gym.Space) -> np.ndarray:
    value = np.asarray(spec.reset_action, dtype=np.float32).reshape(-1)
    dim = action_dim(space)
    if value.size == 1 and dim > 1:
        value = np.full(dim, value.item(), dtype=np.float32)
    if value.size != dim:
        raise ValueError(f"{spec.name}: reset_action has {value.size} numbers, action has {dim}")
    return value


class PreviousActionWrapper(gym.Wrapper):
    """Append the previous action to a vector observation (the ``confounded`` state).

    At reset the previous action is ``reset_action``; after ``step(a)`` it is ``a`` as the environment executed
    it: a continuous action clamped to the action box (MuJoCo clamps its controls to their ctrlrange; an
    imitator's regression can leave the box), so the state stays inside its declared space.
    """

    def __init__(self, env: gym.Env, reset_action: np.ndarray):
        super().__init__(env)
        obs_space = env.observation_space
        if not (isinstance(obs_space, gym.spaces.Box) and len(obs_space.shape) == 1):
            raise ValueError(f"confounded vector setting needs a 1-D Box state, got {obs_space}")
        self._reset_action = np.asarray(reset_action, dtype=np.float32)
        low, high = _action_bounds(env.action_space)
        self._clamp = (low, high) if isinstance(env.action_space, gym.spaces.Box) else None
        self.observation_space = gym.spaces.Box(
            low=np.concatenate([obs_space.low.astype(np.float32), low]),
            high=np.concatenate([obs_space.high.astype(np.float32), high]),
            dtype=np.float32,
        )

    def reset(self, **kwargs):
        obs, info = self.env.reset(**kwargs)
        return self._augment(obs, self._reset_action), info

    def step(self, action):
        obs, reward, terminated, truncated, info = self.env.step(action)
        prev = np.asarray(action, dtype=np.float32).reshape(-1)
        if self._clamp is not None:
            prev = np.clip(prev, *self._clamp)
        return self._augment(obs, prev), reward, terminated, truncated, info

    @staticmethod
    def _augment(obs, prev: np.ndarray) -> np.ndarray:
        return np.concatenate([np.asarray(obs, dtype=np.float32), prev])


def _action_bounds(space: gym.Space) -> tuple[np.ndarray, np.ndarray]:
    if isinstance(space, gym.spaces.Discrete):
        return (
            np.array([space.start], dtype=np.float32),
            np.array([space.start + space.n - 1], dtype=np.float32),
        )
    return space.low.astype(np.float32), space.high.astype(np.float32)


class WideStartWrapper(gym.Wrapper):
    """MountainCar reset drawn widely, as in the authors' code.

    Position uniform in [-1.0, 0.5], velocity 0.07 * N(0, 1) clipped to the
    environment's speed limit. The standard reset (position in [-0.6, -0.4],
    velocity 0) covers little of the state space; the wide one lets small
    demonstration sets visit the states an imitator reaches.
    """

    def reset(self, *, seed=None, options=None):
        _, info = self.env.reset(seed=seed, options=options)
        base = self.env.unwrapped
        rng = base.np_random
        position = rng.uniform(-1.0, 0.5)
        velocity = float(np.clip(0.07 * rng.standard_normal(), -base.max_speed, base.max_speed))
        base.state = np.array([position, velocity], dtype=np.float64)
        return np.array(base.state, dtype=np.float32), info


def make_env(name: str, setting: str = "original", *, start: str = "standard", registered: bool = False, **kwargs) -> gym.Env:
    """A Gymnasium environment for one study environment and setting, under its protocol (``make_kwargs``).

    ``registered``: the Gymnasium environment as registered instead, without the protocol's arguments: where
    the experts train and are scored in the manifest (one expert serves every protocol of its task).
    """
    spec = get_spec(name)
    check_setting(setting)
    if start not in START_DISTRIBUTIONS:
        raise ValueError(f"unknown start distribution {start!r}; expected one of {START_DISTRIBUTIONS}")
    if spec.state == "image":
        register_atari()
    env = gym.make(spec.gym_id, **{**({} if registered else spec.make_kwargs), **kwargs})
    if start == "wide":
        if spec.gym_id != "MountainCar-v0":
            raise ValueError(f"the wide start distribution is defined for MountainCar only, not {name}")
        env = WideStartWrapper(env)
    if setting == "confounded":
        env = PreviousActionWrapper(env, reset_action_vector(spec, env.action_space))
    return env


def state_dims(name: str, setting: str) -> tuple[int, int]:
    """(number of state variables, number of them that are previous-action nuisances)."""
    env = make_env(name, "original")
    try:
        n_state = int(np.prod(env.observation_space.shape))
        n_nuisance = action_dim(env.action_space) if setting == "confounded" else 0
    finally:
        env.close()
    return n_state + n_nuisance, n_nuisance


def true_graph(name: str, setting: str) -> np.ndarray:
    """The expert's causal graph over the state variables: 1 = cause, 0 = nuisance."""
    n_vars, n_nuisance = state_dims(name, setting)
    graph = np.ones(n_vars, dtype=np.int8)
    if n_nuisance:
        graph[-n_nuisance:] = 0
    return graph
