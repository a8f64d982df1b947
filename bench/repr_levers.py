"""Which levers make Pong's VAE latents hold the game's objects: a side-by-side screen (issue 18, item 2).

Two steps. ``collect`` plays the shipped Pong expert and keeps, per state, the
imitator's 32x32 frame (INTER_AREA from the expert's 84x84, as the library
stores it), the expert's own 84x84 frame, the emulator's RAM, the previous
action and the episode (one .npz). ``screen`` builds one view of those frames
(resolution, area or max-pool downsampling, an optional frame-difference
channel; the previous action drawn as in the confounded setting), fits one
VAE variant on it (deconvolution or spatial-broadcast decoder, CoordConv
encoder, beta, latents, steps) and probes its latent means against the RAM on
held-out episodes (``causalcore.representation.probes``), one line per run.

Run (one at a time, the machine is shared):
  OMP_NUM_THREADS=2 nice -n 5 .venv/bin/python bench/repr_levers.py collect --out /tmp/repr/pong-n20000.npz --n 20000
  OMP_NUM_THREADS=2 nice -n 5 .venv/bin/python bench/repr_levers.py screen --data /tmp/repr/pong-n20000.npz \
      --downsample max --decoder broadcast --bc 16 --beta 0.1 --steps 1200 --results /tmp/repr/screen.parquet
  OMP_NUM_THREADS=1 nice -n 5 .venv/bin/python bench/repr_levers.py ram-ceiling --data /tmp/repr/pong-n20000.npz
  OMP_NUM_THREADS=1 nice -n 5 .venv/bin/python bench/repr_levers.py pixel-ceiling --data /tmp/repr/pong-n20000.npz
  OMP_NUM_THREADS=1 nice -n 5 .venv/bin/python bench/repr_levers.py per-latent --data /tmp/repr/pong-n20000.npz --model vae.pt
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np
import pandas as pd
import torch


def collect(out: str, n: int, seed: int) -> None:
    from causalcore.data import seeds
    from causalcore.data.experts import load_expert
    from causalcore.data.paths import experts_dir
    from causalcore.envs.atari_rollout import _drive

    expert = load_expert("pong", experts_dir())
    big: dict[int, list[np.ndarray]] = {}
    traces = []
    written = 0
    launched = 0

    def act(obs):
        for b, e in enumerate(obs.episode):
            big.setdefault(int(e), []).append(
                obs.expert_frames[b, :, :, -1].copy()
            )  # the newest 84x84 frame
        return expert.act(obs.expert_frames)

    def next_episode(running):
        nonlocal launched
        if written + sum(max(s.length, 800) for s in running) >= n:
            return None
        launched += 1
        return launched - 1

    def finish(slot, trace):
        nonlocal written
        traces.append(trace)
        written += len(trace.action)
        return written >= n

    started = time.perf_counter()
    _drive(
        "pong", act, 8, seeds.demo_seed(seed), next_episode, finish, max_steps=27_000, record=True
    )
    traces.sort(key=lambda t: t.episode)
    keep = dict(
        small=np.concatenate([t.frames for t in traces]),  # [n, 32, 32]
        big=np.concatenate(
            [np.stack(big[t.episode][: len(t.action)]) for t in traces]
        ),  # [n, 84, 84]
        ram=np.concatenate([t.ram for t in traces]),
        prev_action=np.concatenate([t.prev_action for t in traces]),
        action=np.concatenate([t.action for t in traces]),
        episode=np.concatenate([np.full(len(t.action), t.episode) for t in traces]),
        step=np.concatenate([np.arange(len(t.action)) for t in traces]),
    )
    keep = {k: v[:n] for k, v in keep.items()}
    Path(out).parent.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(out, **keep)
    print(
        f"{len(keep['action'])} states, {len(traces)} games, {time.perf_counter() - started:.0f} s -> {out}"
    )


def screen(args) -> None:
    from causalcore.envs.atari_ram import object_coordinates
    from causalcore.envs.frame_views import frame_view, pair_states
    from causalcore.representation.probes import (
        held_out_split,
        probe_rows,
        probe_summary,
        summary_text,
    )
    from causalcore.representation.vae import encode
    from causalcore.representation.vae_training import VAEConfig, train_vae

    torch.set_num_threads(args.threads)
    data = np.load(args.data)
    n = min(args.n, len(data["action"]))
    cfg = VAEConfig(latent_dim=args.latents, beta=args.beta, steps=args.steps, batch_size=args.batch, seed=args.seed,
                    size=args.size, downsample=args.downsample, decoder=args.decoder, coord_conv=args.coord,
                    frame_diff=args.diff, broadcast_channels=args.bc, beta_warmup=args.warmup,
                    background=args.background, focus_columns=_columns(args.focus_columns),
                    focus_weight=args.focus_weight, contrast=args.contrast,
                    encoder=args.encoder, keypoints=args.keypoints, appearance_beta=args.appearance_beta,
                    keypoint_motion=args.keypoint_motion, heatmap_width=args.heatmap_width)  # fmt: skip
    states = pair_states(
        frame_view(data["big"][:n], cfg.size, cfg.downsample), data["step"][:n]
    )  # [n, 2, S, S], un-drawn
    prev = data["prev_action"][:n].astype(np.int64)
    resolution = f"{cfg.size}x{cfg.size} {cfg.downsample}"
    weights, lever = paddle_weights(data["ram"][:n], args.paddle_share, args.away_below)
    started = time.perf_counter()
    result = train_vae(states, cfg, prev_action=prev, n_actions=6, sample_weights=weights)
    fit_s = time.perf_counter() - started
    latents = encode(result.model, states, prev_action=prev, n_actions=6)
    # the digit swapped on held-out states (every 4th, the state fixed): which latents move
    sample = np.flatnonzero(held_out_split(data["episode"][:n])[1])[::4]
    by_digit = np.stack([encode(result.model, states[sample], prev_action=np.full(len(sample), a), n_actions=6) for a in range(6)])
    rows = probe_rows(latents, object_coordinates("pong", data["ram"][:n]), prev, data["episode"][:n], env="pong",
                      representation=args.name or cfg_name(cfg) + lever, resolution=resolution, setting="confounded", seed=args.seed,
                      latents_by_digit=by_digit)  # fmt: skip
    for r in rows:
        r.update(n_frames=n, fit_s=fit_s, final_loss=result.final_loss)
    table = pd.DataFrame(rows)
    if args.results:
        old = pd.read_parquet(args.results) if Path(args.results).exists() else None
        pd.concat([old, table] if old is not None else [table]).to_parquet(args.results)
    line = probe_summary(table).to_dict(orient="records")[0]
    print(f"[{fit_s:.0f} s, loss {result.final_loss:.1f}, n {n}] " + summary_text(line), flush=True)
    knn = knn_r2(latents, object_coordinates("pong", data["ram"][:n]), data["episode"][:n])
    print("k-NN (k=10) held-out R², whether the latents hold it at all: " + ", ".join(f"{k} {v:.2f}" for k, v in knn.items()), flush=True)
    if args.save:
        from causalcore.representation.vae_serialize import save_vae

        save_vae(result.model, args.save, meta={"config": cfg.to_dict()})


def knn_r2(latents: np.ndarray, coordinates: dict, episode: np.ndarray, k: int = 10) -> dict[str, float]:
    """Held-out R² of a k-nearest-neighbour regression on the standardized latents (the same split as the
    linear probes): a coordinate that k-NN reads but a line does not is in the latents, not linearly."""
    from causalcore.representation.probes import held_out_split, r2_score

    train, test = held_out_split(episode)
    z = (latents - latents[train].mean(0)) / (latents[train].std(0) + 1e-6)
    out = {}
    for name, (value, present) in coordinates.items():
        tr, te = np.flatnonzero(train & present), np.flatnonzero(test & present)
        guess = np.empty(len(te))
        for lo in range(0, len(te), 500):
            rows = te[lo : lo + 500]
            d = (z[tr] ** 2).sum(1)[None, :] - 2 * z[rows] @ z[tr].T  # [b, n_train], squared distances less |z_row|^2
            guess[lo : lo + len(rows)] = value[tr][np.argpartition(d, k, axis=1)[:, :k]].mean(1)
        out[name] = r2_score(value[te], guess)
    return out


def paddle_weights(ram: np.ndarray, share: float, below: float) -> tuple[np.ndarray | None, str]:
    """Sampling weights under which the states whose player paddle is away from the bottom (RAM y < ``below``)
    make up ``share`` of the minibatches; (None, "") when ``share`` is 0 (uniform draws)."""
    if not share:
        return None, ""
    from causalcore.envs.atari_ram import object_coordinates

    away = object_coordinates("pong", ram)["player_y"][0] < below
    if not 0 < share < 1 or not away.any() or away.all():
        raise SystemExit(f"--paddle-share must lie in (0, 1) and some, not all, states need player y < {below}")
    weights = np.where(away, share / away.sum(), (1 - share) / (~away).sum())
    print(f"{away.mean():.3f} of the states have player y < {below}; drawn as {share} of each batch", flush=True)
    return weights, f",paddle_share={share}@y<{below:g}"


def _columns(text: str) -> tuple[float, float] | None:
    return tuple(float(v) for v in text.split(",")) if text else None


def ram_ceiling(data_path: str) -> None:
    """The accuracy probe on the RAM's own coordinates (each at both frames of the state): what a perfect object representation scores."""
    from causalcore.envs.atari_ram import object_coordinates
    from causalcore.representation.probes import action_spread, held_out_split

    data = np.load(data_path)
    step, episode, prev = data["step"], data["episode"], data["prev_action"]
    before = np.where(step == 0, np.arange(len(step)), np.arange(len(step)) - 1)  # the state's older frame
    names, columns = [], []
    for name, (value, _) in object_coordinates("pong", data["ram"]).items():
        names += [name, f"{name}[t-1]"]
        columns += [value, value[before]]
    train, test = held_out_split(episode)
    spread = action_spread(np.stack(columns, axis=1), prev, train, test)
    print(f"RAM coordinates as latents: chance {spread.chance:.3f}, all {spread.joint_accuracy:.3f}, top-3 share {spread.top_share:.3f}")
    print(", ".join(f"{n} {a:.3f}" for n, a in zip(names, spread.accuracy, strict=True)))


def pixel_ceiling(data_path: str) -> None:
    """What a linear readout of the view itself gives for the player paddle: per row of the paddle's columns
    (fractions 0.84-0.92 of the width), the summed distance from the background grey, fitted to the RAM y."""
    from causalcore.envs.atari_ram import object_coordinates
    from causalcore.envs.frame_views import frame_view
    from causalcore.representation.probes import held_out_split, r2_score, ridge_fit

    data = np.load(data_path)
    player = object_coordinates("pong", data["ram"])["player_y"][0]
    train, test = held_out_split(data["episode"])
    for size, down in ((32, "area"), (32, "max"), (64, "max")):
        view = frame_view(data["big"], size, down).astype(np.float64)  # [n, S, S]
        band = np.abs(view[:, :, int(size * 0.84) : int(size * 0.92)] - 87).sum(axis=2)  # [n, S]: per row
        fit = ridge_fit(band[train], player[train])
        print(f"{size}x{size} {down}: player y from the paddle columns' {size} rows, held-out R² {r2_score(player[test], fit.predict(band[test])):.3f}")
    print("held-out player y quantiles 10/25/50/75/90%:", np.percentile(player[test], [10, 25, 50, 75, 90]).tolist(),
          f"at the limit 190: {(player[test] >= 190).mean():.2f}")


def per_latent(data_path: str, model_path: str) -> None:
    """A saved screen VAE (``screen --save``), latent by latent on a third of the held-out states: its standard
    deviation, its own linear R² for each object, and its digit-swap share; for the keypoint encoder, the points'
    learned noise sigma (and the heatmaps' widths)."""
    from causalcore.envs.atari_ram import object_coordinates
    from causalcore.envs.frame_views import frame_view, pair_states
    from causalcore.representation.probes import digit_swap, held_out_split, r2_score, ridge_fit
    from causalcore.representation.vae import encode
    from causalcore.representation.vae_serialize import load_vae

    model = load_vae(model_path)
    data = np.load(data_path)
    down = torch.load(model_path, weights_only=True)["meta"].get("config", {}).get("downsample", "area")
    states = pair_states(frame_view(data["big"], model.size, down), data["step"])
    prev = data["prev_action"].astype(np.int64)
    train, test = (np.flatnonzero(m)[::3] for m in held_out_split(data["episode"]))
    z_tr, z_te = (encode(model, states[i], prev_action=prev[i], n_actions=6) for i in (train, test))
    swap = digit_swap(np.stack([encode(model, states[test[::4]], prev_action=np.full(len(test[::4]), a), n_actions=6) for a in range(6)]))
    coords = object_coordinates("pong", data["ram"])
    print("latent   std " + " ".join(f"{k:>9}" for k in coords) + "  swap share")
    for d in range(model.latent_dim):
        r2 = []
        for value, present in coords.values():
            a, b = present[train], present[test]
            fit = ridge_fit(z_tr[a][:, [d]], value[train][a])
            r2.append(r2_score(value[test][b], fit.predict(z_te[b][:, [d]])))
        print(f"{d:6d} {z_te[:, d].std():5.3f} " + " ".join(f"{r:9.2f}" for r in r2) + f"  {swap.share[d]:.2f}")
    if getattr(model, "keypoints", 0):
        print("point noise sigma:", " ".join(f"{v:.3f}" for v in model.keypoint_logvar.detach().exp().sqrt().tolist()))
        if model.decoder_kind == "heatmap":
            print("heatmap widths (x, y):", " ".join(f"{x:.3f}/{y:.3f}" for x, y in model.heatmap.log_width.detach().exp().tolist()))


def cfg_name(cfg) -> str:
    from causalcore.representation.probes import describe_vae

    return describe_vae(cfg.to_dict())


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="cmd", required=True)
    c = sub.add_parser("collect")
    c.add_argument("--out", required=True)
    c.add_argument("--n", type=int, default=20_000)
    c.add_argument("--seed", type=int, default=10_001)
    s = sub.add_parser("screen")
    s.add_argument("--data", required=True)
    s.add_argument("--n", type=int, default=20_000)
    s.add_argument("--size", type=int, default=32)
    s.add_argument("--downsample", default="area", choices=["area", "max"])
    s.add_argument("--diff", action="store_true")
    s.add_argument("--decoder", default="deconv", choices=["deconv", "broadcast", "hybrid", "heatmap"])
    s.add_argument("--encoder", default="conv", choices=["conv", "keypoints"])
    s.add_argument("--keypoints", type=int, default=4, help="with --encoder keypoints: points per frame (4 latents each)")
    s.add_argument("--keypoint-motion", action="store_true", help="with --encoder keypoints: the points' network also reads |frame difference|")
    s.add_argument("--heatmap-width", type=float, default=0.1, help="with --decoder heatmap: the Gaussians' initial width ([-1, 1] scale)")
    s.add_argument("--appearance-beta", type=float, default=None, help="with --encoder keypoints: the appearance latents' KL weight")
    s.add_argument("--warmup", type=int, default=0, help="steps over which beta rises from 0")
    s.add_argument("--background", action="store_true", help="pixels as their distance from the background grey")
    s.add_argument("--contrast", type=float, default=1.0, help="with --background: the distance from the background grey times this, clipped at 1")
    s.add_argument("--coord", action="store_true")
    s.add_argument("--beta", type=float, default=1.0)
    s.add_argument("--latents", type=int, default=30)
    s.add_argument("--steps", type=int, default=1500)
    s.add_argument("--batch", type=int, default=64)
    s.add_argument("--seed", type=int, default=0)
    s.add_argument("--bc", type=int, default=32, help="the broadcast decoder's channels")
    s.add_argument("--threads", type=int, default=2)
    s.add_argument("--focus-columns", default="", help="lo,hi: fractions of the width whose pixels weigh --focus-weight")
    s.add_argument("--focus-weight", type=float, default=1.0)
    s.add_argument("--paddle-share", type=float, default=0.0, help="share of each batch drawn from states with player y < --away-below")
    s.add_argument("--away-below", type=float, default=180.0)
    s.add_argument("--name", default="")
    s.add_argument("--results", default="")
    s.add_argument("--save", default="")
    r = sub.add_parser("ram-ceiling")
    r.add_argument("--data", required=True)
    p = sub.add_parser("pixel-ceiling")
    p.add_argument("--data", required=True)
    q = sub.add_parser("per-latent")
    q.add_argument("--data", required=True)
    q.add_argument("--model", required=True, help="a VAE file written by screen --save")
    args = parser.parse_args()
    if args.cmd == "ram-ceiling":
        ram_ceiling(args.data)
    elif args.cmd == "pixel-ceiling":
        pixel_ceiling(args.data)
    elif args.cmd == "per-latent":
        per_latent(args.data, args.model)
    elif args.cmd == "collect":
        collect(args.out, args.n, args.seed)
    else:
        screen(args)


if __name__ == "__main__":
    main()
