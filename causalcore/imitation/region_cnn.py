"""The graph-conditional CNN over regions of the frame: eq. 4.1's f([X * G, G]) where X is the frames.

Where a causal variable is an object that stays in one place (Pong's score band, the patch the previous action
is drawn on), it is a region of the frame: a graph masks it by setting its pixels to zero in both frames of the
state, and the graph is also an input, beside the convolutional features, so the network knows what it may use.
Pixels outside every region (the field, with the ball and the paddles) are always kept. The layers are
``AtariCNN``'s, which learns the game from the frames where an MLP over read-off numbers does not (issue 18:
BC over Pong's objects scored 5.0 at 50,000 samples, the CNN on the same max-pooled frames 17.8).

It is trained like the CNN imitator (``causalcore.imitation.bc.train_atari_bc``) on the confounded states, each
sample under a graph drawn uniformly from the candidates, so one network answers every candidate graph.

The searches of chapter 5 take a graph-conditional policy over state vectors (``n_vars``, ``n_inputs``, ``groups``,
``forward(x, graph)``, ``forward_graphs``). The network serves them on the frames flattened to [B, 2 * 32 * 32]
(``causalcore.representation.regions.PongRegions`` hands them over so, as a VAE hands over its latents), and
on the frames themselves alike.
"""

from __future__ import annotations

import numpy as np
import torch
from torch import nn

from causalcore.envs.atari import STATE_SHAPE, imitator_states
from causalcore.envs.atari_rollout import AtariObs
from causalcore.imitation.atari_cnn import conv_features
from causalcore.imitation.init import seeded_init_

SIZE = STATE_SHAPE[-1]


class RegionGraphCNN(nn.Module):
    """Logits over actions of [2, 32, 32] frames under a graph over ``regions`` (bool [K, 32, 32], one per variable).

    The convolutions are ``AtariCNN``'s; the graph [K] joins the flattened features before the hidden layer.
    """

    kind = "atari-region-cnn"

    def __init__(self, n_actions: int, regions: np.ndarray, *, channels: tuple[int, ...] = (16, 32, 32, 64), hidden: int = 256):
        super().__init__()
        regions = np.asarray(regions, dtype=bool)
        if regions.ndim != 3 or regions.shape[1:] != (SIZE, SIZE) or not len(regions):
            raise ValueError(f"regions are boolean masks [K, {SIZE}, {SIZE}], K >= 1, got shape {regions.shape}")
        if (regions.sum(axis=0) > 1).any():
            raise ValueError("regions must not overlap: a pixel belongs to one variable at most")
        if not regions.reshape(len(regions), -1).any(axis=1).all():
            raise ValueError("every region must hold at least one pixel")
        self.n_actions, self.n_vars, self.channels, self.hidden = n_actions, len(regions), tuple(channels), hidden
        self.discrete, self.n_outputs, self.n_inputs = True, n_actions, int(np.prod(STATE_SHAPE))
        self.groups = region_groups(regions)
        self.register_buffer("regions", torch.from_numpy(regions).float())  # [K, 32, 32]
        self.conv = nn.Sequential(*conv_features(channels))  # [B, 16 * c4]
        self.head = nn.Sequential(nn.Linear(16 * channels[-1] + self.n_vars, hidden), nn.ReLU(), nn.Linear(hidden, n_actions))

    def pixel_mask(self, graph: torch.Tensor) -> torch.Tensor:
        """graph [B, K] in {0, 1} -> [B, 1, 32, 32]: 0 on the pixels of a dropped variable's region, else 1."""
        dropped = torch.einsum("bk,khw->bhw", 1.0 - graph, self.regions)  # [B, 32, 32]: regions never overlap
        return (1.0 - dropped).unsqueeze(1)

    def forward(self, frames: torch.Tensor, graph: torch.Tensor) -> torch.Tensor:
        """frames [B, 2, 32, 32] or flattened [B, 2048], uint8 or floats in [0, 255]; graph [B, K] or [K] -> logits [B, A]."""
        x = frames.to(torch.float32).reshape(-1, *STATE_SHAPE) / 255.0
        graph = graph.to(x.dtype).expand(x.shape[0], self.n_vars)  # [B, K]
        features = self.conv(x * self.pixel_mask(graph))  # [B, 16 * c4]
        return self.head(torch.cat([features, graph], dim=1))

    def forward_graphs(self, x: torch.Tensor, graphs: torch.Tensor) -> torch.Tensor:
        """Every graph on every state: x [B, 2048] (or [B, 2, 32, 32]), graphs [K, N] -> [K, B, A]."""
        k, b = graphs.shape[0], x.shape[0]
        xs = x.reshape(b, -1).unsqueeze(0).expand(k, b, -1).reshape(k * b, -1)  # [K*B, 2048]
        gs = graphs.unsqueeze(1).expand(k, b, -1).reshape(k * b, -1)  # [K*B, N]
        return self.forward(xs, gs).reshape(k, b, -1)

    def config(self) -> dict:
        return dict(kind=self.kind, n_actions=self.n_actions, regions=self.regions.bool().tolist(), channels=list(self.channels),
                    hidden=self.hidden)

    @classmethod
    def from_config(cls, config: dict) -> RegionGraphCNN:
        return cls(config["n_actions"], np.asarray(config["regions"], dtype=bool), channels=tuple(config["channels"]), hidden=config["hidden"])


def region_groups(regions: np.ndarray) -> tuple[int, ...]:
    """Each number of a flattened state [2, 32, 32]: the variable whose region holds its pixel, -1 where none does
    (always kept). Both frames of a state share the masks."""
    regions = np.asarray(regions, dtype=bool)  # [K, 32, 32]
    owner = np.where(regions.any(axis=0), regions.argmax(axis=0), -1)  # [32, 32]
    return tuple(int(v) for v in np.tile(owner.reshape(-1), STATE_SHAPE[0]))


def seeded_region_cnn(n_actions: int, regions: np.ndarray, generator: torch.Generator) -> RegionGraphCNN:
    """A fresh network initialized from ``generator`` alone (not the global RNG)."""
    with torch.random.fork_rng(devices=[]):
        model = RegionGraphCNN(n_actions, regions)
    seeded_init_(model, generator)
    return model


class RegionGraphPolicy:
    """The batched, greedy act function of the network under one ``graph`` [K], on the confounded states: the digit
    drawn is the policy's own previous action. ``own_frames`` False: it reads ``AtariObs.view`` (the run carries it)."""

    def __init__(self, model: RegionGraphCNN, graph, own_frames: bool = False):
        self.model, self.own_frames = model.eval(), own_frames
        self.graph = torch.as_tensor(np.asarray(graph, dtype=np.float32))  # [K]
        if self.graph.shape != (model.n_vars,):
            raise ValueError(f"a graph over the network's {model.n_vars} regions, got shape {tuple(self.graph.shape)}")

    @torch.inference_mode()
    def __call__(self, obs: AtariObs) -> np.ndarray:
        frames = obs.frames if self.own_frames else obs.view  # [B, 2, 32, 32]
        x = imitator_states(torch.from_numpy(frames), torch.from_numpy(obs.prev_action), "confounded", self.model.n_actions)
        return self.model(x, self.graph).argmax(dim=-1).numpy()  # [B]


def train_region_bc(
    frames: np.ndarray, prev_action: np.ndarray, action: np.ndarray, *, n_actions: int, regions: np.ndarray, graphs: np.ndarray,
    config, seed: int,
) -> RegionGraphCNN:
    """Behavioural cloning of the network on confounded states (cross-entropy, Adam): ``frames`` uint8 [n, 2, 32, 32]
    (indexed, never copied as floats), each minibatch sample under one of ``graphs`` (float [G, K]) drawn uniformly.

    ``config`` (a ``BCConfig``): its steps (with ``epochs``: ``BCConfig.steps_for``), batch size, learning rate,
    weight decay and precision ("bfloat16": the forward pass autocast, as the CNN imitator's). Minibatches, graphs and the initialization come from ``torch.Generator(seed)``.
    """
    from causalcore.imitation.bc import fit_minibatches

    frames = torch.from_numpy(np.ascontiguousarray(frames))  # [n, 2, 32, 32] uint8
    prev = torch.as_tensor(prev_action, dtype=torch.long)  # [n]
    target = torch.as_tensor(action, dtype=torch.long)  # [n]
    graphs = torch.as_tensor(np.asarray(graphs, dtype=np.float32))  # [G, K]
    if graphs.ndim != 2 or graphs.shape[1] != len(regions) or not len(graphs):
        raise ValueError(f"graphs are [G, K] over the {len(regions)} regions, got shape {tuple(graphs.shape)}")
    generator = torch.Generator().manual_seed(seed)
    model = seeded_region_cnn(n_actions, regions, generator).to(memory_format=torch.channels_last)
    optimizer = torch.optim.Adam(model.parameters(), lr=config.learning_rate, weight_decay=config.weight_decay)
    n = len(frames)
    batch = min(config.batch_size, n)

    def loss(idx: torch.Tensor) -> torch.Tensor:
        graph = graphs[torch.randint(len(graphs), (len(idx),), generator=generator)]  # [B, K]
        x = imitator_states(frames[idx], prev[idx], "confounded", n_actions).contiguous(memory_format=torch.channels_last)
        with torch.autocast("cpu", dtype=torch.bfloat16, enabled=config.precision == "bfloat16"):
            logits = model(x, graph)  # [B, A]
        return nn.functional.cross_entropy(logits.float(), target[idx])

    model.train()
    fit_minibatches(optimizer, n, steps=config.steps_for(n), batch_size=batch, generator=generator, loss=loss)
    return model.to(memory_format=torch.contiguous_format).eval()


@torch.inference_mode()
def region_dataset_loss(model: RegionGraphCNN, frames: np.ndarray, prev_action: np.ndarray, action: np.ndarray, graph,
                        batch_rows: int = 1024) -> float:
    """Mean cross-entropy of the network under ``graph`` [K] over a data set of confounded states, in chunks."""
    graph = torch.as_tensor(np.asarray(graph, dtype=np.float32))
    total = 0.0
    for lo in range(0, len(frames), batch_rows):
        x = imitator_states(torch.from_numpy(np.ascontiguousarray(frames[lo : lo + batch_rows])),
                            torch.as_tensor(prev_action[lo : lo + batch_rows], dtype=torch.long), "confounded", model.n_actions)
        target = torch.as_tensor(action[lo : lo + batch_rows], dtype=torch.long)
        total += float(nn.functional.cross_entropy(model(x, graph), target, reduction="sum"))
    return total / len(frames)
