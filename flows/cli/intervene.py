"""`ccil intervene`: the intervention study (policy execution, expert query, DAgger, dropout, the true graph's policy)."""

from __future__ import annotations

import argparse
import time

from causalcore.search.discovery import DiscoveryConfig
from causalcore.search.expert_query import QUERY_ANSWERS
from causalcore.studies.defaults import answer_rule, per_env_default
from causalcore.studies.methods import methods_help
from causalcore.studies.stored import READERS
from flows.cli.common import (
    DEMONSTRATOR,
    DEMOS,
    START,
    STUDY,
    STUDY_ENV,
    VARIABLES,
    UsageError,
    check_recorded_flags,
    positive_float,
    positive_int,
    results_root_of,
)
from flows.report import print_intervention_run, print_recorded_interventions

AUTO_VARIANT = f"auto: categorical up to {DiscoveryConfig.auto_categorical_max} variables, else latent"


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("intervene", parents=[*STUDY, START, DEMONSTRATOR, STUDY_ENV, DEMOS, VARIABLES],
                       help="targeted intervention on the confounded setting (thesis chapters 4-5), or on recorded demonstrations (--demos)")
    p.add_argument("--method", default="all", help=methods_help() + "; with --demos: policy-execution,dropout (default), "
                   "expert-query and dagger with --expert")
    p.add_argument("--expert", default=None, metavar="PATH",
                   help="with --demos: the expert as a stable-baselines3 model file (model.save), for expert query and DAgger")
    p.add_argument("--budget", type=positive_int, default=None, help="episodes (policy execution) or expert queries (the others); with --method gail alone: GAIL's environment steps")
    p.add_argument("--gail-steps", type=positive_int, default=None,
                   help=f"GAIL's budget of environment steps beside other methods (default: {per_env_default(lambda d: d.gail_steps)})")
    p.add_argument("--seeds", type=positive_int, default=5)
    p.add_argument("--n-demos", type=positive_int, default=None,
                   help=f"confounded demonstration samples (default: {per_env_default(lambda d: d.n_demos)})")
    p.add_argument("--pool-size", type=positive_int, default=None, metavar="N",
                   help="Atari: each seed's --n-demos samples are the first of an N-sample draw, as the diagnosis's datasets are "
                        "the first samples of its largest size's draw (ccil diagnose --sizes ...,N); default: a draw of --n-demos, "
                        "which holds other games (a game is written as it ends)")
    p.add_argument("--prior", choices=["uniform", "disc"], default="uniform",
                   help="graph prior of the searches: uniform (unif-intervention) or disc (q(G) learned by variational causal discovery, eq. 4.2)")
    p.add_argument("--likelihood-weight", type=positive_float, default=None,
                   help="with --prior disc: w, the weight of the demonstrations' log-likelihood in eq. 4.2 "
                        f"(1 is the equation as written; default: {per_env_default(lambda d: d.discovery.likelihood_weight)})")
    p.add_argument("--discovery-variant", choices=["categorical", "latent", "independent"], default=None,
                   help=f"with --prior disc: the family of q(G) (default: {per_env_default(lambda d: d.discovery.variant)}; {AUTO_VARIANT}; "
                        "independent Bernoullis show the collapse the thesis reports)")
    p.add_argument("--latent-dim", type=positive_int, default=None,
                   help="Atari: VAE latents that serve as the state variables (default 30; the thesis used 30 or 50)")
    p.add_argument("--vae", default=None, metavar="FIELD=VALUE,...",
                   help="Atari: the VAE's settings over the game's defaults (VAEConfig's numbers, words and switches), "
                        "e.g. size=64,downsample=max,decoder=broadcast: the VAE sees 64x64 max-pooled frames (docs/representation.md)")
    p.add_argument("--representation", choices=["vae", "objects", "regions"], default=None,
                   help="Atari: what the state variables are: vae (the VAE's latents, the thesis's 4.4; default) or, on Pong, "
                        "objects (the ball, both paddles, the score and the digit read off 32x32 max-pooled frames, one graph bit "
                        "each, with a known true graph) or, on Pong, regions (the score and the digit as regions of those frames, "
                        "masked under the CNN imitator: two variables, four graphs; docs/representation.md)")
    p.add_argument("--suspect", default=None, metavar="VARS",
                   help="the searches' hypotheses: all (every graph, the thesis's search), previous-action (the variables the "
                        "confounded setting adds), or 0-based variable indices, comma-separated: the graph-conditional policy trains "
                        "on, and the searches choose among, these variables' subsets, every other variable a cause "
                        f"(default: {per_env_default(lambda d: d.suspects)})")
    p.add_argument("--query-answer", choices=QUERY_ANSWERS, default=None,
                   help="expert query's answer after n labels: argmin (the graph of least loss, Algorithm 1), main-effects (each "
                        "variable kept where the graphs keeping it have the lower mean loss: the mode of a linear model of the loss, "
                        "fitted exactly; what finds Hopper's causes over all 14 bits, README), densest (the most variables within one "
                        f"standard error of the argmin) (default: {per_env_default(lambda d: answer_rule(d.budget))})")
    p.add_argument("--eval-episodes", type=positive_int, default=20)
    p.set_defaults(handler=run_intervene)


def parse_methods(text: str, image: bool = False, refits_fit: bool = False) -> list[str]:
    from causalcore.studies.methods import DEFAULT_METHODS, LATENT_METHODS, METHODS, REFIT_METHODS

    # "all" leaves out what the registry marks so (GAIL: CPU-minutes per seed and setting); on Atari it is what runs over VAE latents.
    # Where the hypotheses are few enough to refit a BC on each (``refits_fit``), "all" adds the methods acting with those refits.
    everything = LATENT_METHODS if image else DEFAULT_METHODS + (REFIT_METHODS if refits_fit else ())
    methods = list(everything) if text == "all" else [m.strip() for m in text.split(",") if m.strip()]
    unknown = [m for m in methods if m not in METHODS]
    if unknown or not methods:
        raise UsageError(f"unknown method {', '.join(unknown) or text!r}; expected {', '.join(METHODS)} or all (all but {', '.join(sorted(set(METHODS) - set(DEFAULT_METHODS)))})")
    return methods


def vae_settings(text: str) -> dict:
    """``--vae``: VAEConfig overrides, each checked by the config and by what the study's VAE can be."""
    from causalcore.representation.vae_training import VAEConfig, parse_vae_settings

    try:
        settings = parse_vae_settings(text)
        VAEConfig(**settings).check_study_frames()
    except ValueError as exc:
        raise UsageError(f"--vae: {exc}") from None
    return settings


def run_intervene(args) -> int:
    check_recorded_flags(args, ("variables", "expert"))
    if args.demos is not None:
        return run_recorded_intervene(args)
    from causalcore.data.experts import verify_expert
    from causalcore.data.paths import experts_dir
    from causalcore.envs.environments import get_spec
    from causalcore.studies.defaults import default_suspects, study_defaults
    from flows.api_server import prefect_api
    from flows.intervention import intervention_flow
    from flows.intervention_checks import (
        check_pool_size,
        check_study,
        check_suspects,
        refit_candidates_fit,
    )
    from flows.runners import check_task_runner, make_task_runner

    spec = get_spec(args.env)
    image = spec.state == "image"
    methods = parse_methods(args.method, image, not image and refit_candidates_fit(spec.name, args.suspect))
    gail_only = methods == ["gail"]
    if args.gail_steps is not None and "gail" not in methods:
        raise UsageError("--gail-steps needs gail among the methods (--method gail or a list naming it)")
    if gail_only and args.gail_steps is not None and args.budget is not None:
        raise UsageError("with --method gail alone, give the step budget once: --budget or --gail-steps")
    gail_steps = (args.budget or args.gail_steps) if gail_only else args.gail_steps
    budget = None if gail_only else args.budget
    if not image and (args.latent_dim is not None or args.vae is not None):
        flag = "--latent-dim" if args.latent_dim is not None else "--vae"
        raise UsageError(f"{flag} applies to Atari games (pong, enduro, upndown), not {spec.name}")
    if args.pool_size is not None:  # the flow's own check, with the study's default size where none is given
        check_pool_size(spec.name, args.n_demos or study_defaults(spec.name)["n_demos"], args.pool_size)
    if args.representation is not None and not image:
        raise UsageError(f"--representation applies to Atari games (pong, enduro, upndown), not {spec.name}")
    if args.representation in READERS:
        if spec.name != "pong":
            raise UsageError(f"--representation {args.representation} reads Pong's frames; {spec.name} has no reader (use --representation vae)")
        if args.latent_dim is not None or args.vae is not None:
            raise UsageError(f"--latent-dim and --vae set the VAE: they do not apply with --representation {args.representation}")
    vae = vae_settings(args.vae) if args.vae is not None else None
    if args.likelihood_weight is not None and args.prior != "disc":
        raise UsageError("--likelihood-weight weighs eq. 4.2's likelihood: it needs --prior disc")
    if args.discovery_variant is not None and args.prior != "disc":
        raise UsageError("--discovery-variant chooses the family of the learned q(G): it needs --prior disc")
    discovery = {k: v for k, v in (("likelihood_weight", args.likelihood_weight), ("variant", args.discovery_variant)) if v is not None}
    check_study(spec.name, methods, args.prior, args.start, args.demonstrator, args.representation or "vae")  # what the flow checks, before it starts
    check_suspects(spec.name, args.suspect or default_suspects(spec.name), args.prior, args.query_answer, methods, args.representation or "vae")
    check_task_runner(args.task_runner)
    verify_expert(spec.name, experts_dir(args.experts))
    root = results_root_of(args)
    started = time.perf_counter()
    with prefect_api():
        result = intervention_flow.with_options(task_runner=make_task_runner(args.task_runner))(
            env=spec.name, methods=methods, seeds=args.seeds, budget=budget, n_demos=args.n_demos, prior=args.prior,
            start=args.start, n_eval_episodes=args.eval_episodes, out=str(root), experts=str(experts_dir(args.experts)),
            gail_steps=gail_steps, demonstrator=args.demonstrator, suspects=args.suspect, query_answer=args.query_answer, **({"latent_dim": args.latent_dim} if image and args.latent_dim else {}),
            **({"discovery": discovery} if discovery else {}), **({"vae": vae} if vae else {}),
            **({"representation": args.representation} if args.representation else {}),
            **({"pool_size": args.pool_size} if args.pool_size else {}),
        )
    print_intervention_run(result, time.perf_counter() - started)
    return 0


def run_recorded_intervene(args) -> int:
    """``ccil intervene --env gym:ID --demos FILE``: the file, methods and expert checked before any flow starts."""
    from flows.api_server import prefect_api
    from flows.recorded import (
        RECORDED_METHODS,
        WITHOUT_EXPERT,
        check_recorded_study,
        recorded_intervention_flow,
    )
    from flows.runners import check_task_runner, make_task_runner

    others = {"--prior": args.prior != "uniform", "--gail-steps": args.gail_steps is not None, "--latent-dim": args.latent_dim is not None,
              "--vae": args.vae is not None, "--suspect": args.suspect is not None, "--query-answer": args.query_answer is not None,
              "--likelihood-weight": args.likelihood_weight is not None, "--discovery-variant": args.discovery_variant is not None}
    if any(others.values()):
        raise UsageError(f"{', '.join(k for k, v in others.items() if v)}: not available on recorded demonstrations (--demos)")
    if args.method == "all":
        methods = list(RECORDED_METHODS if args.expert else WITHOUT_EXPERT)
    else:
        methods = [m.strip() for m in args.method.split(",") if m.strip()]
    check_recorded_study(args.env, args.demos, args.variables, methods, args.expert, args.n_demos)
    check_task_runner(args.task_runner)
    out = str(results_root_of(args))
    started = time.perf_counter()
    with prefect_api():
        result = recorded_intervention_flow.with_options(task_runner=make_task_runner(args.task_runner))(
            env=args.env, demos=args.demos, variables=args.variables, methods=methods, seeds=args.seeds, budget=args.budget,
            n_demos=args.n_demos, n_eval_episodes=args.eval_episodes, expert=args.expert, out=out,
        )
    print_recorded_interventions(result, time.perf_counter() - started)
    return 0
