"""Task: the region network every method of a study over Pong's regions starts from (``causalcore.imitation.region_cnn``).

It trains on the confounded demonstrations' max-pooled frames themselves, not on an encoding of them: the region
reader's values (``tasks.readers``) are those frames, flattened.
"""

from __future__ import annotations

from pathlib import Path

from prefect import task

from causalcore.data.atari_demos import in_view
from causalcore.data.demonstrations import load_demos
from causalcore.envs.atari import n_actions
from causalcore.imitation.bc import BCConfig
from causalcore.imitation.region_cnn import region_dataset_loss, train_region_bc
from causalcore.imitation.serialize import save_policy
from causalcore.representation.regions import (
    REGIONS,
    TRUE_GRAPH,
    VIEW,
    PongRegions,
    region_graphs,
)
from tasks.cache import cached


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
