"""``ccil results TABLE``: the stored tables (mean ± standard error over seeds), or all of them as RESULTS.md;
``ccil results archive`` / ``restore``: the row tables alone, kept in a committed folder and put back from it."""

from __future__ import annotations

import argparse
from pathlib import Path

from flows.cli.common import OUT, UsageError, check_results_root, check_writable, results_root_of
from flows.report import (
    print_markdown_written,
    print_mdp_results,
    print_rows_copied,
    print_stored_diagnosis,
    print_stored_interventions,
    print_stored_probes,
)

TABLES = ["diagnosis", "interventions", "mdp", "probes", "markdown", "archive", "restore"]
ARCHIVE_HELP = (
    "archive: copy the row tables that RESULTS.md is made from (Parquet only: no demos, models, figures or .prefect cache) "
    "to --to (default results-rows/ of this checkout), with a manifest of their times and SHA-256; commit that folder. "
    "restore: copy them back into --out from --from, never overwriting a file already there; then `ccil results markdown` "
    "regenerates RESULTS.md (the flows' figures: the copies already in docs/figures/). Restored rows are not a cache: "
    "a study rerun on that root computes its tasks again (their .prefect records and models are not archived) and "
    "rewrites its rows; where .prefect survives, a cached task whose imitator beside its row is gone runs again. "
    "A diagnosis sweep resumes from them: `ccil diagnose ... --reuse-rows` computes only the cells whose rows this code did not write."
)


def register(sub: argparse._SubParsersAction) -> None:
    results = sub.add_parser("results", parents=[OUT], help="print the stored tables (mean ± standard error)")
    results.add_argument("table", choices=TABLES,
                         help="markdown: every stored study as one document (RESULTS.md), its figures copied to docs/figures/ beside it. "
                         + ARCHIVE_HELP)
    results.add_argument("--env", default=None)
    results.add_argument("--to", default=None, help="markdown: the document to write (default: RESULTS.md of this checkout); "
                         "archive: the rows folder to write (default: results-rows/ of this checkout)")
    results.add_argument("--from", dest="source", default=None, help="restore: the rows folder to read (default: results-rows/ of this checkout)")
    results.set_defaults(handler=run_results)


def run_results(args) -> int:
    if args.source is not None and args.table != "restore":
        raise UsageError("--from names the rows folder that `ccil results restore` reads")
    if args.table in ("archive", "restore"):
        return run_rows_copy(args)
    # Only the interventions and probes tables write (their comparison figures).
    root = results_root_of(args, must_exist=True, writable=args.table in ("interventions", "probes"))
    if args.to is not None and args.table != "markdown":
        raise UsageError(f"--to names the markdown document; `ccil results {args.table}` prints to the terminal")
    if args.table == "markdown":
        return run_markdown(root, args.to, args.env)
    if args.table == "mdp":
        return run_mdp_results(root)
    if args.table == "probes":
        return run_probes(root, args.env)
    if args.table == "diagnosis":
        from causalcore.studies.stored import stored_diagnosis

        df = stored_diagnosis(root, args.env)  # the newest run of each seed, demonstrators apart
        if df.empty:
            raise UsageError(f"no diagnosis rows under {root}; run `ccil diagnose` first")
        print_stored_diagnosis(df)
        return 0
    from causalcore.studies.stored import stored_diagnosis, stored_interventions

    df = stored_interventions(root, args.env)  # the newest run of each seed; runs of different q(G) apart
    if df.empty:
        raise UsageError(f"no intervention rows under {root}; run `ccil intervene` first")
    print_stored_interventions(root, df, stored_diagnosis(root, args.env, folder="references"))
    return 0


def run_mdp_results(root: Path) -> int:
    from causalcore.data.tables import read_table

    grid = read_table("confusing_mdp", root / "confusing_mdp")
    if grid.empty:
        raise UsageError(f"no confusing_mdp grid under {root}; run `ccil mdp --out {root}` first")
    print_mdp_results(grid)
    return 0


def run_probes(root: Path, env: str | None) -> int:
    from causalcore.data.tables import read_table

    df = read_table("probes", root / "probes", env=env, latest=("env", "representation", "resolution", "setting", "seed"))
    if df.empty:
        raise UsageError(f"no probe rows under {root}; run `ccil intervene --env pong` (it probes the VAE) first")
    print_stored_probes(root, df)
    return 0


def run_markdown(root: Path, to: str | None, env: str | None) -> int:
    """``ccil results markdown [--to PATH]``: write the document, report what it holds."""
    from causalcore.data.paths import PROJECT_ROOT
    from flows.results_document import write_results_document

    if env is not None:
        raise UsageError("the results document holds every stored study; drop --env")
    path = Path(to) if to else PROJECT_ROOT / "RESULTS.md"
    if path.is_dir():
        raise UsageError(f"--to {path} is a directory; name the document, e.g. --to {path / 'RESULTS.md'}")
    check_writable(path.parent)
    print_markdown_written(write_results_document(root, path))
    return 0


def run_rows_copy(args) -> int:
    """``ccil results archive [--out ROOT] [--to FOLDER]``, ``ccil results restore [--from FOLDER] [--out ROOT]``."""
    from causalcore.data.paths import PROJECT_ROOT, results_root
    from flows.rows_archive import ARCHIVE, archive_rows, restore_rows

    if args.env is not None:
        raise UsageError(f"`ccil results {args.table}` copies the rows of every environment; drop --env")
    if args.table == "archive":
        root = results_root_of(args, must_exist=True, writable=False)
        archive = Path(args.to) if args.to else PROJECT_ROOT / ARCHIVE
        check_writable(archive)
        print_rows_copied("archive", root, archive, archive_rows(root, archive))
        return 0
    if args.to is not None:
        raise UsageError("--to names the folder `ccil results archive` writes; restore reads --from and writes --out")
    archive = Path(args.source) if args.source else PROJECT_ROOT / ARCHIVE
    root = results_root(args.out)
    check_results_root(root)
    print_rows_copied("restore", archive, root, restore_rows(archive, root))
    return 0
