"""Task: Pong's object reader as the intervention study's representation (``causalcore.representation.objects``).

The reader learns nothing, so this task only writes it where a VAE's file
would be and returns a record that the encoding, probe and rows tasks read as
they read ``tasks.vae.fit_vae``'s: the path, the number of values, the frame view.
"""

from __future__ import annotations

from prefect import task

from causalcore.envs.atari import n_actions
from causalcore.envs.frame_views import view_name
from causalcore.representation.objects import OBJECTS, OBJECTS_KIND, VIEW, PongObjects
from causalcore.representation.vae_serialize import save_vae
from tasks.cache import cached

LABEL = OBJECTS_KIND  # the ``representation`` name in the probes and interventions tables


@task(name="object-reader", task_run_name="objects-{env}", **cached("model_path"))
def object_reader(env: str, model_path: str) -> dict:
    """Write the object reader of ``env`` (Pong only) to ``model_path``; its record, as ``fit_vae``'s."""
    if env != "pong":
        raise ValueError(f"the object reader reads Pong's frames; {env} has none (use the VAE: --representation vae)")
    reader = PongObjects(n_actions(env))
    save_vae(reader, model_path, meta={"env": env})
    return {"vae_path": model_path, "latent_dim": reader.latent_dim, "view": view_name(*VIEW), "representation": LABEL,
            "objects": list(OBJECTS), "groups": list(reader.groups)}
