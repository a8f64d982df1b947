"""The graph-conditional imitator f([X * G, G]) of eq. 4.1.

One network serves every causal graph G (a binary mask over the N state
variables): masked variables are set to zero after standardization, that is to
their demonstration mean, and the mask itself is an input so the network knows
which variables it may use. Plain behavioural cloning is the all-ones graph.
A variable may span several input dimensions (``groups``: a user's named
variables, one graph bit masking each of its dimensions); by default each
dimension is its own variable.

``conditioning="film"`` (default "concat", eq. 4.1 as is) lets the graph also modulate every hidden layer
(feature-wise linear modulation): h <- relu(W h + b) * (1 + gamma_l(G)) + beta_l(G), gamma and beta from a
small MLP of G whose output layer starts at zero (so an untrained modulation is the plain network), so that one
network may use a different function of the state per graph instead of one shared function that compromises
across graphs. ``conditioning="bilinear"`` instead adds to the first layer a term bilinear in the masked state
and the graph, sum_ij A_kij (x_i g_i) g_j for unit k, A starting at zero: the weight of each kept variable may
then depend on which other variables are kept (a variable must carry more when a correlated one is masked),
where the concatenated graph can only shift each unit's bias. ``conditioning="hyper"`` makes that dependence any
function of G: the first layer's weights on the masked state are W + dW(G), dW from a small MLP of G (``film_hidden``
wide) whose output layer starts at zero. ``conditioning="embedding"`` gives every one of the 2^N graphs (N at most
``MAX_EMBEDDED_VARS``) its own learned code of ``EMBEDDING_DIM`` numbers, drawn at random, whose projection is a
first-layer bias, so that each graph starts with its own pattern of active units and graphs one bit apart are no
nearer each other than any two.

Discrete actions: logits of a softmax policy, trained with cross-entropy.
Continuous actions: a deterministic action, trained with mean squared error.
"""

from __future__ import annotations

import numpy as np
import torch
from torch import nn

from causalcore.imitation.init import seeded_init_

CONDITIONINGS = ("concat", "film", "bilinear", "hyper", "embedding")
FILM_HIDDEN = 64  # the width of the graph's modulation MLP (conditioning="film" and "hyper")
MAX_EMBEDDED_VARS = 16  # conditioning="embedding": a table of 2^N rows
EMBEDDING_DIM = 16  # conditioning="embedding": a graph's code, N(0, 1) at first; its projection's bias about the pre-activations' size


class GraphConditionalMLP(nn.Module):
    """An MLP of ``n_layers`` linear layers on [X * G, G] (the thesis's 4-layer MLP); with ``conditioning="film"``
    each of its ``n_layers - 1`` hidden layers also scaled and shifted per unit by a function of G (``film``:
    G -> ``film_hidden`` -> 2 * hidden * (n_layers - 1), gammas then betas, layer by layer)."""

    def __init__(
        self,
        n_vars: int,
        n_outputs: int,
        *,
        discrete: bool,
        hidden: int = 64,
        n_layers: int = 4,
        obs_mean: np.ndarray | None = None,
        obs_std: np.ndarray | None = None,
        groups: tuple[int, ...] | list[int] | None = None,
        conditioning: str = "concat",
        film_hidden: int = FILM_HIDDEN,
    ):
        super().__init__()
        if n_layers < 2:
            raise ValueError(f"n_layers must be at least 2, got {n_layers}")
        if conditioning not in CONDITIONINGS:
            raise ValueError(f"conditioning must be one of {CONDITIONINGS}, got {conditioning!r}")
        self.conditioning, self.film_hidden = conditioning, film_hidden
        self.n_vars, self.n_outputs, self.discrete = n_vars, n_outputs, discrete
        # groups[d]: the variable (graph bit) that input dimension d belongs to.
        self.groups = tuple(range(n_vars)) if groups is None else tuple(int(g) for g in groups)
        if sorted(set(self.groups)) != list(range(n_vars)):
            raise ValueError(f"groups must name every one of the {n_vars} variables (0..{n_vars - 1}) and no other, got {list(self.groups)}")
        self.n_inputs = len(self.groups)
        self._grouped = self.groups != tuple(range(n_vars))
        self._dim_variable = torch.as_tensor(self.groups, dtype=torch.long)  # not a buffer: state dicts stay as they were
        sizes = [self.n_inputs + n_vars] + [hidden] * (n_layers - 1)
        layers: list[nn.Module] = []
        for fan_in, fan_out in zip(sizes[:-1], sizes[1:], strict=True):
            layers += [nn.Linear(fan_in, fan_out), nn.ReLU()]
        layers.append(nn.Linear(sizes[-1], n_outputs))
        self.net = nn.Sequential(*layers)
        self.hidden, self.n_hidden = hidden, n_layers - 1
        if conditioning == "film":
            self.film = nn.Sequential(nn.Linear(n_vars, film_hidden), nn.ReLU(), nn.Linear(film_hidden, 2 * hidden * self.n_hidden))
        if conditioning == "bilinear":  # A [H, D * N]: unit k's weight on kept dimension i when variable j is kept
            self.bilinear = nn.Linear(self.n_inputs * n_vars, hidden, bias=False)
        if conditioning == "embedding":  # one first-layer bias per graph, row sum_j g_j 2^j
            if n_vars > MAX_EMBEDDED_VARS:
                raise ValueError(f"conditioning='embedding' holds a row per graph, 2^N rows: at most {MAX_EMBEDDED_VARS} variables, got {n_vars}")
            self.graph_code = nn.Embedding(2**n_vars, EMBEDDING_DIM)
            self.graph_bias = nn.Linear(EMBEDDING_DIM, hidden, bias=False)
            self.register_buffer("_powers", 2 ** torch.arange(n_vars), persistent=False)
        if conditioning == "hyper":  # G -> dW [H, D], the first layer's weights on the masked state
            self.hyper = nn.Sequential(nn.Linear(n_vars, film_hidden), nn.ReLU(), nn.Linear(film_hidden, hidden * self.n_inputs))
        self.reset_conditioning_()
        mean = torch.zeros(self.n_inputs) if obs_mean is None else torch.as_tensor(obs_mean, dtype=torch.float32)
        std = torch.ones(self.n_inputs) if obs_std is None else torch.as_tensor(obs_std, dtype=torch.float32)
        self.register_buffer("obs_mean", mean)
        self.register_buffer("obs_std", std.clamp_min(1e-6))

    @torch.no_grad()
    def reset_conditioning_(self) -> None:
        """FiLM's output layer (gamma = beta = 0), the bilinear term or the hypernetwork's output layer (dW = 0) at zero:
        the plain network on [X * G, G] (after any init)."""
        if self.conditioning == "film":
            self.film[-1].weight.zero_()
            self.film[-1].bias.zero_()
        if self.conditioning == "bilinear":
            self.bilinear.weight.zero_()
        if self.conditioning == "hyper":
            self.hyper[-1].weight.zero_()
            self.hyper[-1].bias.zero_()

    def forward(self, x: torch.Tensor, graph: torch.Tensor) -> torch.Tensor:
        """x: [B, D] raw states; graph: [B, N] or [N] in {0, 1} -> [B, n_outputs] (D = N unless grouped)."""
        z = (x - self.obs_mean) / self.obs_std  # [B, D]
        graph = graph.to(z.dtype).expand(z.shape[0], self.n_vars)  # [B, N]
        mask = graph[:, self._dim_variable] if self._grouped else graph  # [B, D]
        inputs = torch.cat([z * mask, graph], dim=-1)  # [B, D + N]
        if self.conditioning == "concat":
            return self.net(inputs)
        if self.conditioning == "bilinear":
            pairs = ((z * mask).unsqueeze(2) * graph.unsqueeze(1)).flatten(1)  # [B, D * N]: x_i g_i g_j
            return self.net[1:](self.net[0](inputs) + self.bilinear(pairs))
        if self.conditioning == "embedding":
            rows = (graph.round().long() * self._powers).sum(-1)  # [B]: the graph's row
            return self.net[1:](self.net[0](inputs) + self.graph_bias(self.graph_code(rows)))
        if self.conditioning == "hyper":
            delta = self.hyper(graph).view(-1, self.hidden, self.n_inputs)  # [B, H, D]
            return self.net[1:](self.net[0](inputs) + torch.einsum("bhd,bd->bh", delta, z * mask))
        film = self.film(graph).view(-1, 2, self.n_hidden, self.hidden)  # [B, 2, L, H]: gammas, betas
        h = inputs
        for layer in range(self.n_hidden):  # net: (Linear, ReLU) * L, then the output Linear
            h = self.net[2 * layer + 1](self.net[2 * layer](h)) * (1.0 + film[:, 0, layer]) + film[:, 1, layer]  # [B, H]
        return self.net[-1](h)

    def forward_graphs(self, x: torch.Tensor, graphs: torch.Tensor) -> torch.Tensor:
        """Every graph on every state in one pass: x [B, D], graphs [K, N] -> [K, B, n_outputs]."""
        k, b = graphs.shape[0], x.shape[0]
        xs = x.unsqueeze(0).expand(k, b, -1).reshape(k * b, -1)  # [K*B, D]
        gs = graphs.unsqueeze(1).expand(k, b, -1).reshape(k * b, -1)  # [K*B, N]
        return self.forward(xs, gs).reshape(k, b, -1)

    def config(self) -> dict:
        hidden = self.net[0].out_features
        n_layers = sum(isinstance(m, nn.Linear) for m in self.net)
        config = dict(n_vars=self.n_vars, n_outputs=self.n_outputs, discrete=self.discrete, hidden=hidden, n_layers=n_layers)
        if self.conditioning in ("film", "hyper"):  # files of concat networks keep the config they had
            config |= dict(conditioning=self.conditioning, film_hidden=self.film_hidden)
        elif self.conditioning in ("bilinear", "embedding"):
            config |= dict(conditioning=self.conditioning)
        return {**config, "groups": list(self.groups)} if self._grouped else config


def imitator_for(
    x: torch.Tensor, n_outputs: int, *, discrete: bool, hidden: int, n_layers: int, generator: torch.Generator,
    groups: tuple[int, ...] | None = None, conditioning: str = "concat", embedding_scale: float = 1.0,
) -> GraphConditionalMLP:
    """A fresh f([X * G, G]) for states ``x`` [n, D]: inputs standardized by their statistics,
    weights drawn from ``generator`` (behavioural cloning and causal discovery share it);
    ``groups``: the variable of each dimension (default: one variable per dimension); ``conditioning``: "concat",
    "film", "bilinear" or "hyper" (their weights drawn from ``generator`` after the network's, then FiLM's and the
    hypernetwork's output layers and the bilinear term zeroed; "embedding": each graph's code drawn N(0, embedding_scale^2))."""
    model = GraphConditionalMLP(
        x.shape[1] if groups is None else len(set(groups)),
        n_outputs,
        discrete=discrete,
        hidden=hidden,
        n_layers=n_layers,
        obs_mean=x.mean(0).numpy(),
        obs_std=x.std(0).numpy() if len(x) > 1 else None,
        groups=groups,
        conditioning=conditioning,
    )
    seeded_init_(model, generator)
    model.reset_conditioning_()
    if conditioning == "embedding":  # each graph's initial code, drawn after the network's weights
        with torch.no_grad():
            model.graph_code.weight.copy_(torch.randn(model.graph_code.weight.shape, generator=generator) * embedding_scale)
    return model


class GraphPolicy:
    """The batched act function of one graph's policy: pi_G(obs) -> actions."""

    def __init__(self, model: GraphConditionalMLP, graph: np.ndarray | None = None):
        self.model = model
        ones = np.ones(model.n_vars, dtype=np.float32)
        self.graph = torch.as_tensor(ones if graph is None else np.asarray(graph, dtype=np.float32))

    @torch.no_grad()
    def __call__(self, obs: np.ndarray) -> np.ndarray:
        out = self.model(torch.as_tensor(np.asarray(obs, dtype=np.float32)), self.graph)
        if self.model.discrete:
            return out.argmax(dim=-1).numpy()
        return out.numpy()
