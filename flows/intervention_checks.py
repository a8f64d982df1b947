"""The intervention study's inputs, checked once: the flow starts with them, ``ccil intervene`` calls them before
any flow starts (a bad input is a one-line error, nothing written)."""

from __future__ import annotations

from causalcore.data.collection import check_demonstrator
from causalcore.envs.environments import get_spec, state_dims
from causalcore.search.expert_query import ExpertQueryConfig
from causalcore.search.suspects import UNIFORM_PRIOR_ONLY
from causalcore.studies.defaults import default_demonstrator, env_suspects
from causalcore.studies.interventions import EXACT_MAX_VARS, PRIORS
from causalcore.studies.methods import LATENT_METHODS, MAX_REFIT_CANDIDATES, METHODS, REFIT_METHODS
from causalcore.studies.stored import READERS


def check_study(env: str, methods: list[str], prior: str, start: str = "standard", demonstrator: str | None = None,
                representation: str = "vae") -> str:
    """The study's inputs, checked once, here (the flow starts with it, ``ccil intervene`` calls it before
    any flow starts): known methods and prior, over Atari latents what can run there (over a reader of Pong's
    frames, ``representation``, the true graph's policy too); returns the demonstrator, the environment's default
    where none is given."""
    unknown = sorted(set(methods) - set(METHODS))
    if unknown:
        raise ValueError(f"unknown methods {unknown}; expected some of {', '.join(METHODS)}")
    if prior not in PRIORS:
        raise ValueError(f"unknown prior {prior!r}; expected one of {', '.join(PRIORS)}")
    spec = get_spec(env)
    if spec.state == "image":
        check_latent_study(spec.name, methods, prior, representation)
        if start != "standard":
            raise ValueError(f"{spec.name}: Atari games start with random no-ops only; use --start standard")
    return check_demonstrator(demonstrator or default_demonstrator(env), env)


def check_pool_size(env: str, n_demos: int, pool_size: int | None) -> None:
    """``pool_size``: the draw each seed's ``n_demos`` training samples are the first of (the diagnosis's datasets
    are the first samples of its largest draw), on Atari, where a draw's games depend on its length."""
    if pool_size is None:
        return
    spec = get_spec(env)
    if spec.state != "image":
        raise ValueError(f"--pool-size applies to Atari games (pong, enduro, upndown), not {spec.name}: their games are written as "
                         "they end, so a shorter draw holds other games")
    if pool_size < n_demos:
        raise ValueError(f"--pool-size {pool_size} must hold --n-demos {n_demos}")


# Atari's state variables: a VAE's latents, Pong's objects read off its frames, or its score and digit as regions of them
REPRESENTATIONS = ("vae", "objects", "regions")


def check_representation(env: str, representation: str) -> None:
    """What an Atari study's variables are made of: known, and a reader of Pong's frames on Pong."""
    if representation not in REPRESENTATIONS:
        raise ValueError(f"unknown representation {representation!r}; expected one of {', '.join(REPRESENTATIONS)}")
    spec = get_spec(env)
    if representation in READERS and spec.name != "pong":
        raise ValueError(f"the {representation} reader reads Pong's frames; {spec.name} has none (use representation 'vae')")


def check_suspects(env: str, suspects: str, prior: str, query_answer: str | None = None, methods=(),
                   representation: str = "vae") -> tuple[int, ...] | None:
    """``suspects`` read against the environment's confounded state (``env_suspects``), checked against the prior,
    expert query's answer rule and the ``methods`` that refit a BC per candidate."""
    indices = env_suspects(env, suspects, representation)
    if indices is not None and prior != "uniform":
        raise ValueError(UNIFORM_PRIOR_ONLY)
    check_query_answer(env, query_answer, indices, prior)
    check_refit_search(methods, indices)
    return indices


def check_refit_search(methods, suspects: tuple[int, ...] | None) -> None:
    """The methods that act with a BC refitted on each candidate (``needs_refits``) train one per candidate and seed:
    a search over named suspects, at most ``MAX_REFIT_CANDIDATES`` candidates (vector states: ``check_study``)."""
    refitting = [m for m in methods if m in REFIT_METHODS]
    if not refitting:
        return
    most = MAX_REFIT_CANDIDATES.bit_length() - 1  # suspects: 2^k candidates
    if suspects is None:
        raise ValueError(f"{refitting[0]} refits a BC on every candidate graph: name the suspects (--suspect previous-action or up to "
                         f"{most} indices, at most {MAX_REFIT_CANDIDATES} candidates), not every graph (--suspect all)")
    if 2 ** len(suspects) > MAX_REFIT_CANDIDATES:
        raise ValueError(f"{refitting[0]} refits a BC on every candidate graph, at most {MAX_REFIT_CANDIDATES}: {len(suspects)} suspects "
                         f"give {2 ** len(suspects)}; name at most {most}")


def refit_candidates_fit(env: str, suspects: str | None) -> bool:
    """Whether ``--suspect`` (None: the environment's) names few enough candidates for a refit on each (``check_refit_search``);
    False where the text does not read (``check_suspects`` then says why)."""
    try:
        indices = env_suspects(env, suspects)
    except ValueError:
        return False
    return indices is not None and 2 ** len(indices) <= MAX_REFIT_CANDIDATES


def check_query_answer(env: str, answer: str | None, suspects: tuple[int, ...] | None, prior: str = "uniform") -> None:
    """An answer rule other than the argmin scores every candidate (Algorithm 1) under the uniform prior (a
    learned q(G) makes the answer the MAP graph); a search over all graphs of more than ``EXACT_MAX_VARS``
    variables (Atari's latents) runs Algorithm 2, which answers with its mode."""
    if answer is None:
        return
    ExpertQueryConfig(answer=answer)  # an unknown rule: its one-line error
    if answer != "argmin" and prior != "uniform":
        raise ValueError(f"--query-answer {answer} is for the uniform prior; with --prior {prior} expert query answers with the MAP graph")
    n_vars = None if get_spec(env).state == "image" else state_dims(env, "confounded")[0]
    if answer != "argmin" and suspects is None and (n_vars is None or n_vars > EXACT_MAX_VARS):
        raise ValueError(f"{get_spec(env).name}: --query-answer {answer} scores every graph (Algorithm 1, up to {EXACT_MAX_VARS} "
                         "variables); over more, expert query runs Algorithm 2, which answers with its mode: use --query-answer argmin")


def check_latent_study(env: str, methods: list[str], prior: str, representation: str = "vae") -> None:
    """Atari runs over VAE latents: the methods that can, with the uniform prior; over a reader of Pong's frames
    (objects, regions) the expert's graph is known, so its policy (``true-graph``) runs too."""
    can = LATENT_METHODS + (("true-graph",) if representation in READERS else ())
    other = [m for m in methods if m not in can]
    if other:
        raise ValueError(f"{env}: {', '.join(other)} cannot run over Atari latents; choose from {', '.join(can)}")
    if prior != "uniform":
        raise ValueError(f"{env}: prior {prior!r} is not available over Atari latents; use the uniform prior")
