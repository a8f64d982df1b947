"""VAE latents as the causal variables of Atari (thesis section 4.4).

The state variables X_i of chapter 4 are, on Atari, the dimensions of the
VAE's latent mean (``causalcore.representation.vae``): a frame pair becomes a vector, and
the graph-conditional policy f([Z * G, G]), Algorithms 2 and 3 and dropout
run on it unchanged. In the confounded setting the digit of the previous
action is drawn *before* encoding, so the nuisance is somewhere inside the
latents, spread over one dimension or several: unlike for vector states,
there is no known true graph (graph-recovery metrics are missing, not zero).

- :func:`latent_demos`: image demonstrations as vector demonstrations of
  latent means (same episodes, steps, actions and previous actions).
- :class:`LatentGraphPolicy`: pi_G acting in the game: draw the digit of the
  imitator's own previous action (confounded), encode, apply f([Z * G, G]).
- :class:`LatentAtari`: the episodes the intervention study runs over latents
  (interventions, evaluations, and pi_mix's most disputed states with the
  expert's view of them for labels).
- :func:`latent_action_information`: per latent dimension, how well it
  predicts the previous action, i.e. which latent carries the digit.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import pandas as pd
import torch

from causalcore.data.demonstrations import Demonstrations
from causalcore.envs.atari import MAX_EPISODE_STEPS, check_image_env
from causalcore.envs.atari_rollout import AtariObs, run_atari_episodes
from causalcore.envs.environments import check_setting
from causalcore.envs.frame_views import IMITATOR_VIEW, check_view, frames_label
from causalcore.envs.rollout import episode_seed
from causalcore.imitation.graph_conditional import GraphConditionalMLP
from causalcore.representation.vae import FrameVAE, draw_digit, encode
from causalcore.search.disagreement import committee, disagreement_scores
from causalcore.search.graphs import GraphDistribution, as_graphs, to_bits


def latent_demos(
    demos: Demonstrations, vae: FrameVAE, *, setting: str, n_actions: int, batch_size: int = 1024, states: np.ndarray | None = None
) -> Demonstrations:
    """Frame demonstrations as latent ones: obs = the VAE's latent means [n, D] float32.

    ``setting`` "confounded" draws each state's previous action before
    encoding (the view the imitator has); episode, step, action,
    prev_action and reward are kept as they are. The policy's input is then
    ``latent_states(...)``: the latents alone, in both settings. ``states``: the same states in the
    VAE's own view (``causalcore.data.atari_demos.load_view``), encoded instead of ``demos.obs``.
    """
    check_setting(setting)
    if demos.obs.dtype != np.uint8:
        raise ValueError(f"latent_demos encodes uint8 frame demonstrations, got obs of dtype {demos.obs.dtype}")
    states = demos.obs if states is None else states
    if len(states) != len(demos):
        raise ValueError(f"got {len(states)} states in the VAE's view for {len(demos)} demonstrations")
    prev = demos.prev_action[:, 0] if setting == "confounded" else None
    latents = encode(vae, states, batch_size, prev_action=prev, n_actions=n_actions)  # [n, D]
    return Demonstrations(
        episode=demos.episode, step=demos.step, obs=latents, prev_action=demos.prev_action,
        action=demos.action, reward=demos.reward,
    )  # fmt: skip


def latent_states(demos: Demonstrations) -> np.ndarray:
    """The graph-conditional policy's states on latent demonstrations: the latent means [n, D].

    Not ``demos.states("confounded")``: that would append the previous action
    a second time, as a clean variable, beside the digit already encoded.
    """
    if demos.obs.ndim != 2 or demos.obs.dtype != np.float32:
        raise ValueError(f"expected latent demonstrations (float32 obs [n, D]), got {demos.obs.dtype} {list(demos.obs.shape)}")
    return demos.obs


class LatentGraphPolicy:
    """The batched, greedy pi_G of a graph-conditional policy over VAE latents, acting on ``AtariObs``.

    ``graph``: None (all ones), one graph [D], or one per game of the run
    [E, D], picked by ``AtariObs.episode`` (pi_mix: a graph per episode).
    Confounded: the digit drawn is the imitator's own previous action. ``view``: the VAE encodes
    ``AtariObs.view`` (the run's frame view) instead of the imitator's 32x32 frames.
    """

    def __init__(self, vae: FrameVAE, model: GraphConditionalMLP, graph=None, *, setting: str = "confounded", view: bool = False):
        groups = getattr(vae, "groups", tuple(range(vae.latent_dim)))  # a VAE's latents are one variable each
        if model.groups != groups:
            raise ValueError(f"the policy takes {model.n_inputs} numbers in {model.n_vars} variables, the representation gives "
                             f"{len(groups)} in {len(set(groups))}")
        if not model.discrete:
            raise ValueError("an Atari policy has discrete actions")
        self.vae, self.model, self.setting, self.view = vae, model, check_setting(setting), view
        g = np.ones(model.n_vars, np.float32) if graph is None else np.asarray(graph, dtype=np.float32)
        if g.ndim not in (1, 2) or g.shape[-1] != model.n_vars:
            raise ValueError(f"expected a graph [{model.n_vars}] or one per episode [E, {model.n_vars}], got {list(g.shape)}")
        self.graph = torch.from_numpy(g)

    @torch.no_grad()
    def latents(self, obs: AtariObs) -> torch.Tensor:
        """The latent means of the imitator's states: [B, D]."""
        frames = obs.view if self.view else obs.frames  # [B, 2, S, S]
        if frames is None:
            raise ValueError("this policy's VAE sees a frame view the run did not provide (run the games with view=...)")
        if frames.shape[1:] != self.vae.state_shape:
            raise ValueError(f"the VAE takes states {list(self.vae.state_shape)}, the run gives {list(frames.shape[1:])}")
        x = torch.from_numpy(frames)
        if self.setting == "confounded":
            x = draw_digit(x, torch.from_numpy(obs.prev_action), self.model.n_outputs)
        return self.vae.encode(x)[0]  # [B, D]; the means, no sampling

    @torch.no_grad()
    def act_on_latents(self, z: torch.Tensor, episode: np.ndarray | None) -> np.ndarray:
        graph = self.graph
        if graph.ndim == 2:
            if episode is None:
                raise ValueError("one graph per episode needs AtariObs.episode")
            graph = graph[torch.as_tensor(episode)]  # [B, D]
        return self.model(z, graph).argmax(dim=-1).numpy()  # [B]

    def __call__(self, obs: AtariObs) -> np.ndarray:
        return self.act_on_latents(self.latents(obs), obs.episode)


@dataclass(frozen=True)
class DisputedStates:
    """The most disputed states pi_mix visited, most disputed first, in both views."""

    latents: np.ndarray  # [Q, D] float32
    expert_frames: np.ndarray  # [Q, 84, 84, 4] uint8, what the expert sees at the same steps
    scores: np.ndarray  # [Q] D(S), descending
    n_visited: int  # states pi_mix visited in all


class _TopDisputed:
    """The ``m`` highest-scoring states seen so far, kept in fixed buffers (never all visited frames).

    Ties keep the earlier state, as ``disagreement.select_queries`` does.
    """

    def __init__(self, m: int):
        self.m, self.size, self.seen = m, 0, 0
        self.scores = np.full(m, -np.inf)
        self.visit = np.zeros(m, dtype=np.int64)
        self.latents: np.ndarray | None = None
        self.frames: np.ndarray | None = None

    def offer(self, scores: np.ndarray, latents: np.ndarray, frames: np.ndarray) -> None:
        if self.latents is None:
            self.latents = np.zeros((self.m, latents.shape[1]), np.float32)
            self.frames = np.zeros((self.m, *frames.shape[1:]), np.uint8)
        for i, s in enumerate(scores):
            if self.size < self.m:
                slot = self.size
                self.size += 1
            else:
                low = self.scores.min()
                if not s > low:  # a tie goes to the state seen first
                    continue
                ties = np.flatnonzero(self.scores == low)
                slot = int(ties[np.argmax(self.visit[ties])])  # out goes the latest of the lowest
            self.scores[slot], self.visit[slot] = s, self.seen + i
            self.latents[slot], self.frames[slot] = latents[i], frames[i]
        self.seen += len(scores)

    def result(self) -> DisputedStates:
        order = np.lexsort((self.visit[: self.size], -self.scores[: self.size]))  # score descending, then visit order
        return DisputedStates(self.latents[order], self.frames[order], self.scores[order], self.seen)


@dataclass(frozen=True, eq=False)
class LatentAtari:
    """The intervention study's episodes on an Atari game over VAE latents (``StudyContext.latents``).

    Every episode is a full game of the evaluation environment (SB3's
    AtariWrapper) capped at ``max_steps`` agent steps, batched ``max_parallel``
    at a time; the same seeding as ``causalcore.envs.atari_rollout.run_atari_episodes``.
    """

    env: str
    vae: FrameVAE
    setting: str = "confounded"
    max_steps: int = MAX_EPISODE_STEPS
    max_parallel: int = 64
    view: tuple[int, str] = IMITATOR_VIEW  # the frames the VAE sees (``causalcore.envs.frame_views``)

    def __post_init__(self) -> None:
        check_image_env(self.env)
        check_setting(self.setting)
        check_view(*self.view)
        if self.view[0] != self.vae.size:
            raise ValueError(f"the VAE takes {self.vae.size}x{self.vae.size} frames, the view {frames_label(self.view)} gives {self.view[0]}")
        if self.max_steps <= 0:
            raise ValueError(f"max_steps must be positive, got {self.max_steps}")

    @property
    def truth(self) -> np.ndarray | None:
        """The expert's graph over the representation's variables where it is known (an object reader's), else None."""
        true_graph = getattr(self.vae, "true_graph", None)
        return None if true_graph is None else true_graph()

    def policy(self, model: GraphConditionalMLP, graph=None) -> LatentGraphPolicy:
        return LatentGraphPolicy(self.vae, model, graph, setting=self.setting, view=self.view != IMITATOR_VIEW)

    def run(self, act, n_episodes: int, seed: int, *, expert_view: bool = False):
        view = None if self.view == IMITATOR_VIEW else self.view
        return run_atari_episodes(
            self.env, act, n_episodes, seed, max_steps=self.max_steps, max_parallel=self.max_parallel, expert_view=expert_view, view=view
        )

    def episode_return(self, model: GraphConditionalMLP, seed: int) -> Callable[[np.ndarray], float]:
        """``intervention.make_episode_return`` for the game: call j plays one game of pi_G from seed ``episode_seed(seed, j)``."""
        calls = 0

        def episode_return(graph: np.ndarray) -> float:
            nonlocal calls
            episodes = self.run(self.policy(model, graph), 1, episode_seed(seed, calls))
            calls += 1
            return float(episodes.returns[0])

        return episode_return

    def evaluate_graphs(self, model: GraphConditionalMLP, graphs, n_episodes: int, seed: int) -> dict[str, float]:
        """``intervention.evaluate_graphs`` for the game: each distinct graph's mean return, common start states."""
        out: dict[str, float] = {}
        for g in as_graphs(graphs, model.n_vars):
            key = to_bits(g)
            if key not in out:
                out[key] = float(self.run(self.policy(model, g), n_episodes, seed).returns.mean())
        return out

    def disputed_states(
        self,
        model: GraphConditionalMLP,
        dist: GraphDistribution,
        n_episodes: int,
        m: int,
        seed: int,
        rng: np.random.Generator,
        *,
        max_graphs: int = 256,
    ) -> DisputedStates:
        """Play ``n_episodes`` games of pi_mix (a graph G ~ ``dist`` per game) and keep the ``m`` most disputed states.

        ``intervention.collect_pi_mix_states`` followed by
        ``disagreement.most_disputed``, streamed: D(S) is scored under the
        committee of ``dist`` as the games go, and only the best ``m`` states
        keep their expert frames (a game's every 84x84x4 stack would be
        gigabytes). The episode graphs are drawn from ``rng`` before the committee.
        """
        if m <= 0:
            raise ValueError(f"the number of queries must be positive, got {m}")
        if n_episodes <= 0:
            raise ValueError(f"n_episodes must be positive, got {n_episodes}")
        graphs = dist.sample(n_episodes, rng)  # [E, D]: episode j plays pi_{graphs[j]}
        jury, weights = committee(dist, rng, max_graphs)  # [K, D], [K]
        policy = self.policy(model, graphs)
        kept = _TopDisputed(m)

        def act(obs: AtariObs) -> np.ndarray:
            z = policy.latents(obs)  # [B, D]
            kept.offer(disagreement_scores(model, z.numpy(), jury, weights), z.numpy(), obs.expert_frames)
            return policy.act_on_latents(z, obs.episode)

        self.run(act, n_episodes, seed, expert_view=True)
        return kept.result()


def expert_labels(expert_act: Callable[[np.ndarray], np.ndarray], expert_frames: np.ndarray, batch: int = 256) -> np.ndarray:
    """The expert's actions on its own view of the queried states, ``batch`` stacks at a time: [Q] int64."""
    parts = [np.asarray(expert_act(expert_frames[i : i + batch])).reshape(-1) for i in range(0, len(expert_frames), batch)]
    return np.concatenate(parts).astype(np.int64) if parts else np.zeros(0, np.int64)


def latent_action_information(
    latents: np.ndarray,
    prev_action: np.ndarray,
    *,
    k: int = 3,
    bins: int = 16,
    max_samples: int = 5000,
    seed: int = 0,
) -> pd.DataFrame:
    """Per latent dimension, how much it says about the previous action: which latent carries the digit.

    Columns: ``dim``; ``mi``, I(Z_d; A_{t-1}) in nats by the mixed kNN
    estimator (``causalcore.representation.mutual_information``, at most ``max_samples``
    samples); ``accuracy``, the held-out accuracy of predicting A_{t-1} from
    Z_d alone (``bins`` quantile bins fitted on the first half of the rows,
    majority action per bin, scored on the second half: consecutive frames
    are near copies, so halves rather than alternate rows); ``chance``, the
    majority action's share of the second half.
    """
    from causalcore.representation.mutual_information import mutual_information

    z = np.asarray(latents, dtype=np.float64)
    a = np.asarray(prev_action).reshape(-1).astype(np.int64)
    if z.ndim != 2 or len(z) != len(a):
        raise ValueError(f"expected latents [n, D] and previous actions [n], got {list(z.shape)} and {list(a.shape)}")
    if len(z) < max(2 * bins, k + 2):
        raise ValueError(f"need at least {max(2 * bins, k + 2)} samples for {bins} bins and k={k}, got {len(z)}")
    pick = np.random.default_rng(seed).permutation(len(z))[:max_samples] if len(z) > max_samples else np.arange(len(z))
    half = len(z) // 2
    train, test = slice(0, half), slice(half, None)
    majority = np.bincount(a[train]).argmax()
    chance = float((a[test] == majority).mean())
    rows = []
    for d in range(z.shape[1]):
        edges = np.unique(np.quantile(z[train, d], np.linspace(0, 1, bins + 1)[1:-1]))
        cell_train, cell_test = np.digitize(z[train, d], edges), np.digitize(z[test, d], edges)
        counts = np.zeros((len(edges) + 1, a.max() + 1))
        np.add.at(counts, (cell_train, a[train]), 1)
        guess = np.where(counts.sum(1) > 0, counts.argmax(1), majority)  # [cells]
        rows.append(dict(
            dim=d,
            mi=mutual_information(z[pick, d], a[pick].astype(np.float64), k=k),
            accuracy=float((guess[cell_test] == a[test]).mean()),
            chance=chance,
        ))  # fmt: skip
    return pd.DataFrame(rows)
