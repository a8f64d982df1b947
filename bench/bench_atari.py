"""Atari throughput (thesis ch. 3): demonstrations, behavioural cloning and evaluation against the bare emulator.

Prints, for Pong on this machine:
- raw emulator: agent steps/s of SB3's AtariWrapper (4 emulator frames each) under random actions;
- demonstration generation: samples/s of ``write_atari_demos`` (the expert's CNN on 84x84x4
  frames, 32x32 two-frame states, streamed to Parquet);
- BC training: samples/s of ``train_atari_bc`` on [2, 32, 32] uint8 states, both settings, at the
  Atari default (batch, precision) and at the former default (batch 64, float32), measured in turn,
  each against a bare torch loop (the same network, optimizer and precision on the same minibatches,
  already gathered, drawn and scaled: what the loop costs beyond the network);
- imitator evaluation: agent steps/s of ``evaluate_atari_imitator`` (games batched, one
  forward pass per step) against the raw emulator stepping the same number of games;
- memory: the process's peak resident memory (``getrusage`` maxrss) after loading ``--size``
  samples from Parquet (the pool repeated) and training on them.

The expert is the newest checkpoint in checkpoints/pong/ if one exists, else an untrained
PPO CnnPolicy (throughput does not depend on how well it plays, only on game lengths).
Run: .venv/bin/python bench/bench_atari.py [--threads 1] [--size 200000]
(2 threads ran 3-4x slower than 1 on the 2 shared cores this was measured on.)
"""

from __future__ import annotations

import argparse
import resource
import tempfile
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import torch

from causalcore.data.atari_demos import write_atari_demos
from causalcore.data.demonstrations import Demonstrations, load_demos
from causalcore.data.expert_configs import ATARI_PPO
from causalcore.data.experts import Expert, make_training_env
from causalcore.data.paths import PROJECT_ROOT
from causalcore.envs.atari import imitator_states, make_eval_env, n_actions
from causalcore.envs.atari_rollout import run_atari_episodes
from causalcore.envs.environments import get_spec
from causalcore.imitation.atari_cnn import AtariCNN, ImitatorPolicy
from causalcore.imitation.bc import BCConfig, train_atari_bc
from causalcore.studies.defaults import bc_config

GAME = "pong"


def expert() -> tuple[Expert, str]:
    from stable_baselines3 import PPO

    ckpts = sorted(
        (PROJECT_ROOT / "checkpoints" / GAME).glob("ckpt_*_steps.zip"), key=lambda p: int(p.stem.split("_")[1])
    )
    for path in reversed(ckpts):
        try:
            return Expert(env=GAME, model=PPO.load(str(path), device="cpu")), path.name
        except Exception:  # still being written
            continue
    venv = make_training_env(get_spec(GAME), replace(ATARI_PPO, n_envs=1), seed=0)
    model = PPO("CnnPolicy", venv, seed=0, device="cpu")
    venv.close()
    return Expert(env=GAME, model=model), "untrained PPO"


def raw_emulator(n_games: int, steps: int) -> float:
    """Agent steps/s of the bare AtariWrapper, ``n_games`` games stepped in turn, random actions."""
    envs = [make_eval_env(GAME) for _ in range(n_games)]
    rng = np.random.default_rng(0)
    for i, env in enumerate(envs):
        env.reset(seed=i)
    start = time.perf_counter()
    for _ in range(steps):
        for env in envs:
            _, _, terminated, truncated, _ = env.step(int(rng.integers(env.action_space.n)))
            if terminated or truncated:
                env.reset()
    elapsed = time.perf_counter() - start
    for env in envs:
        env.close()
    return n_games * steps / elapsed


def bare_torch_loop(demos: Demonstrations, setting: str, config: BCConfig, steps: int, seed: int = 0) -> float:
    """Samples/s of the network alone: forward, cross-entropy, backward and Adam on minibatches gathered,
    drawn, scaled and laid out beforehand (16 of them, cycled), in ``config``'s batch and precision."""
    actions = n_actions(GAME)
    generator = torch.Generator().manual_seed(seed)
    frames, prev = torch.from_numpy(np.ascontiguousarray(demos.obs)), torch.as_tensor(demos.prev_action[:, 0], dtype=torch.long)
    target = torch.as_tensor(demos.action, dtype=torch.long)
    batch = min(config.batch_size, len(demos))
    batches = []
    for _ in range(16):
        idx = torch.randint(0, len(demos), (batch,), generator=generator)
        x = imitator_states(frames[idx], prev[idx], setting, actions).float().div(255.0)  # [B, 2, 32, 32]
        batches.append((x.contiguous(memory_format=torch.channels_last), target[idx]))
    torch.manual_seed(seed)
    net = AtariCNN(actions).net.to(memory_format=torch.channels_last)
    optimizer = torch.optim.Adam(net.parameters(), lr=config.learning_rate)
    start = time.perf_counter()
    for step in range(steps):
        x, y = batches[step % len(batches)]
        with torch.autocast("cpu", dtype=torch.bfloat16, enabled=config.precision == "bfloat16"):
            logits = net(x)
        loss = torch.nn.functional.cross_entropy(logits.float(), y)
        optimizer.zero_grad(set_to_none=True)
        loss.backward()
        optimizer.step()
    return steps * batch / (time.perf_counter() - start)


def write_repeated(demos: Demonstrations, size: int, path: Path) -> Path:
    """``size`` samples, the pool repeated, written a pool at a time (the memory peak is what loading them costs,
    not building them; memory and throughput do not depend on which frames)."""
    import pyarrow.parquet as pq

    table = demos.to_arrow()
    with pq.ParquetWriter(path, table.schema) as writer:
        for lo in range(0, size, len(demos)):
            writer.write_table(table.slice(0, min(len(demos), size - lo)))
    return path


def peak_rss_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024  # Linux reports KiB


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--threads", type=int, default=1, help="torch threads")
    parser.add_argument("--demos", type=int, default=3000, help="demonstration samples to generate")
    parser.add_argument("--bc-samples", type=int, default=20_000, help="training samples per throughput measurement")
    parser.add_argument("--rounds", type=int, default=2, help="rounds of the throughput measurements, each config in turn")
    parser.add_argument("--former-threads", type=int, default=1, help="torch threads of the former BC config (issue 17 measured it on 1)")
    parser.add_argument("--size", type=int, default=None, help="samples for the memory peak of loading and training (e.g. 200000)")
    parser.add_argument("--games", type=int, default=8, help="games evaluated together")
    parser.add_argument("--eval-steps", type=int, default=400, help="steps per evaluated game (cap)")
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    print(f"Atari throughput, {GAME}, {args.threads} torch thread(s); agent steps = 4 emulator frames each")

    raw1 = raw_emulator(1, 1500)
    print(f"  raw emulator (AtariWrapper), 1 game       : {raw1:8.0f} steps/s  ({4 * raw1:.0f} emulator frames/s)")

    exp, which = expert()
    with tempfile.TemporaryDirectory(prefix="ccil-bench-atari-") as tmp:
        start = time.perf_counter()
        path = write_atari_demos(GAME, exp.act, args.demos, seed=0, path=Path(tmp) / "demos.parquet")
        gen = args.demos / (time.perf_counter() - start)
        print(f"  demonstration generation ({which:>13}): {gen:8.0f} samples/s  ({path.stat().st_size / args.demos:.0f} B/sample on disk)")
        start = time.perf_counter()
        demos = load_demos(path)
        print(f"  demonstration loading (Parquet, chunked)   : {len(demos) / (time.perf_counter() - start):8.0f} samples/s")

    # Each config in turn, every round, so that a shared machine's load falls on all of them alike.
    configs = {"default": bc_config(GAME), "former": BCConfig(batch_size=64, precision="float32")}
    threads = {"default": args.threads, "former": args.former_threads}
    rates: dict[tuple[str, str, str], list[float]] = {}
    models = {}
    for _ in range(args.rounds):
        for name, base in configs.items():
            torch.set_num_threads(threads[name])
            steps = max(1, args.bc_samples // base.batch_size)
            config = replace(base, steps=steps, epochs=None)
            for setting in ("original", "confounded"):
                result = train_atari_bc(demos, setting, n_actions=n_actions(GAME), config=config, seed=0)
                models[setting] = result.model
                rates.setdefault((name, setting, "train_atari_bc"), []).append(result.samples_per_second)
                rates.setdefault((name, setting, "bare torch"), []).append(bare_torch_loop(demos, setting, config, steps))
    for name, base in configs.items():
        print(f"  BC training, {name} config: batch {base.batch_size}, {base.precision}, channels-last, {threads[name]} thread(s) (samples/s, rounds in turn)")
        for setting in ("original", "confounded"):
            ours, bare = rates[(name, setting, "train_atari_bc")], rates[(name, setting, "bare torch")]
            print(f"    {setting:<10} train_atari_bc {' '.join(f'{r:6.0f}' for r in ours)}   bare torch loop {' '.join(f'{r:6.0f}' for r in bare)}"
                  f"   -> {100 * np.median(ours) / np.median(bare):.0f}% of the bare loop")
    (new, old) = configs
    for setting in ("original", "confounded"):
        ratio = np.median(rates[(new, setting, "train_atari_bc")]) / np.median(rates[(old, setting, "train_atari_bc")])
        print(f"    {setting:<10} default / former: {ratio:.2f}x")
    torch.set_num_threads(args.threads)

    start = time.perf_counter()
    policy = ImitatorPolicy(models["confounded"], "confounded")
    episodes = run_atari_episodes(GAME, policy, args.games, seed=0, max_steps=args.eval_steps, expert_view=False)
    steps = episodes.total_steps
    elapsed = time.perf_counter() - start
    raw = raw_emulator(args.games, 300)
    print(f"  imitator evaluation, {args.games} games batched       : {steps / elapsed:8.0f} steps/s  ({steps} steps, confounded: digit drawn each step)")
    print(f"  raw emulator, {args.games} games in turn              : {raw:8.0f} steps/s  -> evaluation at {100 * steps / elapsed / raw:.0f}% of the bare emulator")
    print(f"  peak resident memory so far                : {peak_rss_mb():8.0f} MB")

    if args.size:
        with tempfile.TemporaryDirectory(prefix="ccil-bench-atari-") as tmp:
            path = write_repeated(demos, args.size, Path(tmp) / "large.parquet")
            del models
            before = peak_rss_mb()
            large = load_demos(path)
            loaded = peak_rss_mb()
            config = replace(bc_config(GAME), steps=50, epochs=None)
            train_atari_bc(large, "confounded", n_actions=n_actions(GAME), config=config, seed=0)
            print(f"  memory at {args.size} samples ({large.obs.nbytes / 1e6:.0f} MB of frames): peak {before:.0f} MB before loading, "
                  f"{loaded:.0f} MB loaded, {peak_rss_mb():.0f} MB after {config.steps} training steps and the data set's loss")


if __name__ == "__main__":
    main()
