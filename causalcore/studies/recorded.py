"""The diagnosis of chapter 3 on a user's recorded demonstrations (``causalcore.data.recorded``).

The user names the environment the demonstrations come from and the
variables they suspect are effects of the expert's actions (a brake light, a
lagged action). ``confounded``: the imitator sees the whole observation, as
recorded; ``original``: the observation without the suspects. Both are cloned
from the same first ``n`` training rows, scored on the held-out rows, and
rolled out in the environment, each seeing its own part of the observation.
Every seed clones the same samples: seeds vary the initialization, the
minibatches and the evaluation episodes (common to both settings).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from causalcore.data.recorded import RecordedDemos
from causalcore.data.variables import Variables, columns
from causalcore.envs.environments import check_setting, make_env
from causalcore.envs.rollout import run_episodes
from causalcore.imitation.bc import BCConfig, train_bc
from causalcore.imitation.graph_conditional import GraphConditionalMLP, GraphPolicy
from causalcore.imitation.losses import dataset_loss
from causalcore.studies.diagnosis import ImitatorScore, eval_seed, imitator_score, n_action_outputs


@dataclass(frozen=True, kw_only=True)
class SuspectedVariables:
    """The variables of the observation and which of them the user suspects."""

    variables: Variables
    suspects: tuple[int, ...]

    def dims(self, setting: str) -> tuple[int, ...]:
        """The observation dimensions an imitator sees in a setting."""
        if check_setting(setting) == "confounded":
            return tuple(range(self.variables.n_dims))
        return self.variables.kept_dims(self.suspects)


class SelectedDims:
    """A batched policy acting on the chosen dimensions of the environment's observation."""

    def __init__(self, policy: Callable[[np.ndarray], np.ndarray], dims: tuple[int, ...]):
        self.policy, self.dims = policy, np.asarray(dims)

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        return self.policy(columns(obs, self.dims))


def recorded_env(env: str) -> Callable:
    """The environment the recording is replayed in: its own observation, nothing appended."""
    return lambda: make_env(env, "original")


def clone_and_score_recorded(
    env: str,
    setting: str,
    demos: RecordedDemos,
    suspected: SuspectedVariables,
    n_demos: int,
    *,
    bc: BCConfig,
    seed: int,
    n_eval_episodes: int,
) -> ImitatorScore:
    """One imitator in one setting: trained on the first ``n_demos`` training rows, its held-out loss and reward."""
    dims = list(suspected.dims(setting))
    train, test = demos.part(False, n_demos), demos.part(True)
    n_actions = n_action_outputs(demos, env)
    result = train_bc(columns(train.obs, dims), train.action, discrete=demos.discrete, n_actions=n_actions, config=bc, seed=seed,
                      episodes=train.episode)
    test_loss = dataset_loss(result.model, columns(test.obs, dims), test.action)
    returns = rollout_returns(env, result.model, dims, n_eval_episodes, eval_seed(seed))
    return imitator_score(result, test_loss, returns, bc)


def rollout_returns(env: str, model: GraphConditionalMLP, dims, n_episodes: int, seed: int, graph=None) -> np.ndarray:
    """Returns of the imitator driving the environment, seeing only ``dims`` of each observation."""
    return run_episodes(recorded_env(env), SelectedDims(GraphPolicy(model, graph), tuple(dims)), n_episodes, seed).returns
