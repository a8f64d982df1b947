"""Task: probe a VAE's latents against the emulator's RAM (``causalcore.representation.probes``); table and figure."""

from __future__ import annotations

from pathlib import Path

from prefect import task

from causalcore.data.atari_demos import load_ram
from causalcore.data.demonstrations import load_demos
from causalcore.data.tables import read_parquet, write_rows
from causalcore.envs.atari import n_actions
from causalcore.envs.atari_ram import object_coordinates
from causalcore.envs.frame_views import IMITATOR_VIEW, frames_label
from causalcore.plots.figures import save_figure
from causalcore.plots.probes import probe_figure
from causalcore.representation.probes import describe_vae, probe_rows, probe_summary
from causalcore.representation.vae import encode
from causalcore.representation.vae_serialize import load_vae
from causalcore.representation.vae_training import VAEConfig
from tasks.cache import cached
from tasks.vae import vae_view, view_states


@task(name="probe-vae", task_run_name="probe-{env}-{setting}-n{n_frames}", **cached("out_path"))
def probe_vae(
    env: str, setting: str, vae: dict, *, config: VAEConfig | None, frames_path: str, n_frames: int, out_path: str, figures_dir: str
) -> dict:
    """Probe the VAE's latent means of ``n_frames`` states (digit drawn if confounded) against the RAM recorded beside them.

    ``config``: the VAE's; None for a representation that is not fitted (``tasks.readers``: its record names it and its view).
    Writes the ``probes`` rows to ``out_path`` and the figure, drawn from that file, to ``figures_dir``.
    """
    frames = load_demos(frames_path, max_rows=n_frames)
    ram = load_ram(frames_path, max_rows=n_frames)
    prev = frames.prev_action[:, 0]
    draw = dict(prev_action=prev, n_actions=n_actions(env)) if setting == "confounded" else {}
    view = vae_view(vae) if config is None else (config.size, config.downsample)
    states = view_states(frames_path, view, n_frames, frames)  # [n, 2, S, S] as the VAE sees them
    latents = encode(load_vae(vae["vae_path"]), states, **draw)  # [n, D]
    # The imitator's own frames keep their old label ("32x32"); another view says its downsampling too.
    resolution = "x".join(map(str, states.shape[-2:])) if view == IMITATOR_VIEW else frames_label(view)
    rows = probe_rows(
        latents, object_coordinates(env, ram), prev, frames.episode, env=env,
        representation=vae["representation"] if config is None else describe_vae(config.to_dict()),
        resolution=resolution, setting=setting, seed=0 if config is None else config.seed,
    )  # fmt: skip
    write_rows("probes", rows, out_path)
    stored = read_parquet(out_path).to_pandas()  # figures from the table on disk, not from memory
    figure = save_figure(probe_figure(stored, title=env), Path(figures_dir) / f"probes_{env}_{setting}.png")
    return {"path": out_path, "figure": str(figure), "summary": probe_summary(stored).to_dict(orient="records")}
