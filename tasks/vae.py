"""Tasks of Atari's representation (thesis 4.4): the VAE per game and setting, its figures, latent demonstrations."""

from __future__ import annotations

from pathlib import Path

from prefect import task

from causalcore.data.atari_demos import load_view
from causalcore.data.demonstrations import load_demos, save_demos
from causalcore.envs.atari import n_actions
from causalcore.envs.frame_views import IMITATOR_VIEW, parse_view, view_name
from causalcore.plots.figures import save_figure
from causalcore.plots.vae import reconstruction_figure, traversal_figure
from causalcore.representation.latents import latent_action_information, latent_demos
from causalcore.representation.vae import (
    decode,
    draw_digit,
    encode,
    latent_traversal,
    pixel_variance,
    reconstruction_mse,
)
from causalcore.representation.vae_serialize import load_vae, save_vae
from causalcore.representation.vae_training import VAEConfig, train_vae
from tasks.cache import CACHED, cached

CHECK_FRAMES = 2000  # states the reconstruction error and the latents' information are measured on


def vae_view(vae: dict) -> tuple[int, str]:
    """The frame view a ``fit_vae`` record's VAE sees: (size, downsample); the imitator's 32x32 area frames unless it says."""
    return parse_view(vae["view"]) if "view" in vae else IMITATOR_VIEW


def view_states(path: str, view: tuple[int, str], n: int, frames=None):
    """The states of a demonstration file as a VAE with this view sees them: uint8 [n, 2, S, S] (the stored obs for the imitator's view)."""
    if view == IMITATOR_VIEW:
        return (frames if frames is not None else load_demos(path, max_rows=n)).obs[:n]
    return load_view(path, *view, max_rows=n)


def _draw(frames, setting: str, env: str) -> dict:
    """``prev_action``/``n_actions`` keywords of causalcore.representation.vae: the digit drawn in the confounded setting."""
    return dict(prev_action=frames.prev_action[:, 0], n_actions=n_actions(env)) if setting == "confounded" else {}


@task(name="fit-vae", task_run_name="vae-{env}-{setting}-n{n_frames}", **cached("model_path"))
def fit_vae(env: str, setting: str, frames_path: str, n_frames: int, *, config: VAEConfig, model_path: str) -> dict:
    """The VAE of one game and setting, on ``n_frames`` expert states (digit drawn if confounded)."""
    frames = load_demos(frames_path, max_rows=n_frames)
    states = view_states(frames_path, (config.size, config.downsample), n_frames, frames)  # [n, 2, S, S]
    result = train_vae(states, config, **_draw(frames, setting, env))
    save_vae(result.model, model_path, meta={"env": env, "setting": setting, "config": config.to_dict()})
    check = frames.head(min(CHECK_FRAMES, len(frames)))
    record = {
        "vae_path": model_path,
        "latent_dim": config.latent_dim,
        "final_loss": result.final_loss,
        "recon_mse": reconstruction_mse(result.model, states[: len(check)], **_draw(check, setting, env)),
        "pixel_variance": pixel_variance(states[: len(check)], **_draw(check, setting, env)),  # the mean image's MSE: beat it
    }
    view = view_name(config.size, config.downsample)
    return record if view is None else {**record, "view": view}  # the imitator's view is not named: records as before


@task(name="vae-figures", task_run_name="vae-figures-{env}-{setting}", **CACHED)
def vae_figures(env: str, setting: str, vae: dict, frames_path: str, n_frames: int, figures_dir: str) -> dict:
    """Reconstructions, latent traversals and, per latent, how well it predicts the previous action."""
    model = load_vae(vae["vae_path"])
    frames = load_demos(frames_path, max_rows=n_frames).head(min(CHECK_FRAMES, n_frames))
    states = view_states(frames_path, vae_view(vae), len(frames), frames)  # [n, 2, S, S]
    draw = _draw(frames, setting, env)
    latents = encode(model, states, **draw)  # [n, D]
    info = latent_action_information(latents, frames.prev_action[:, 0])
    picks = [int(i) for i in range(0, len(frames), max(1, len(frames) // 6))][:6]
    shown = states[picks]
    if draw:
        shown = draw_digit(shown, draw["prev_action"][picks], draw["n_actions"])
    folder = Path(figures_dir)
    recon = save_figure(reconstruction_figure(shown, decode(model, latents[picks]), title=f"{env} ({setting})"),
                        folder / f"vae_{env}_{setting}_reconstructions.png")
    grid, offsets = latent_traversal(model, states[picks[0]], prev_action=int(draw["prev_action"][picks[0]]) if draw else None,
                                     n_actions=draw.get("n_actions"))
    traversal = save_figure(traversal_figure(grid, offsets, information=info, title=f"{env} ({setting})"),
                            folder / f"vae_{env}_{setting}_traversal.png")
    best = info.loc[info.mi.idxmax()]
    return {
        "figures": [str(recon), str(traversal)],
        "digit_dim": int(best.dim),
        "digit_mi": float(best.mi),
        "digit_accuracy": float(best.accuracy),
        "chance": float(best.chance),
        "information": info.to_dict(orient="records"),
    }


@task(name="encode-demos", task_run_name="latents-{env}-{setting}-n{n_demos}-seed{seed}", **cached("out_path"))
def encode_demos(env: str, setting: str, n_demos: int, seed: int, train_path: str, vae: dict, out_path: str) -> str:
    """Frame demonstrations as latent ones (``causalcore.representation.latents.latent_demos``), written to ``out_path``."""
    frames = load_demos(train_path, max_rows=n_demos)
    demos = latent_demos(frames, load_vae(vae["vae_path"]), setting=setting, n_actions=n_actions(env),
                         states=view_states(train_path, vae_view(vae), n_demos, frames))
    Path(out_path).parent.mkdir(parents=True, exist_ok=True)
    save_demos(demos, out_path)
    return out_path
