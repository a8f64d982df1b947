"""Task: BC over an Atari representation's variables, in one setting: the study's reference levels over them.

Over a representation the thesis's gap is the one between BC on its
variables in the original setting (no digit drawn: the representation's
ceiling) and in the confounded one (issue 18, item 3), not the CNN's on the
frames. Both are the one BC loop (``causalcore.imitation.bc.train_bc``, the
all-ones graph) on the encoded demonstrations of that setting, played in full
games through the same encoder (``causalcore.representation.latents.LatentAtari``).
"""

from __future__ import annotations

from pathlib import Path

from prefect import task

from causalcore.data import seeds
from causalcore.data.demonstrations import load_demos
from causalcore.data.tables import write_rows
from causalcore.envs.atari import n_actions
from causalcore.envs.environments import get_spec
from causalcore.imitation.bc import BCConfig, train_bc
from causalcore.imitation.losses import dataset_loss
from causalcore.imitation.serialize import save_policy
from causalcore.representation.latents import LatentAtari, latent_states
from causalcore.representation.vae_serialize import load_vae
from causalcore.studies.diagnosis import imitator_score
from tasks.bc import DIAGNOSIS_EXTRA, bc_budget_fields
from tasks.cache import cached
from tasks.vae import vae_view


@task(name="latent-bc", task_run_name="latent-bc-{env}-{setting}-n{n_demos}-seed{seed}", **cached("row_path"))
def latent_bc_reference(
    env: str, setting: str, n_demos: int, seed: int, train_path: str, test_path: str, vae: dict, *, bc: BCConfig, n_eval_episodes: int,
    max_steps: int, expert_reward: float, row_path: str, demonstrator: str = "greedy",
) -> dict:
    """BC (all-ones graph) on ``n_demos`` encoded demonstrations of ``setting`` (``tasks.vae.encode_demos`` with that setting),
    its loss on the encoded held-out ones, and its reward over ``n_eval_episodes`` full games; a row of the diagnosis
    schema (``imitator_view`` names the representation) and the policy beside it."""
    train, test = load_demos(train_path, max_rows=n_demos), load_demos(test_path)
    groups = None if "groups" not in vae else tuple(vae["groups"])
    result = train_bc(latent_states(train), train.action, discrete=True, n_actions=n_actions(env), config=bc, seed=seed,
                      groups=groups, episodes=train.episode)
    test_loss = dataset_loss(result.model, latent_states(test), test.action)
    game = LatentAtari(env, load_vae(vae["vae_path"]), setting=setting, max_steps=max_steps, view=vae_view(vae))
    returns = game.run(game.policy(result.model), n_eval_episodes, seeds.evaluation_seed(seed)).returns
    score = imitator_score(result, test_loss, returns, bc)
    row = dict(
        env=env, setting=setting, n_demos=n_demos, seed=seed, train_loss=score.train_loss, test_loss=score.test_loss, reward=score.reward,
        reward_std=score.reward_std, expert_reward=expert_reward, n_eval_episodes=n_eval_episodes, start="standard", demonstrator=demonstrator,
        protocol=get_spec(env).protocol, imitator_view=vae.get("representation", "vae latents"), **bc_budget_fields(score),
    )  # fmt: skip
    row_path = Path(row_path)
    row_path.parent.mkdir(parents=True, exist_ok=True)
    save_policy(score.model, row_path.with_suffix(".pt"))
    write_rows("diagnosis", [row], row_path, extra=DIAGNOSIS_EXTRA)
    return row
