"""Task: a reader of Pong's frames as the intervention study's representation: its objects
(``causalcore.representation.objects``) or its score and digit as regions (``causalcore.representation.regions``).

A reader learns nothing, so this task only writes it where a VAE's file would be and returns a record that the
encoding, probe and rows tasks read as they read ``tasks.vae.fit_vae``'s: the path, the number of values, the
frame view, the variables' names and each value's variable.
"""

from __future__ import annotations

from prefect import task

from causalcore.envs.atari import n_actions
from causalcore.envs.frame_views import view_name
from causalcore.representation import objects, regions
from causalcore.representation.vae_serialize import save_vae
from tasks.cache import cached

# Each reader by its ``--representation`` name: its module (the class, its variables and view) and its class.
READERS = {"objects": (objects, objects.PongObjects, objects.OBJECTS), "regions": (regions, regions.PongRegions, regions.REGIONS)}


@task(name="pong-reader", task_run_name="{reader}-{env}", **cached("model_path"))
def pong_reader(env: str, reader: str, model_path: str) -> dict:
    """Write ``reader`` ("objects" or "regions") of ``env`` (Pong only) to ``model_path``; its record, as ``fit_vae``'s
    (``representation``: the reader's kind, the name the probes and interventions tables carry)."""
    if env != "pong":
        raise ValueError(f"the {reader} reader reads Pong's frames; {env} has none (use the VAE: --representation vae)")
    module, cls, names = READERS[reader]
    model = cls(n_actions(env))
    save_vae(model, model_path, meta={"env": env})
    return {"vae_path": model_path, "latent_dim": model.latent_dim, "view": view_name(*module.VIEW), "representation": model.kind,
            "objects": list(names), "groups": list(model.groups)}
