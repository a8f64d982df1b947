"""Are two results roots the same study? Every Parquet table compared exactly, rows in any order.

Run: .venv/bin/python bench/compare_results.py ROOT_A ROOT_B [--log-a FILE --log-b FILE]

A refactoring that leaves behaviour alone leaves the tables alone: run the same
command (e.g. `ccil demo --out ROOT`) before and after it, then compare. Each
table under a root (Prefect's own store ``.prefect/`` aside) must exist in both,
with the same columns, dtypes and values after sorting the rows (exact equality:
the same seed and config give the same numbers on the CPU). With ``--log-a`` and
``--log-b`` (the printed output of both runs), the printed tables must match
too, timing lines aside. Exit 1 on any difference.
"""

from __future__ import annotations

import argparse
import re
import sys
from pathlib import Path

import pandas as pd

# Lines of the printed output that differ from run to run by nature (the roots' paths, the time).
VOLATILE = ("wall time", "See https://", "figures:", "tables:")
LOG_LINE = re.compile(r"^\d\d:\d\d:\d\d\.\d+ \| ")  # Prefect's log records, and the tracebacks that follow them


def tables(root: Path) -> dict[str, Path]:
    return {str(p.relative_to(root)): p for p in sorted(root.rglob("*.parquet")) if ".prefect" not in p.relative_to(root).parts}


def sorted_frame(path: Path) -> pd.DataFrame:
    df = pd.read_parquet(path)
    keyed = df.map(lambda v: repr(v.tolist()) if hasattr(v, "tolist") else v) if len(df) else df  # list cells sort as text
    order = keyed.astype(str).sort_values(list(df.columns)).index if len(df.columns) else df.index
    return df.loc[order].reset_index(drop=True)


def compare_tables(a: Path, b: Path) -> list[str]:
    ta, tb = tables(a), tables(b)
    problems = [f"only under {a}: {n}" for n in sorted(ta.keys() - tb.keys())]
    problems += [f"only under {b}: {n}" for n in sorted(tb.keys() - ta.keys())]
    for name in sorted(ta.keys() & tb.keys()):
        fa, fb = sorted_frame(ta[name]), sorted_frame(tb[name])
        try:
            pd.testing.assert_frame_equal(fa, fb, check_exact=True)
        except AssertionError as err:
            problems.append(f"{name}: {str(err).splitlines()[0]}")
    return problems


def printed(log: Path) -> list[str]:
    """The tables a command printed: its output without Prefect's log records, blank and volatile lines."""
    kept, in_log = [], False
    for line in log.read_text().splitlines():
        if LOG_LINE.match(line):
            in_log = True
        elif line.startswith("== "):
            in_log = False
        if not in_log and line.strip() and not any(v in line for v in VOLATILE) and not line.startswith("rc="):
            kept.append(line.rstrip())
    return kept


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("root_a", type=Path)
    parser.add_argument("root_b", type=Path)
    parser.add_argument("--log-a", type=Path)
    parser.add_argument("--log-b", type=Path)
    args = parser.parse_args(argv)
    problems = compare_tables(args.root_a, args.root_b)
    n = len(tables(args.root_a))
    if args.log_a and args.log_b:
        la, lb = printed(args.log_a), printed(args.log_b)
        if la != lb:
            diff = next((i for i, (x, y) in enumerate(zip(la, lb, strict=False)) if x != y), min(len(la), len(lb)))
            problems.append(f"printed tables differ from line {diff + 1}: {la[diff:diff + 1]} vs {lb[diff:diff + 1]}")
        else:
            print(f"printed tables: {len(la)} lines identical")
    for p in problems:
        print(p)
    print(f"{n} Parquet tables under {args.root_a}: {'identical' if not problems else f'{len(problems)} differences'}")
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main())
