"""How small can a resume snapshot be? Sizes of one checkpoint's training state in several formats.

Reads an SB3 checkpoint (``--checkpoint checkpoints/enduro/ckpt_N_steps.zip``), or
trains PPO CnnPolicy on Enduro for two rollouts of the Atari settings (8 x 128 steps)
so that Adam's moments are not empty, and prints the bytes of: the SB3 archive as
written, the same archive re-deflated (zip level 9), and the policy and optimizer
state dicts saved by torch raw, gzip -9 and xz -9e (what ``ccil expert snapshot`` writes).

Run: .venv/bin/python bench/snapshot_size.py [--checkpoint PATH]
"""

from __future__ import annotations

import argparse
import gzip
import io
import lzma
import tempfile
import time
import zipfile
from pathlib import Path

import torch


def trained_model():
    from causalcore.data.expert_configs import ATARI_PPO
    from causalcore.data.experts import make_training_env, new_model
    from causalcore.envs.environments import get_spec

    spec = get_spec("enduro")
    venv = make_training_env(spec, ATARI_PPO, seed=0)
    model = new_model(spec, ATARI_PPO, venv, seed=0, device="cpu")
    model.learn(2 * 8 * 128)
    return model


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--checkpoint", default=None, help="an SB3 checkpoint zip (default: train a tiny Enduro PPO)")
    args = parser.parse_args(argv)
    torch.set_num_threads(1)
    from stable_baselines3 import PPO

    with tempfile.TemporaryDirectory() as tmp:
        if args.checkpoint:
            archive = Path(args.checkpoint)
            model = PPO.load(str(archive), device="cpu")
        else:
            model = trained_model()
            archive = Path(tmp) / "ckpt.zip"
            model.save(str(archive))
        with zipfile.ZipFile(archive) as z:
            kinds = {i.compress_type for i in z.infolist()}
            deflated = Path(tmp) / "deflated.zip"
            with zipfile.ZipFile(deflated, "w", compression=zipfile.ZIP_DEFLATED, compresslevel=9) as out:
                for info in z.infolist():
                    out.writestr(info.filename, z.read(info.filename))
        state = io.BytesIO()
        torch.save({"policy": model.policy.state_dict(), "optimizer": model.policy.optimizer.state_dict()}, state)
        raw = state.getvalue()
        weights = io.BytesIO()
        torch.save(model.policy.state_dict(), weights)
        rows = [
            (f"SB3 archive as written (zip compress_type {sorted(kinds)})", archive.stat().st_size, 0.0),
            ("SB3 archive re-deflated (zip level 9)", deflated.stat().st_size, 0.0),
            ("torch state dicts (policy + optimizer), raw", len(raw), 0.0),
        ]
        for name, compress in [("gzip -9", lambda b: gzip.compress(b, 9)), ("xz -9e", lambda b: lzma.compress(b, preset=9 | lzma.PRESET_EXTREME))]:
            start = time.perf_counter()
            rows.append((f"torch state dicts, {name}", len(compress(raw)), time.perf_counter() - start))
        rows.append(("policy weights only, xz -9e (no optimizer: not resumable)", len(lzma.compress(weights.getvalue(), preset=9 | lzma.PRESET_EXTREME)), 0.0))
    print(f"{archive.name}: {model.num_timesteps} steps")
    for name, size, seconds in rows:
        print(f"  {name:<62} {size / 1e6:8.2f} MB{f'  ({seconds:.1f} s)' if seconds else ''}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
