"""What the intervention study's VAE holds on Pong: its latents probed against the emulator's RAM.

The flow's representation step on its own (the tasks called as plain functions,
no Prefect): ``n_frames`` expert states of the VAE's seed (RAM recorded beside
them), the VAE fitted on the confounded frames, and the probes
(``causalcore.representation.probes``) on held-out episodes of those frames;
beside it, as a reference row, the same probes on the raw confounded pixels
(2 x 32 x 32 values), and a non-linear read-out of the VAE's latents (the mean
of the 10 nearest train states, standardized latents) on the same split: is
what a linear probe misses absent, or only not linear? A rerun reuses the
demonstrations and the VAE already in ``--out``. ``ccil results probes --out
OUT`` then prints the two linear rows side by side.

Run: OMP_NUM_THREADS=1 nice -n 5 .venv/bin/python bench/probe_pong_vae.py --out /tmp/probe-pong [--frames 20000] [--steps 5000]
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np
import pandas as pd
import torch

from causalcore.data import seeds
from causalcore.data.atari_demos import load_ram
from causalcore.data.demonstrations import load_demos
from causalcore.data.experts import verify_expert
from causalcore.data.paths import experts_dir
from causalcore.data.tables import write_rows
from causalcore.envs.atari_ram import object_coordinates
from causalcore.envs.digits import draw_actions
from causalcore.representation.probes import (
    held_out_split,
    probe_rows,
    probe_summary,
    r2_score,
    summary_text,
)
from causalcore.representation.vae import encode
from causalcore.representation.vae_serialize import load_vae
from causalcore.representation.vae_training import VAEConfig
from tasks.demos import generate_demos
from tasks.probes import probe_vae
from tasks.vae import fit_vae


def knn_r2(z: np.ndarray, value: np.ndarray, train: np.ndarray, test: np.ndarray, k: int = 10) -> float:
    """Held-out R² of the mean of the ``k`` nearest train states (Euclidean, standardized ``z``)."""
    z = (z - z[train].mean(0)) / (z[train].std(0) + 1e-9)
    tr, te = np.flatnonzero(train), np.flatnonzero(test)
    pred = np.empty(len(te))
    for i in range(0, len(te), 500):
        dist = ((z[te[i : i + 500], None, :] - z[tr][None]) ** 2).sum(-1)  # [500, n_train]
        pred[i : i + 500] = value[tr][np.argpartition(dist, k, axis=1)[:, :k]].mean(axis=1)
    return r2_score(value[te], pred)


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
    config = VAEConfig(latent_dim=args.latent_dim, steps=args.steps)
    started = time.perf_counter()
    frames = str(root / "demos" / f"vae-n{args.frames}.parquet")
    if not Path(frames).exists():
        generate_demos.fn(env, "vae", args.frames, seeds.VAE_FRAMES, "standard", str(experts_dir()), sha, frames)
    print(f"{args.frames} expert states with RAM: {time.perf_counter() - started:.0f} s", flush=True)
    started = time.perf_counter()
    model = root / "models" / f"vae-z{args.latent_dim}-s{args.steps}.pt"
    if model.exists():
        vae = {"vae_path": str(model), "latent_dim": load_vae(model).latent_dim}
    else:
        vae = fit_vae.fn(env, "confounded", frames, args.frames, config=config, model_path=str(model))
        print(f"recon MSE {vae['recon_mse']:.5f} (mean image {vae['pixel_variance']:.5f})")
    print(f"VAE ({config.to_dict()}): {time.perf_counter() - started:.0f} s", flush=True)
    record = probe_vae.fn(env, "confounded", vae, config=config, frames_path=frames, n_frames=args.frames,
                          out_path=str(root / "probes" / env / model.with_suffix(".parquet").name), figures_dir=str(root / "figures"))  # fmt: skip
    print(summary_text(record["summary"][0]))
    print(f"table: {record['path']}\nfigure: {record['figure']}")
    # The reference: a linear read-out of the very pixels the VAE encodes (the digit drawn).
    demos = load_demos(frames)
    prev = demos.prev_action[:, 0].astype(np.int64)
    pixels = draw_actions(demos.obs, prev, 6).reshape(len(demos), -1).astype(np.float32) / 255  # [n, 2048]
    rows = probe_rows(pixels, object_coordinates(env, load_ram(frames)), prev, demos.episode, env=env,
                      representation="pixels(2 frames)", resolution="32x32", setting="confounded", seed=0)  # fmt: skip
    write_rows("probes", rows, root / "probes" / env / "pixels.parquet")
    print(summary_text(probe_summary(pd.DataFrame(rows)).to_dict(orient="records")[0]))
    latents = encode(load_vae(vae["vae_path"]), demos.obs, prev_action=prev, n_actions=6)  # [n, D]
    train, test = held_out_split(demos.episode)
    knn = {name: knn_r2(latents, v, train & on, test & on) for name, (v, on) in object_coordinates(env, load_ram(frames)).items()}
    print("VAE latents, 10-nearest-neighbour read-out, held-out R²: " + ", ".join(f"{k} {v:.2f}" for k, v in knn.items()))


if __name__ == "__main__":
    main()
