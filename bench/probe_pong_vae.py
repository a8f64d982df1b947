"""What the intervention study's VAE holds on Pong: its latents probed against the emulator's RAM.

The flow's representation step on its own (the tasks called as plain functions,
no Prefect): ``n_frames`` expert states of the VAE's seed (RAM recorded beside
them), the VAE fitted on the confounded frames, and the probes
(``causalcore.representation.probes``) on held-out episodes of those frames.

Run: OMP_NUM_THREADS=1 nice -n 5 .venv/bin/python bench/probe_pong_vae.py --out /tmp/probe-pong [--frames 20000] [--steps 5000]
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import torch

from causalcore.data import seeds
from causalcore.data.experts import verify_expert
from causalcore.data.paths import experts_dir
from causalcore.representation.probes import summary_text
from causalcore.representation.vae_training import VAEConfig
from tasks.demos import generate_demos
from tasks.probes import probe_vae
from tasks.vae import fit_vae


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", required=True)
    parser.add_argument("--frames", type=int, default=20_000)
    parser.add_argument("--steps", type=int, default=5000)
    parser.add_argument("--latent-dim", type=int, default=30)
    parser.add_argument("--threads", type=int, default=1)
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    root, env = Path(args.out), "pong"
    sha = verify_expert(env, experts_dir())["files"]["model.zip"]
    config = VAEConfig(latent_dim=args.latent_dim, steps=args.steps).to_dict()
    started = time.perf_counter()
    frames = generate_demos.fn(env, "vae", args.frames, seeds.VAE_FRAMES, "standard", str(experts_dir()), sha,
                               str(root / "demos" / f"vae-n{args.frames}.parquet"))  # fmt: skip
    print(f"{args.frames} expert states with RAM: {time.perf_counter() - started:.0f} s", flush=True)
    started = time.perf_counter()
    vae = fit_vae.fn(env, "confounded", frames, args.frames, config, str(root / "models" / "vae.pt"))
    print(f"VAE ({config}): {time.perf_counter() - started:.0f} s, recon MSE {vae['recon_mse']:.5f} (mean image {vae['pixel_variance']:.5f})", flush=True)
    record = probe_vae.fn(env, "confounded", vae, config, frames, args.frames, str(root / "probes" / env / "vae.parquet"), str(root / "figures"))
    print(summary_text(record["summary"][0]))
    print(f"table: {record['path']}\nfigure: {record['figure']}")


if __name__ == "__main__":
    main()
