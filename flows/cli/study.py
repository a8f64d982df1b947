"""``ccil demo`` and ``ccil diagnose``: the diagnosis sweep (Fig 3.3), alone or with the intervention study."""

from __future__ import annotations

import argparse
import time

from causalcore.imitation.bc import EVAL_EVERY, PATIENCE
from causalcore.studies.defaults import per_env_default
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
    positive_int_list,
    results_root_of,
)
from flows.report import print_demo, print_diagnosis_run, print_recorded_diagnosis


def register(sub: argparse._SubParsersAction) -> None:
    demo = sub.add_parser("demo", parents=STUDY, help="MountainCar: the diagnosis and the intervention study, on the embedded default (what `make demo` runs)")
    demo.set_defaults(handler=run_demo)

    diag = sub.add_parser("diagnose", parents=[*STUDY, START, DEMONSTRATOR, STUDY_ENV, DEMOS, VARIABLES],
                          help="the diagnosis sweep (Fig 3.3) for one environment, or for recorded demonstrations (--demos)")
    diag.add_argument("--suspect", default=None, metavar="VARS",
                      help="with --demos: the variables suspected to be effects of the expert's actions (names or indices, comma-separated); "
                           "original = every variable but these, confounded = all")
    diag.add_argument("--sizes", type=positive_int_list, default=None,
                      help=f"comma-separated dataset sizes (samples; default: {per_env_default(lambda d: d.diagnosis_sizes)})")
    diag.add_argument("--seeds", type=int, default=None, help=f"number of seeds (default: {per_env_default(lambda d: d.diagnosis_seeds)})")
    diag.add_argument("--eval-episodes", type=positive_int, default=50, help="evaluation episodes per imitator")
    diag.add_argument("--bc-steps", type=positive_int, default=None,
                      help="gradient steps of behavioural cloning (with epochs set: the fewest steps; "
                           f"default: {per_env_default(lambda d: d.bc.steps)})")
    diag.add_argument("--bc-epochs", type=positive_float, default=None,
                      help="passes of behavioural cloning over the training samples, so that its budget grows with the data "
                           f"(default: {per_env_default(lambda d: d.bc.epochs or 'none, a fixed number of steps')})")
    diag.add_argument("--bc-validation", type=validation_share, default=None, metavar="SHARE",
                      help="early stopping: hold out this share of the training samples (whole episodes) and stop when their loss "
                           "stops improving, keeping the best weights; the budget above is then the most; 0 turns it off "
                           f"(default: {per_env_default(lambda d: d.bc.validation or 'off')})")
    diag.add_argument("--bc-eval-every", type=positive_int, default=None, metavar="STEPS",
                      help=f"with --bc-validation: steps between validation losses (default: {per_env_default(lambda d: d.bc.eval_every)})")
    diag.add_argument("--bc-patience", type=positive_int, default=None, metavar="N",
                      help=f"with --bc-validation: validation losses without a new best before stopping (default: {per_env_default(lambda d: d.bc.patience)})")
    diag.add_argument("--imitator-view", default=None, metavar="VIEW",
                      help="Atari: the frames the imitators learn from and play on, 32max (the expert's 84x84 frames max-pooled to 32x32, "
                           "which keeps small sprites such as Pong's ball bright) or 32area (default: the imitator's own, area-averaged)")
    diag.add_argument("--reuse-rows", action="store_true",
                      help="read back each cell whose row is already under --out, written by this code with this config, instead of "
                           "computing it again: a sweep resumes on a new machine from the rows `ccil results restore` put back "
                           "(their imitators are not archived, so the reliance study covers only the cells computed here)")
    diag.set_defaults(handler=run_diagnose)


def validation_share(text: str) -> float:
    """``--bc-validation``: a share in [0, 0.5], 0 for no early stopping."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a share in [0, 0.5], got {text!r}") from None
    if not 0 <= value <= 0.5:
        raise argparse.ArgumentTypeError(f"must be a share in [0, 0.5] (0: no early stopping), got {text}")
    return value


def bc_overrides(args) -> dict:
    """The BC fields the flags set: ``--bc-steps``, ``--bc-epochs``, early stopping's ``--bc-validation`` (0: off),
    ``--bc-eval-every``, ``--bc-patience``."""
    out = {k: v for k, v in (("steps", args.bc_steps), ("epochs", args.bc_epochs), ("eval_every", args.bc_eval_every),
                             ("patience", args.bc_patience)) if v}
    if args.bc_validation == 0:  # off, and its interval and patience with it
        given = [flag for flag, v in (("--bc-eval-every", args.bc_eval_every), ("--bc-patience", args.bc_patience)) if v]
        if given:
            raise UsageError(f"{', '.join(given)}: early stopping's settings, but --bc-validation 0 turns early stopping off")
        out.update(validation=None, eval_every=EVAL_EVERY, patience=PATIENCE)
    elif args.bc_validation is not None:
        out["validation"] = args.bc_validation
    return out


def checked_params(args, params: dict) -> dict:
    """The diagnosis flow's parameters, checked where its config is built (the flow's own builder), before any flow starts."""
    from causalcore.data.experts import verify_expert
    from causalcore.data.paths import experts_dir
    from flows.diagnosis import diagnosis_config

    diagnosis_config(**{k: params[k] for k in ("env", "sizes", "seeds", "start", "n_eval_episodes")},
                     bc=params.get("bc"), demonstrator=params.get("demonstrator"))
    if "imitator_view" in params:
        from causalcore.studies.diagnosis import imitator_view_name

        params = {**params, "imitator_view": imitator_view_name(params["env"], params["imitator_view"])}
    verify_expert(params["env"], experts_dir(args.experts))
    return {**params, "out": str(results_root_of(args)), "experts": str(experts_dir(args.experts))}


def run_demo(args) -> int:
    from flows.api_server import prefect_api
    from flows.demo import DIAGNOSIS, demo_flow
    from flows.runners import check_task_runner

    check_task_runner(args.task_runner)
    params = checked_params(args, DIAGNOSIS)
    started = time.perf_counter()
    with prefect_api():
        result = demo_flow(out=params["out"], experts=params["experts"], task_runner=args.task_runner)
    print_demo(result, params["out"], time.perf_counter() - started)
    return 0


def run_diagnose(args) -> int:
    check_recorded_flags(args, ("suspect", "variables"))
    if args.demos is not None:
        return run_recorded_diagnose(args)
    from causalcore.studies.defaults import diagnosis_defaults
    from flows.api_server import prefect_api
    from flows.diagnosis import diagnosis_flow
    from flows.runners import check_task_runner, make_task_runner

    defaults = diagnosis_defaults(args.env)
    params = dict(
        env=args.env,
        sizes=args.sizes or defaults["sizes"],
        seeds=defaults["seeds"] if args.seeds is None else args.seeds,
        start=args.start,
        n_eval_episodes=args.eval_episodes,
    )
    if bc := bc_overrides(args):
        params["bc"] = bc
    if args.demonstrator:
        params["demonstrator"] = args.demonstrator
    if args.imitator_view:
        params["imitator_view"] = args.imitator_view
    if args.reuse_rows:
        params["reuse_rows"] = True
    params = checked_params(args, params)
    check_task_runner(args.task_runner)
    started = time.perf_counter()
    with prefect_api():
        result = diagnosis_flow.with_options(task_runner=make_task_runner(args.task_runner))(**params)
    print_diagnosis_run(result, params["out"], params["env"], time.perf_counter() - started)
    return 0


def run_recorded_diagnose(args) -> int:
    """``ccil diagnose --env gym:ID --demos FILE --suspect VARS``: the file checked before any flow starts (exit 2, nothing written)."""
    from flows.api_server import prefect_api
    from flows.recorded import recorded_diagnosis_config, recorded_diagnosis_flow
    from flows.runners import check_task_runner, make_task_runner

    recorded_diagnosis_config(args.env, args.demos, args.variables, args.suspect, args.sizes)
    if args.seeds is not None and args.seeds <= 0:
        raise UsageError(f"--seeds must be positive, got {args.seeds}")
    check_task_runner(args.task_runner)
    out = str(results_root_of(args))
    params = dict(env=args.env, demos=args.demos, suspects=args.suspect.split(","), variables=args.variables, sizes=args.sizes,
                  seeds=args.seeds or 3, n_eval_episodes=args.eval_episodes, bc=bc_overrides(args) or None, out=out)
    started = time.perf_counter()
    with prefect_api():
        result = recorded_diagnosis_flow.with_options(task_runner=make_task_runner(args.task_runner))(**params)
    print_recorded_diagnosis(result, time.perf_counter() - started)
    return 0
