"""Experts: training, verified loading and evaluation (their configurations: ``causalcore.data.expert_configs``).

Trained experts ship under ``experts/`` with
a manifest holding the checksum of every file (model archives contain
pickles, so nothing is loaded before its checksum matches), the training
steps and seed, and the evaluation return.
"""

from __future__ import annotations

import copy
import json
import os
import sys
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from causalcore.data import seeds
from causalcore.data.atomic import write_text_atomic
from causalcore.data.expert_configs import ExpertConfig, _linear, expert_config
from causalcore.data.paths import file_sha256 as sha256  # re-exported: the manifest's checksum
from causalcore.data.paths import safe_name
from causalcore.data.resume_snapshot import (
    SNAPSHOT_FILE,
    Snapshot,
    apply_snapshot,
    check_snapshot_algo,
    checkpoints,
    newest_readable_checkpoint,
    read_snapshot,
    snapshot_of,
    write_snapshot,
)
from causalcore.envs.environments import EnvSpec, get_spec, make_env
from causalcore.envs.rollout import Episodes, run_episodes

MODEL_FILE = "model.zip"
NORM_FILE = "obs_norm.npz"


class ExpertError(ValueError):
    """An expert is missing, corrupted, or belongs to another environment."""
















def expert_folder(experts_dir: str | Path, env: str) -> Path:
    """Where ``env``'s expert files live: ``experts/mountaincar``, ``experts/gym_CartPole-v1``.

    The manifest is keyed by the environment's name as given (``gym:CartPole-v1``);
    the folder by its filesystem-safe form.
    """
    return Path(experts_dir) / safe_name(env)


def _algo_class(algo: str):
    if algo == "dqn":
        from stable_baselines3 import DQN

        return DQN
    if algo == "ppo":
        from stable_baselines3 import PPO

        return PPO
    if algo == "sac":
        from stable_baselines3 import SAC

        return SAC
    if algo == "trpo":
        from sb3_contrib import TRPO

        return TRPO
    raise ValueError(f"unknown algorithm {algo!r}")


def make_training_env(spec: EnvSpec, config: ExpertConfig, seed: int):
    """The SB3 vectorized environment an expert trains in.

    Atari: SB3's AtariWrapper (no-op reset, frame skip 4, 84x84 grey, clipped
    rewards and life loss as episode end while training) and 4 stacked frames,
    in subprocesses on a machine with 4 cores or more. The emulator is made by
    a module-level function that registers the ROMs itself, since a spawned
    subprocess has not imported ``ale_py``.
    """
    from stable_baselines3.common.env_util import make_atari_env, make_vec_env
    from stable_baselines3.common.vec_env import SubprocVecEnv, VecFrameStack, VecNormalize

    if spec.state == "image":
        from functools import partial

        from causalcore.envs.atari import EXPERT_STACK, make_ale

        # Subprocesses pay off only with cores to spare (a GPU machine); on 2 cores
        # stepping the emulators in-process is faster.
        vec_cls = SubprocVecEnv if config.n_envs > 1 and (os.cpu_count() or 1) >= 4 else None
        make = partial(make_ale, spec.gym_id, render_mode="rgb_array", **spec.make_kwargs)
        venv = make_atari_env(make, n_envs=config.n_envs, seed=seed, vec_env_cls=vec_cls)
        return VecFrameStack(venv, n_stack=EXPERT_STACK)

    venv = make_vec_env(lambda: make_env(spec.name, "original", registered=True), n_envs=config.n_envs, seed=seed)
    if config.normalize_obs:
        # As the RL zoo's `normalize: true`: observations and rewards while training; the
        # observation statistics ship with the expert, rewards are never normalized at evaluation.
        venv = VecNormalize(venv, norm_obs=True, norm_reward=True)
    return venv


def _hyperparams(config: ExpertConfig) -> dict:
    params = copy.deepcopy(config.hyperparams)  # SB3 writes into policy_kwargs
    for name in config.linear_decay:
        params[name] = _linear(params[name])
    return params


def train_expert(
    env: str,
    out_dir: str | Path,
    *,
    seed: int = 0,
    algo: str | None = None,
    steps: int | None = None,
    checkpoint_dir: str | Path | None = None,
    checkpoint_every: int = 50_000,
    n_envs: int | None = None,
    device: str = "auto",
    progress_bar: bool = False,
    snapshot: str | Path | None = None,
) -> dict:
    """Train an expert, save it, and evaluate it against a random policy on the same episodes.

    Resumes from the newest of the checkpoints in ``checkpoint_dir`` and the
    committed resume snapshot (``snapshot``, default ``out_dir/resume.pt.xz``).
    Returns the manifest entry of the new expert (checksums, steps, returns).
    """
    spec = check_own_expert(env)
    config = expert_config(env, algo, steps)
    if n_envs is not None:
        if n_envs <= 0:
            raise ValueError(f"--n-envs must be positive, got {n_envs}")
        config = ExpertConfig(**{**config.__dict__, "n_envs": n_envs})
    out_dir = Path(out_dir)
    checkpoint_dir = Path(checkpoint_dir) if checkpoint_dir else out_dir / "checkpoints"
    checkpoint_dir.mkdir(parents=True, exist_ok=True)
    snapshot = Path(snapshot) if snapshot else out_dir / SNAPSHOT_FILE

    venv = make_training_env(spec, config, seed)
    model, venv, origin = resume_or_start(spec, config, venv, checkpoint_dir, snapshot, seed=seed, device=device)
    print(f"{env}: {origin}")
    best_dir = checkpoint_dir / "best"
    remaining = config.steps - int(model.num_timesteps)
    if remaining > 0:
        callbacks = _training_callbacks(spec, config, checkpoint_dir, checkpoint_every, best_dir, seed)
        model.learn(total_timesteps=remaining, callback=callbacks, reset_num_timesteps=model.num_timesteps == 0, progress_bar=progress_bar)
    trained_steps = int(model.num_timesteps)
    if config.keep_best_every and (best_dir / "best_model.zip").exists():
        model = _algo_class(config.algo).load(str(best_dir / "best_model.zip"), device=device)
    files = _save_expert(model, venv, config, out_dir)
    venv.close()
    return _evaluated_entry(env, Expert(env=env, model=model, normalization=_read_norm(files.get(NORM_FILE))), config, files, trained_steps, seed)


def check_own_expert(env: str) -> EnvSpec:
    """``env``'s spec, if it trains an expert of its own; a protocol of another environment acts with that one's."""
    spec = get_spec(env)
    if spec.expert_name != spec.name:
        raise ExpertError(f"{env} is a protocol of {spec.expert_name} and acts with its expert; train that one: `ccil expert train --env {spec.expert_name}`")
    return spec


def new_model(spec: EnvSpec, config: ExpertConfig, venv, *, seed: int, device: str):
    """An untrained SB3 model of the configured algorithm and hyperparameters."""
    policy = "CnnPolicy" if spec.state == "image" else "MlpPolicy"
    return _algo_class(config.algo)(policy, venv, seed=seed, device=device, verbose=0, **_hyperparams(config))


def resume_or_start(spec: EnvSpec, config: ExpertConfig, venv, checkpoint_dir: Path, snapshot: Path, *, seed: int, device: str):
    """(model, venv, what it started from): the newest of the local checkpoints and the snapshot, else a new model.

    A local checkpoint wins a tie: it holds SB3's whole state (and DQN's replay buffer).
    A checkpoint that does not load (its writing was cut short) gives way to the one before it.
    """
    snap = read_snapshot(snapshot) if snapshot.exists() else None
    snap_steps = snap.num_timesteps if snap is not None else -1
    for done, path in checkpoints(checkpoint_dir):
        if done < snap_steps:
            break
        loaded = _load_checkpoint(config, venv, checkpoint_dir, path, done, device)
        if loaded is not None:
            return (*loaded, f"resuming from checkpoint {path} ({done} steps)")
        print(f"skipping {path}: unreadable (cut short while written?)", file=sys.stderr)
    model = new_model(spec, config, venv, seed=seed, device=device)
    if snap is None:
        return model, venv, f"training from scratch ({config.source})"
    check_snapshot_algo(spec.name, config.algo, config.normalize_obs)
    apply_snapshot(model, snap, spec.name, config.algo)
    return model, venv, f"resuming from snapshot {snapshot} ({snap.num_timesteps} steps, taken from {snap.source or 'a checkpoint'})"


def _load_checkpoint(config: ExpertConfig, venv, checkpoint_dir: Path, path: Path, done: int, device: str):
    """(model, venv) from one SB3 checkpoint and its side files (VecNormalize, replay buffer), or None."""
    if config.normalize_obs:
        from stable_baselines3.common.vec_env import VecNormalize

        norm = checkpoint_dir / f"ckpt_vecnormalize_{done}_steps.pkl"
        if norm.exists():
            venv = VecNormalize.load(str(norm), venv.venv)
    try:
        model = _algo_class(config.algo).load(str(path), env=venv, device=device)
    except Exception:  # noqa: BLE001 - a truncated zip fails in several ways
        return None
    buffer = checkpoint_dir / f"ckpt_replay_buffer_{done}_steps.pkl"
    if buffer.exists() and hasattr(model, "load_replay_buffer"):
        model.load_replay_buffer(str(buffer))
    return model, venv


def _training_callbacks(spec: EnvSpec, config: ExpertConfig, checkpoint_dir: Path, checkpoint_every: int, best_dir: Path, seed: int) -> list:
    from stable_baselines3.common.callbacks import CheckpointCallback, EvalCallback

    callbacks = [
        CheckpointCallback(
            save_freq=max(checkpoint_every // config.n_envs, 1),
            save_path=str(checkpoint_dir),
            name_prefix="ckpt",
            save_replay_buffer=config.algo == "dqn",
            save_vecnormalize=config.normalize_obs,
        )
    ]
    if config.keep_best_every:
        eval_env = make_training_env(spec, ExpertConfig(**{**config.__dict__, "n_envs": 1}), seeds.EXPERT_SELECTION + seed)
        callbacks.append(
            EvalCallback(eval_env, n_eval_episodes=config.keep_best_episodes, eval_freq=max(config.keep_best_every // config.n_envs, 1),
                         best_model_save_path=str(best_dir), deterministic=True, verbose=0)
        )
    return callbacks


def _save_expert(model, venv, config: ExpertConfig, out_dir: Path) -> dict[str, Path]:
    """The expert's files: the SB3 model and, when trained on normalized observations, their statistics."""
    out_dir.mkdir(parents=True, exist_ok=True)
    files = {MODEL_FILE: out_dir / MODEL_FILE}
    model.save(str(files[MODEL_FILE]))
    if config.normalize_obs:
        rms = venv.obs_rms
        files[NORM_FILE] = out_dir / NORM_FILE
        np.savez(files[NORM_FILE], mean=rms.mean, var=rms.var, clip=venv.clip_obs, epsilon=venv.epsilon)
    return files


def _evaluated_entry(env: str, expert: Expert, config: ExpertConfig, files: dict[str, Path], trained_steps: int, seed: int) -> dict:
    """The manifest entry: the expert's and a random policy's returns on the same evaluation episodes."""
    from causalcore.data.expert_score import random_policy_return

    eval_seed = seeds.EXPERT_EVALUATION + seed
    result = evaluate_expert(expert, n_episodes=config.eval_episodes, seed=eval_seed, registered=True)  # where it trained
    return {
        "env": env,
        "gym_id": get_spec(env).gym_id,
        "algo": config.algo,
        "steps": trained_steps,
        "selection": f"best of evaluations every {config.keep_best_every} steps ({config.keep_best_episodes} episodes each)" if config.keep_best_every else "final policy",
        "seed": seed,
        "hyperparams": {k: repr(v) for k, v in config.hyperparams.items()},
        "hyperparams_source": config.source,
        "files": {name: sha256(path) for name, path in files.items()},
        "eval_episodes": config.eval_episodes,
        "eval_return_mean": float(np.mean(result.returns)),
        "eval_return_std": float(np.std(result.returns)),
        "random_return_mean": random_policy_return(env, config.eval_episodes, eval_seed, registered=True),
    }


def take_snapshot(env: str, checkpoint_dir: str | Path, path: str | Path, algo: str | None = None) -> Snapshot:
    """Write the newest readable checkpoint's resume point to ``path`` (replacing it); returns what was written."""
    config = expert_config(env, algo)
    check_snapshot_algo(env, config.algo, config.normalize_obs)
    cls = _algo_class(config.algo)
    newest = newest_readable_checkpoint(checkpoint_dir, lambda p: cls.load(str(p), device="cpu"))
    if newest is None:
        raise ExpertError(f"no readable checkpoint ckpt_<N>_steps.zip in {checkpoint_dir}; train with `ccil expert train --env {env}` first")
    _, ckpt, model = newest
    snap = snapshot_of(model, get_spec(env).name, config.algo, source=ckpt.name)
    write_snapshot(snap, path)
    return snap


@dataclass
class Expert:
    """A trained expert acting on batches of original (unnormalized) states."""

    env: str
    model: object
    normalization: dict | None = None

    def act(self, obs: np.ndarray) -> np.ndarray:
        """Greedy actions for a batch of states: [B, d] vectors or, for Atari, uint8 [B, 84, 84, 4] frames."""
        action, _ = self.model.predict(self._policy_input(obs), deterministic=True)
        return action

    def _policy_input(self, obs: np.ndarray) -> np.ndarray:
        """What the network sees: frames stay uint8 (SB3 scales images itself), vectors normalized as in training."""
        obs = np.asarray(obs)
        if obs.dtype != np.uint8:
            obs = obs.astype(np.float32)
        if self.normalization is not None:
            n = self.normalization
            obs = np.clip((obs - n["mean"]) / np.sqrt(n["var"] + n["epsilon"]), -n["clip"], n["clip"])
        return obs

    def sample(self, obs: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """Actions drawn from the expert's Gaussian policy, clipped to the action bounds.

        The draw uses ``rng``, not torch's global generator: tasks run concurrently in threads,
        and a shared generator would make every set of demonstrations depend on the others.
        """
        import torch
        from stable_baselines3.common.distributions import DiagGaussianDistribution

        space = self.model.action_space
        dist_kind = getattr(self.model.policy, "action_dist", None)  # DQN's policy has none: it is greedy in Q
        if not isinstance(dist_kind, DiagGaussianDistribution):
            raise ValueError(f"{self.env}: sampled demonstrations need a Gaussian policy; this expert's is {type(self.model.policy).__name__}")
        obs = self._policy_input(np.asarray(obs, dtype=np.float32))
        with torch.no_grad():
            dist = self.model.policy.get_distribution(torch.as_tensor(obs, device=self.model.device)).distribution
            mean, std = dist.mean.cpu().numpy(), dist.stddev.cpu().numpy()
        return np.clip(mean + std * rng.standard_normal(mean.shape), space.low, space.high).astype(np.float32)


def _read_norm(path: Path | None) -> dict | None:
    if path is None:
        return None
    with np.load(path) as data:
        return {k: data[k].astype(np.float32) for k in ("mean", "var", "clip", "epsilon")}


def evaluate_expert(
    expert: Expert, n_episodes: int, seed: int, start: str = "standard", progress: Callable[[int], None] | None = None,
    *, registered: bool = False,
) -> Episodes:
    """Returns of ``n_episodes`` greedy episodes; Atari: full games, raw scores (causalcore.envs.atari).

    Under the protocol of ``expert.env``, or (``registered``) in the Gymnasium environment as registered.
    ``progress(k)`` is called as episodes finish (vector states; e.g. a tqdm bar's ``update``).
    """
    if get_spec(expert.env).state == "image":
        from causalcore.envs.atari_rollout import evaluate_atari_expert

        return evaluate_atari_expert(expert, n_episodes, seed, start)
    return run_episodes(lambda: make_env(expert.env, "original", start=start, registered=registered), expert.act, n_episodes, seed, progress=progress)


# --- the manifest -----------------------------------------------------------------


def read_manifest(experts_dir: str | Path) -> dict:
    path = Path(experts_dir) / "manifest.json"
    if not path.exists():
        return {}
    try:
        return json.loads(path.read_text())
    except json.JSONDecodeError as exc:
        raise ExpertError(f"{path}: not valid JSON ({exc})") from None


def register_expert(experts_dir: str | Path, entry: dict) -> Path:
    """Add or replace an environment's entry in the manifest (atomically)."""
    experts_dir = Path(experts_dir)
    manifest = read_manifest(experts_dir)
    manifest[entry["env"]] = entry
    path = experts_dir / "manifest.json"
    return write_text_atomic(json.dumps(manifest, indent=2, sort_keys=True) + "\n", path)


def verify_expert(env: str, experts_dir: str | Path) -> dict:
    """The manifest entry of ``env``'s expert, after checking every file's checksum.

    A protocol of another environment (``hopper-fs1``) has that environment's expert (``hopper``).
    """
    experts_dir = Path(experts_dir)
    name = get_spec(env).expert_name
    entry = read_manifest(experts_dir).get(name)
    if entry is None:
        raise ExpertError(
            f"no expert for {name!r} in {experts_dir}/manifest.json; train one with `ccil expert train --env {name}`"
        )
    if entry.get("env") != name:
        raise ExpertError(f"{experts_dir}/manifest.json: the entry for {name!r} was trained for {entry.get('env')!r}")
    if entry.get("gym_id", get_spec(env).gym_id) != get_spec(env).gym_id:
        raise ExpertError(
            f"{experts_dir}/manifest.json: the {name!r} expert was trained on {entry['gym_id']}, not {get_spec(env).gym_id}; "
            f"retrain it with `ccil expert train --env {name}`"
        )
    for file, digest in entry["files"].items():
        path = expert_folder(experts_dir, name) / file
        if not path.exists():
            raise ExpertError(f"{path}: missing expert file; retrain with `ccil expert train --env {name}`")
        if sha256(path) != digest:
            raise ExpertError(
                f"{path}: checksum mismatch with experts/manifest.json (corrupted or replaced); "
                f"restore it from git or retrain with `ccil expert train --env {name}`"
            )
    return entry


def load_expert(env: str, experts_dir: str | Path, device: str = "cpu") -> Expert:
    """Load a shipped expert, verified against the manifest first; it acts in ``env`` (its protocol included)."""
    entry = verify_expert(env, experts_dir)
    if entry["gym_id"] != get_spec(env).gym_id:
        raise ExpertError(f"the {env!r} expert was trained on {entry['gym_id']}, not {get_spec(env).gym_id}")
    folder = expert_folder(experts_dir, get_spec(env).expert_name)
    model = _algo_class(entry["algo"]).load(str(folder / MODEL_FILE), device=device)
    norm = folder / NORM_FILE
    return Expert(env=env, model=model, normalization=_read_norm(norm) if NORM_FILE in entry["files"] else None)


def load_model_file(path: str | Path, env: str, device: str = "cpu") -> Expert:
    """A user's own SB3 model (``--expert PATH``): its algorithm read from the archive, its spaces checked against ``env``.

    Not a shipped expert, so no checksum: the archive holds pickles, load only files you trust.
    VecNormalize statistics are not read (an expert trained with them acts on normalized states).
    """
    import zipfile

    path = Path(path)
    if not path.is_file():
        raise ExpertError(f"{path}: no such expert model file")
    try:
        with zipfile.ZipFile(path) as archive:
            data = json.loads(archive.read("data"))
    except (zipfile.BadZipFile, KeyError, json.JSONDecodeError, OSError):
        raise ExpertError(f"{path}: not a stable-baselines3 model archive (model.save(PATH) writes one)") from None
    module = str(data.get("policy_class", {}).get("__module__", ""))
    algo = next((a for a in ("dqn", "sac", "trpo") if f".{a}." in module), "ppo")  # actor-critic policies load as PPO
    try:
        model = _algo_class(algo).load(str(path), device=device)
    except Exception as exc:  # SB3 raises many kinds for a foreign or damaged archive
        raise ExpertError(f"{path}: cannot load the model ({str(exc).splitlines()[0] if str(exc) else type(exc).__name__})") from None
    probe = make_env(env, "original")
    try:
        obs_space, act_space = probe.observation_space, probe.action_space
    finally:
        probe.close()
    if model.observation_space.shape != obs_space.shape or type(model.action_space) is not type(act_space) or \
            getattr(model.action_space, "n", None) != getattr(act_space, "n", None) or model.action_space.shape != act_space.shape:
        raise ExpertError(f"{path}: the model acts on {model.observation_space} -> {model.action_space}, "
                          f"the {env} environment has {obs_space} -> {act_space}")
    return Expert(env=env, model=model)
