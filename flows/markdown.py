"""Markdown formatting shared by the results document's sections: numbers, mean ± standard error, tables."""

from __future__ import annotations

import math


def missing(value) -> bool:
    return value is None or (isinstance(value, float) and math.isnan(value))


def fixed(value: float, digits: int) -> str:
    """``value`` to ``digits`` decimals, never "-0.000" for a value that rounds to zero."""
    return f"{round(value, digits) + 0.0:.{digits}f}"


def mean_se(mean: float, se: float, fmt: str, se_fmt: str | None = None) -> str:
    """``mean ± se``; one seed has no standard error: the mean alone."""
    if missing(mean):
        return "—"
    return f"{mean:{fmt}}" if missing(se) else f"{mean:{fmt}} ± {se:{se_fmt or fmt}}"


def table(header: list[str], rows: list[list[str]], align: str) -> list[str]:
    """A Markdown table; ``align`` has one letter per column: l(eft) or r(ight)."""
    rule = ["---:" if a == "r" else "---" for a in align]
    return ["| " + " | ".join(header) + " |", "| " + " | ".join(rule) + " |", *("| " + " | ".join(r) + " |" for r in rows), ""]
