"""Tasks: Pong's score and digit as regions of the frame, the intervention study's representation
(``causalcore.representation.regions``), and the region network every method starts from.

The reader learns nothing: ``region_reader`` writes it where a VAE's file would be and returns a record that the
rows task reads as it reads ``tasks.vae.fit_vae``'s (the path, the number of values, the frame view). The network
(``causalcore.imitation.region_cnn``) trains on the confounded demonstrations' max-pooled frames themselves, not on
an encoding of them: the reader's values are those frames, flattened.
"""

from __future__ import annotations

from pathlib import Path

from prefect import task

from causalcore.data.atari_demos import in_view
from causalcore.data.demonstrations import load_demos
from causalcore.envs.atari import n_actions
from causalcore.envs.frame_views import view_name
from causalcore.imitation.bc import BCConfig
from causalcore.imitation.region_cnn import region_dataset_loss, train_region_bc
from causalcore.imitation.serialize import save_policy
from causalcore.representation.regions import (
    REGIONS,
    REGIONS_KIND,
    TRUE_GRAPH,
    VIEW,
    PongRegions,
    region_graphs,
)
from causalcore.representation.vae_serialize import save_vae
from tasks.cache import cached

LABEL = REGIONS_KIND  # the ``representation`` name in the interventions table


@task(name="region-reader", task_run_name="regions-{env}", **cached("model_path"))
def region_reader(env: str, model_path: str) -> dict:
    """Write the region reader of ``env`` (Pong only) to ``model_path``; its record, as ``fit_vae``'s."""
    if env != "pong":
        raise ValueError(f"the regions are Pong's score and digit; {env} has none (use the VAE: --representation vae)")
    reader = PongRegions(n_actions(env))
    save_vae(reader, model_path, meta={"env": env})
    return {"vae_path": model_path, "latent_dim": reader.latent_dim, "view": view_name(*VIEW), "representation": LABEL,
            "objects": list(REGIONS), "groups": list(reader.groups)}


@task(name="train-region-policy", task_run_name="region-policy-{env}-n{n_demos}-seed{seed}", **cached("model_path"))
def train_region_policy(env: str, n_demos: int, seed: int, train_path: str, test_path: str, *, bc: BCConfig, model_path: str) -> dict:
    """The region network on the first ``n_demos`` confounded demonstrations of ``train_path`` (their 32x32 max-pooled
    view), each sample under one of the four graphs over (score, digit) drawn uniformly; its held-out loss with the
    true graph and with all ones (``test_path``: the held-out set, the same view stored beside)."""
    train = in_view(load_demos(train_path, max_rows=n_demos), train_path, VIEW)
    test = in_view(load_demos(test_path), test_path, VIEW)
    model = train_region_bc(train.obs, train.prev_action[:, 0], train.action, n_actions=n_actions(env), regions=PongRegions(n_actions(env)).regions,
                            graphs=region_graphs(), config=bc, seed=seed)
    Path(model_path).parent.mkdir(parents=True, exist_ok=True)
    save_policy(model, model_path)
    held_out = {f"test_loss_{''.join(str(int(b)) for b in graph)}": region_dataset_loss(model, test.obs, test.prev_action[:, 0], test.action, graph)
                for graph in (TRUE_GRAPH, [1.0] * len(REGIONS))}
    return {"model_path": model_path, **held_out}
