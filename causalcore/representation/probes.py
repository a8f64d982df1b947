"""Probes of a representation against ground truth: which object coordinates its latents hold, and where the digit sits.

Section 4.4 of the thesis takes the VAE's latents as the causal variables; a
search over them can only find the game's causes if the latents hold them.
The probes measure that against the emulator's RAM (``causalcore.envs.atari_ram``):

- object coordinates: a ridge regression (closed form) from all latent means
  to each coordinate, fitted on a train split, scored by R² on held-out
  states (only where the object is on screen);
- the previous action (the digit of the confounded setting): per latent, the
  held-out accuracy of a 1-D classifier (quantile bins, majority action per
  bin) against chance (the majority action's share of the held-out states),
  the share of the latents' total above-chance accuracy that the three best
  carry, and a multinomial logistic regression over all latents (L2, L-BFGS);
- the digit alone (``digit_swap``): the same states encoded under every digit,
  and per latent the part of its variance the digit explains. The accuracy
  probe also credits a latent that holds an object the expert's action
  depends on; a swap moves only the latents that hold the digit.

Held-out states are whole episodes (consecutive frames are near copies, so
alternate rows would leak); with a single episode, its last rows.

The table (``probes/``, one row per target, plus one per latent for the
previous action) names the representation (encoder and settings) and the
resolution of its input, so candidate representations compare side by side.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

PREV_ACTION = "prev_action"
ALL_LATENTS = -1  # the ``latent`` of a row probed from every latent at once
TOP_K = 3


@dataclass(frozen=True)
class RidgeFit:
    """``y ≈ ((x - x_mean) / x_scale) @ weights + intercept``; weights [D] or [D, K]."""

    x_mean: np.ndarray
    x_scale: np.ndarray
    weights: np.ndarray
    intercept: np.ndarray

    def predict(self, x: np.ndarray) -> np.ndarray:
        return ((np.asarray(x, np.float64) - self.x_mean) / self.x_scale) @ self.weights + self.intercept


def ridge_fit(x: np.ndarray, y: np.ndarray, alpha: float = 1e-3) -> RidgeFit:
    """Ridge regression in closed form on standardized inputs: (X'X + alpha n I) w = X'y.

    x: [n, D]; y: [n] or [n, K]. ``alpha`` is per sample, on unit-variance inputs, so it
    means the same for any n and scale; 0 is least squares (a constant latent gets weight 0).
    """
    x, y = np.asarray(x, np.float64), np.asarray(y, np.float64)
    if x.ndim != 2 or len(x) != len(y) or len(x) == 0:
        raise ValueError(f"expected x [n, D] and y [n] or [n, K] with n > 0, got {list(x.shape)} and {list(y.shape)}")
    if alpha < 0:
        raise ValueError(f"alpha must be non-negative, got {alpha}")
    x_mean, y_mean = x.mean(axis=0), y.mean(axis=0)
    scale = x.std(axis=0)
    scale = np.where(scale > 0, scale, 1.0)  # a constant column stays zero after centring
    xs = (x - x_mean) / scale  # [n, D]
    gram = xs.T @ xs + alpha * len(x) * np.eye(x.shape[1])  # [D, D]
    weights = np.linalg.lstsq(gram, xs.T @ (y - y_mean), rcond=None)[0]  # lstsq: a singular gram (alpha 0) still solves
    return RidgeFit(x_mean, scale, weights, y_mean)


def r2_score(y: np.ndarray, prediction: np.ndarray) -> float:
    """1 - SS_res / SS_tot about the mean of ``y`` itself (the held-out mean): 0 = no better than that mean.

    NaN where ``y`` is constant (nothing to explain).
    """
    y, prediction = np.asarray(y, np.float64), np.asarray(prediction, np.float64)
    total = float(((y - y.mean()) ** 2).sum())
    return 1.0 - float(((y - prediction) ** 2).sum()) / total if total > 0 else float("nan")


def held_out_split(episode: np.ndarray, test_fraction: float = 0.25) -> tuple[np.ndarray, np.ndarray]:
    """Boolean train and test masks [n]: the last whole episodes, at least ``test_fraction`` of the rows, are held out.

    With one episode, its last ``test_fraction`` of the rows. The train split keeps at least one episode.
    """
    episode = np.asarray(episode).reshape(-1)
    if not 0 < test_fraction < 1:
        raise ValueError(f"test_fraction must lie in (0, 1), got {test_fraction}")
    if len(episode) < 2:
        raise ValueError(f"a train and a test split need at least 2 states, got {len(episode)}")
    order = list(dict.fromkeys(episode.tolist()))  # episodes in order of first appearance
    if len(order) == 1:
        cut = min(len(episode) - 1, max(1, int(round(len(episode) * (1 - test_fraction)))))
        test = np.arange(len(episode)) >= cut
        return ~test, test
    held: list = []
    for e in reversed(order[1:]):  # the first episode always trains
        held.append(e)
        if np.isin(episode, held).mean() >= test_fraction:
            break
    test = np.isin(episode, held)
    return ~test, test


def coordinate_r2(
    latents: np.ndarray, value: np.ndarray, train: np.ndarray, test: np.ndarray, *, alpha: float = 1e-3
) -> float:
    """Held-out R² of a ridge probe from all latents to one coordinate (train and test: masks or indices)."""
    z, v = np.asarray(latents, np.float64), np.asarray(value, np.float64)
    fit = ridge_fit(z[train], v[train], alpha)
    return r2_score(v[test], fit.predict(z[test]))


def binned_classifier_accuracy(
    z_train: np.ndarray, a_train: np.ndarray, z_test: np.ndarray, a_test: np.ndarray, *, bins: int = 16
) -> float:
    """Held-out accuracy of predicting a discrete label from one variable: quantile bins of the train
    values, the train majority label per bin (an empty bin: the overall majority)."""
    a_train, a_test = np.asarray(a_train, np.int64), np.asarray(a_test, np.int64)
    edges = np.unique(np.quantile(z_train, np.linspace(0, 1, bins + 1)[1:-1]))
    counts = np.zeros((len(edges) + 1, max(a_train.max(), a_test.max()) + 1))
    np.add.at(counts, (np.digitize(z_train, edges), a_train), 1)
    majority = np.bincount(a_train).argmax()
    guess = np.where(counts.sum(axis=1) > 0, counts.argmax(axis=1), majority)  # [bins]
    return float((guess[np.digitize(z_test, edges)] == a_test).mean())


@dataclass(frozen=True)
class ActionSpread:
    """How the previous action spreads over the latents."""

    accuracy: np.ndarray  # [D] held-out accuracy of each latent alone
    chance: float  # the train majority action's share of the held-out states
    top_share: float  # share of sum_d max(accuracy_d - chance, 0) carried by the TOP_K best latents (NaN: none above chance)
    joint_accuracy: float  # a multinomial logistic regression over all latents


def action_spread(
    latents: np.ndarray, prev_action: np.ndarray, train: np.ndarray, test: np.ndarray, *, bins: int = 16, alpha: float = 1e-3
) -> ActionSpread:
    """Per-latent accuracy on the previous action, its concentration in the best ``TOP_K`` latents, and all latents' joint accuracy."""
    z = np.asarray(latents, np.float64)
    a = np.asarray(prev_action).reshape(-1).astype(np.int64)
    if z.ndim != 2 or len(z) != len(a):
        raise ValueError(f"expected latents [n, D] and previous actions [n], got {list(z.shape)} and {list(a.shape)}")
    majority = np.bincount(a[train]).argmax()
    chance = float((a[test] == majority).mean())
    accuracy = np.array(
        [binned_classifier_accuracy(z[train, d], a[train], z[test, d], a[test], bins=bins) for d in range(z.shape[1])]
    )
    excess = np.sort(np.clip(accuracy - chance, 0.0, None))[::-1]  # [D], best first
    top_share = float(excess[:TOP_K].sum() / excess.sum()) if excess.sum() > 0 else float("nan")
    joint = softmax_fit(z[train], a[train], n_classes=int(a.max()) + 1, l2=alpha)
    return ActionSpread(accuracy, chance, top_share, float((joint.predict(z[test]).argmax(axis=1) == a[test]).mean()))


def softmax_fit(x: np.ndarray, labels: np.ndarray, *, n_classes: int, l2: float = 1e-3, max_iter: int = 500) -> RidgeFit:
    """Multinomial logistic regression on standardized inputs, mean cross-entropy + l2 |W|^2 / 2 by L-BFGS.

    Returns the logits' affine map (``RidgeFit.predict`` gives logits [n, n_classes]).
    """
    from scipy.optimize import minimize

    x = np.asarray(x, np.float64)
    n, d = x.shape
    x_mean, scale = x.mean(axis=0), x.std(axis=0)
    scale = np.where(scale > 0, scale, 1.0)
    xs = np.c_[(x - x_mean) / scale, np.ones(n)]  # [n, D + 1], the bias last (not penalized)
    one_hot = np.eye(n_classes)[np.asarray(labels, np.int64)]  # [n, A]

    def loss_and_grad(flat: np.ndarray) -> tuple[float, np.ndarray]:
        w = flat.reshape(d + 1, n_classes)
        logits = xs @ w  # [n, A]
        logits -= logits.max(axis=1, keepdims=True)
        log_p = logits - np.log(np.exp(logits).sum(axis=1, keepdims=True))
        penalty = 0.5 * l2 * (w[:-1] ** 2).sum()
        grad = xs.T @ (np.exp(log_p) - one_hot) / n  # [D + 1, A]
        grad[:-1] += l2 * w[:-1]
        return float(-(one_hot * log_p).sum() / n + penalty), grad.reshape(-1)

    flat = minimize(loss_and_grad, np.zeros((d + 1) * n_classes), jac=True, method="L-BFGS-B", options=dict(maxiter=max_iter)).x
    w = flat.reshape(d + 1, n_classes)
    return RidgeFit(x_mean, scale, w[:-1], w[-1])


@dataclass(frozen=True)
class DigitSwap:
    """Which latents move when only the drawn digit changes (an intervention on the digit, the state held fixed)."""

    share: np.ndarray  # [D] the part of each latent's variance that the digit explains: mean_s Var_a z(s, a) / Var_{s,a} z
    top_share: float  # the TOP_K largest shares' part of their sum (1: the digit moves TOP_K latents or fewer)
    rest_max: float  # the largest share outside the TOP_K (0: the other latents ignore the digit)


def digit_swap(latents_by_digit: np.ndarray) -> DigitSwap:
    """From latents [A, n, D] of the same n states each drawn with digit a = 0..A-1.

    The accuracy probe cannot tell the digit from the game: the expert's previous
    action is predictable from the objects themselves (Pong's RAM coordinates
    predict it well above chance), so a latent that holds only the paddle still
    "knows" the action. Swapping the digit on a fixed state changes nothing but
    the digit, so the latents that move are the ones holding it.
    """
    z = np.asarray(latents_by_digit, np.float64)
    if z.ndim != 3 or z.shape[0] < 2:
        raise ValueError(f"expected latents [A >= 2, n, D] of n states under A digits, got {list(z.shape)}")
    within = z.var(axis=0).mean(axis=0)  # [D] the digit's variance, the state fixed
    total = z.reshape(-1, z.shape[2]).var(axis=0)  # [D]
    share = np.where(total > 0, within / np.where(total > 0, total, 1.0), 0.0)
    ranked = np.sort(share)[::-1]
    top = float(ranked[:TOP_K].sum() / ranked.sum()) if ranked.sum() > 0 else float("nan")
    return DigitSwap(share, top, float(ranked[TOP_K:].max()) if len(ranked) > TOP_K else 0.0)


DIGIT_SWAP = "digit_swap"
MIN_STATES = 10  # fewer train or held-out states with the object on screen: no R² (NaN)


def probe_rows(
    latents: np.ndarray,
    coordinates: dict[str, tuple[np.ndarray, np.ndarray]],
    prev_action: np.ndarray | None,
    episode: np.ndarray,
    *,
    env: str,
    representation: str,
    resolution: str,
    setting: str,
    seed: int,
    test_fraction: float = 0.25,
    alpha: float = 1e-3,
    bins: int = 16,
    latents_by_digit: np.ndarray | None = None,
) -> list[dict]:
    """The rows of the ``probes`` table for one representation's latents [n, D].

    ``coordinates``: name -> (value [n], on screen [n] bool), e.g.
    ``causalcore.envs.atari_ram.object_coordinates``; ``prev_action`` [n] (None: no action rows).
    One row per coordinate (metric "r2", latent -1), one for the previous action over all
    latents (metric "accuracy", latent -1, with ``top3_share``) and one per latent (latent d).
    ``latents_by_digit`` [A, m, D] (states re-encoded under every digit, :func:`digit_swap`): rows
    target "digit_swap", metric "variance_share", one per latent and one (latent -1) with
    ``top3_share`` and, in ``r2``, the largest share outside the top three.
    """
    z = np.asarray(latents, np.float64)
    if z.ndim != 2 or len(z) != len(episode):
        raise ValueError(f"expected latents [n, D] with one episode index each, got {list(z.shape)} and {len(episode)}")
    train, test = held_out_split(episode, test_fraction)
    base = dict(env=env, representation=representation, resolution=resolution, setting=setting, seed=int(seed))
    rows = []
    for name, (value, present) in coordinates.items():
        tr, te = train & present, test & present
        enough = tr.sum() >= MIN_STATES and te.sum() >= MIN_STATES
        r2 = coordinate_r2(z, value, tr, te, alpha=alpha) if enough else float("nan")
        rows.append(dict(base, target=name, metric="r2", latent=ALL_LATENTS, r2=r2, chance=0.0, top3_share=float("nan"),
                         n_train=int(tr.sum()), n_test=int(te.sum())))  # fmt: skip
    if prev_action is not None:
        spread = action_spread(z, prev_action, train, test, bins=bins, alpha=alpha)
        counts = dict(n_train=int(train.sum()), n_test=int(test.sum()))
        rows.append(dict(base, target=PREV_ACTION, metric="accuracy", latent=ALL_LATENTS, r2=spread.joint_accuracy,
                         chance=spread.chance, top3_share=spread.top_share, **counts))  # fmt: skip
        rows += [
            dict(base, target=PREV_ACTION, metric="accuracy", latent=d, r2=float(acc), chance=spread.chance,
                 top3_share=float("nan"), **counts)
            for d, acc in enumerate(spread.accuracy)
        ]  # fmt: skip
    if latents_by_digit is not None:
        swap = digit_swap(latents_by_digit)
        counts = dict(n_train=0, n_test=int(np.shape(latents_by_digit)[1]))
        rows.append(dict(base, target=DIGIT_SWAP, metric="variance_share", latent=ALL_LATENTS, r2=swap.rest_max, chance=0.0,
                         top3_share=swap.top_share, **counts))  # fmt: skip
        rows += [dict(base, target=DIGIT_SWAP, metric="variance_share", latent=d, r2=float(v), chance=0.0, top3_share=float("nan"),
                      **counts) for d, v in enumerate(swap.share)]  # fmt: skip
    return rows


def describe_vae(config: dict) -> str:
    """The ``representation`` name of a frame VAE: latents, beta and steps, then any other setting off its default."""
    from causalcore.representation.vae_training import VAEConfig

    cfg, default = VAEConfig(**config).to_dict(), VAEConfig().to_dict()
    shown = [f"latents={cfg['latent_dim']}", f"beta={cfg['beta']:g}", f"steps={cfg['steps']}"]
    shown += [f"{k}={v}".replace(" ", "") for k, v in cfg.items() if k not in ("latent_dim", "beta", "steps") and v != default.get(k)]
    return f"vae({','.join(shown)})"


def probe_summary(rows):
    """One line per probed representation (env, representation, resolution, setting, seed): each
    coordinate's R², and for the previous action the joint accuracy, chance, the top-3 share and the
    best and median single-latent accuracy. ``rows``: a DataFrame of the ``probes`` table."""
    import pandas as pd

    keys = ["env", "representation", "resolution", "setting", "seed"]
    out = []
    for key, part in rows.groupby(keys, sort=True):
        line = dict(zip(keys, key, strict=True))
        for r in part[part.metric == "r2"].itertuples():
            line[r.target] = r.r2
        swap = part[(part.target == DIGIT_SWAP) & (part.latent == ALL_LATENTS)]
        if len(swap):
            line.update(digit_swap_top3=float(swap.top3_share.iloc[0]), digit_swap_rest_max=float(swap.r2.iloc[0]))
        action = part[part.target == PREV_ACTION]
        joint, single = action[action.latent == ALL_LATENTS], action[action.latent != ALL_LATENTS]
        if len(joint):
            line.update(action_accuracy=float(joint.r2.iloc[0]), chance=float(joint.chance.iloc[0]),
                        top3_share=float(joint.top3_share.iloc[0]), best_latent_accuracy=float(single.r2.max()),
                        median_latent_accuracy=float(single.r2.median()), n_latents=len(single))  # fmt: skip
        out.append(line)
    return pd.DataFrame(out)


def summary_text(line: dict) -> str:
    """One ``probe_summary`` line in words: the coordinates' R² and where the previous action sits."""
    fixed = {"env", "representation", "resolution", "setting", "seed", "action_accuracy", "chance", "top3_share",
             "best_latent_accuracy", "median_latent_accuracy", "n_latents", "digit_swap_top3", "digit_swap_rest_max"}  # fmt: skip
    coords = ", ".join(f"{k} {v:.2f}" for k, v in line.items() if k not in fixed)
    text = f"{line['representation']} on {line['resolution']} ({line['setting']}): held-out R² {coords or 'none'}"
    if "action_accuracy" in line and line["action_accuracy"] == line["action_accuracy"]:
        text += (
            f"; previous action: all latents {line['action_accuracy']:.2f}, one latent best {line['best_latent_accuracy']:.2f} "
            f"median {line['median_latent_accuracy']:.2f} (chance {line['chance']:.2f}), "
            f"top-3 share of the above-chance accuracy {line['top3_share']:.2f} over {line['n_latents']} latents"
        )
    if "digit_swap_top3" in line and line["digit_swap_top3"] == line["digit_swap_top3"]:
        text += (f"; swapping the digit alone: top-3 latents carry {line['digit_swap_top3']:.2f} of the moved variance, "
                 f"the largest other share {line['digit_swap_rest_max']:.2f}")  # fmt: skip
    return text
