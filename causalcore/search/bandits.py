"""Planted bandits over causal graphs: returns shaped like Hopper's, with a known answer for a search to find.

Measured, not guessed (``bench/hopper_graph_returns.py``, today's protocol: 1,000-step episodes,
the study's shared graph-conditional network trained on 2,000 sampled demonstrations, seeds 0
and 1, 300 uniformly drawn graphs one episode each and 25 named graphs ten episodes each):

- returns of random graphs: mean 472 and 378, std 502 and 272, from about 30 (the empty graph
  falls at once) to 1,300; the log of the return is closer to linear in the bits than the return
  (R^2 0.51 and 0.55 against 0.32 and 0.49): a cause multiplies the return;
- per-cause effects on the log return, averaged over the two seeds, ``HOPPER_LOG_EFFECTS``: two
  causes near 0.9 and 0.6, most 0.2-0.6, one about 0 (variable 3: a cause that does not matter);
- the three previous-action bits barely move random graphs (per-bit effects -76..+47 in return,
  under 0.1 in log) but cost the policy about half its return once the causes are in place (the
  true graph 1223 and 1403; with one nuisance added 601, 857 and 841, 1020, 696; with all three
  801 and 681): the harm grows with what the causes support and saturates at one nuisance.
  (Seed 0's network was helped by nuisance 12, 1223 -> 2273: the planted bandit takes the issue's
  premise that all three hurt.)
- within one graph, returns spread as falls do: the true graph's std 741 and 873 at medians below
  the mean (841 and 989), episodes that reach the horizon at about 3,300, low-return graphs tight.

:class:`FallingBandit` plants exactly that: the mean return is log-linear in the causes, a
nuisance multiplies it by exp(-harm * s(G)) with s(G) the share of the causes' log effect the
graph keeps, and an episode returns min(cap, mean * E), E ~ Gamma(shape, 1 / shape) (mean 1,
coefficient of variation 1 / sqrt(shape); shape 3 is the measured 0.6): most of the spread sits at
the good graphs, the cap is the horizon, the lows are falls. What it leaves out: near the top
of today's network some single causes, removed, *raise* the return (non-monotone), which no
model linear in the bits can represent; a search on that network answers with such a graph.

How far 50 episodes can go (``bench/bench_planted_bound.py``, 100 runs per budget): the log of an
episode's return is log mean(G) + log E, sd(log E) = sqrt(trigamma(3)) = 0.63 below the cap. No
design of n binary settings gives an unbiased estimate of a bit's effect on the log return a
standard error below 2 sd / sqrt(n) (a bit on in half the episodes, the others balanced against
it; gamma maximum likelihood: 2 / sqrt(3 n)), 0.178 (0.163) at 50 episodes: the smallest cause that ``acceptable``
requires, 0.15, is then under one standard error, a search that keeps a bit by the sign of its
estimate keeps it in at most 80% (82%) of runs, and all ten causes that matter with independent
estimates in 60% (65%) (:meth:`FallingBandit.sign_rule_bound`); 90% needs about 165 (140) episodes. An
oracle that knows which bits are nuisances and the family log R = b + <e, c> (1 - eta * any
nuisance), fitting it by least squares on the log return, answers acceptably in 43, 74, 87, 96 of
100 runs after 50, 100, 200, 300 balanced random graphs, 49, 80, 89, 96 with balanced causes and
one nuisance in a quarter of the episodes: 18 of 20 at 50 episodes is out of reach of any search
that answers by the sign of its estimates.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from scipy.special import polygamma
from scipy.stats import norm

from causalcore.search.graphs import all_graphs
from causalcore.search.parsimony import sparsest_within

# The measured log-return effects of Hopper's 11 state variables (mean of seeds 0 and 1, see above).
HOPPER_LOG_EFFECTS = (0.49, 0.59, 0.40, 0.02, 0.28, 0.63, 0.30, 0.89, 0.56, 0.18, 0.15)


@dataclass(frozen=True, kw_only=True)
class FallingBandit:
    """Episode returns over graphs [causes..., nuisances...] with falls for noise (module docstring).

    mean(G) = exp(log_base + <effects, G_causes> - harm * s(G) * [any nuisance in G]),
    s(G) = <effects, G_causes> / sum(effects); an episode returns min(cap, mean(G) * E),
    E ~ Gamma(shape, 1 / shape). ``matters`` is the smallest cause effect a search must keep.
    """

    effects: tuple[float, ...] = HOPPER_LOG_EFFECTS
    n_nuisances: int = 3
    log_base: float = 3.4  # the empty graph's return: e^3.4 ~ 30
    harm: float = 0.6  # a nuisance with every cause present: x e^-0.6 ~ 0.55
    shape: float = 3.0
    cap: float = 3300.0  # the return of an episode that reaches the horizon
    matters: float = 0.1
    _effects: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        e = np.asarray(self.effects, dtype=np.float64)
        if e.ndim != 1 or not len(e) or (e < 0).any():
            raise ValueError(f"FallingBandit.effects are the causes' non-negative log-return effects, got {self.effects!r}")
        if self.n_nuisances < 0 or self.shape <= 0 or self.cap <= 0 or self.harm < 0:
            raise ValueError("FallingBandit needs n_nuisances >= 0, shape > 0, cap > 0, harm >= 0")
        object.__setattr__(self, "_effects", e)

    @property
    def n_vars(self) -> int:
        return len(self._effects) + self.n_nuisances

    def mean_before_cap(self, graphs) -> np.ndarray:
        """mean(G) [K] of graphs [K, N] (or [N]) before the horizon caps an episode."""
        g = np.atleast_2d(np.asarray(graphs, dtype=np.float64))  # [K, N]
        n_c = len(self._effects)
        log_gait = g[:, :n_c] @ self._effects  # [K]
        copycat = g[:, n_c:].max(axis=1) if self.n_nuisances else np.zeros(len(g))  # [K]: any nuisance
        return np.exp(self.log_base + log_gait - self.harm * log_gait / self._effects.sum() * copycat)

    def expected_return(self, graphs, *, n_draws: int = 20_000, seed: int = 0) -> np.ndarray:
        """E[min(cap, mean(G) * E)] [K], by common draws of E (increasing in mean(G), under them too)."""
        e = np.random.default_rng(seed).gamma(self.shape, 1 / self.shape, n_draws)  # [S]
        return np.minimum(self.cap, self.mean_before_cap(graphs)[:, None] * e[None, :]).mean(axis=1)  # [K]

    def best_graph(self) -> np.ndarray:
        """The graph of largest expected return, over all 2^N graphs (the largest mean(G): the capped
        expectation increases with it)."""
        g = all_graphs(self.n_vars)
        return g[int(np.argmax(self.mean_before_cap(g)))].astype(np.int8)

    def acceptable(self, graph) -> bool:
        """The search's target: every nuisance dropped, every cause whose effect is at least ``matters`` kept."""
        g = np.asarray(graph)
        n_c = len(self._effects)
        return bool((g[n_c:] == 0).all() and (g[:n_c][self._effects >= self.matters] == 1).all())

    @property
    def log_noise_sd(self) -> float:
        """sd(log E) = sqrt(trigamma(shape)): the spread of an uncapped episode's log return around log mean(G)."""
        return float(np.sqrt(polygamma(1, self.shape)))

    def sign_rule_bound(self, n_episodes: int, *, gamma_likelihood: bool = False) -> tuple[float, float]:
        """(P(the smallest cause that matters is kept), P(every cause that matters is kept)) after ``n_episodes``
        for a search that keeps a bit iff its estimated effect on the log return is positive, under the best
        design: each estimate normal, unbiased, independent, with the least standard error n binary
        settings allow, 2 sd(log E) / sqrt(n) (``gamma_likelihood``: 2 / sqrt(shape n), the Fisher bound of
        the gamma noise); the cap only lowers the information. Nuisances come free here: it is a bound."""
        if n_episodes <= 0:
            raise ValueError(f"n_episodes must be positive, got {n_episodes}")
        sd = 1 / np.sqrt(self.shape) if gamma_likelihood else self.log_noise_sd
        se = 2 * sd / np.sqrt(n_episodes)
        kept = norm.cdf(self._effects[self._effects >= self.matters] / se)  # [causes that matter]
        return float(kept.min()), float(kept.prod())

    def episode_return(self, seed: int) -> Callable[[np.ndarray], float]:
        """``policy_execution_search``'s ``episode_return``: one episode per call, from ``seed``'s own stream."""
        rng = np.random.default_rng(seed)

        def episode(graph: np.ndarray) -> float:
            return float(min(self.cap, self.mean_before_cap(graph)[0] * rng.gamma(self.shape, 1 / self.shape)))

        return episode


@dataclass(frozen=True)
class MeasuredBandit:
    """A bandit over few candidate graphs whose episodes replay measured returns: each call draws, uniformly and
    with replacement, one of the returns its graph's policy measured (``returns``: bit string -> returns).

    ``bench/hopper_pe_refits.py --export`` measures them on Hopper: per seed of the study, the 8 subsets of the
    previous action, each acted on by a BC refitted on its columns, 20 evaluation episodes. The spread is Hopper's
    own: most refits repeat one gait to within tens, some fall in a few episodes and return a third.
    """

    returns: dict[str, tuple[float, ...]]

    def __post_init__(self) -> None:
        sizes = {len(bits) for bits in self.returns}
        if len(sizes) != 1 or not all(len(r) for r in self.returns.values()):
            raise ValueError("MeasuredBandit needs graphs of one size, each with at least one measured return")

    @property
    def n_vars(self) -> int:
        return len(next(iter(self.returns)))

    def means(self) -> dict[str, float]:
        return {bits: float(np.mean(r)) for bits, r in self.returns.items()}

    def target(self, margin: float) -> str:
        """The graph the one-standard-error rule names when every graph's mean is known exactly (no standard error):
        the sparsest within ``margin`` of the spread of the means below the best mean."""
        means = self.means()
        return sparsest_within(means, margin * (max(means.values()) - min(means.values())))

    def episode_return(self, seed: int) -> Callable[[np.ndarray], float]:
        """``policy_execution_search``'s ``episode_return``: one measured return per call, from ``seed``'s own stream."""
        rng = np.random.default_rng(seed)

        def episode(graph: np.ndarray) -> float:
            measured = self.returns["".join(str(int(b)) for b in graph)]
            return float(measured[rng.integers(len(measured))])

        return episode
