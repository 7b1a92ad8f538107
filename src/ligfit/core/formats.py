"""Numbers and intervals of a fit as a person reads them (text report, population report,
HTML report).  A number saved as ``null`` in FIT.json (JSON has no NaN) reads ``n/a``; an
interval end the data do not bound reads ``open``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence


def format_relative(rel: float | None) -> str:
    """A relative error a person can read: '3.1 %', '> 1000 %', 'n/a'."""
    if rel is None or not math.isfinite(rel):
        return "n/a"
    if rel > 10:
        return "> 1000 %"
    return f"{rel * 100:.2g} %" if rel < 0.01 else f"{rel * 100:.1f} %"


def number_text(v: float | None, fmt: str) -> str:
    """``v`` in ``fmt``; 'n/a' for null or a number that is not finite."""
    return "n/a" if v is None or not math.isfinite(v) else format(v, fmt)


def interval_text(ci: Sequence[float | None], fmt: str = ".4g") -> str:
    """``[low, high]`` in ``fmt``; an end that is None reads 'open'."""
    lo, hi = ("open" if e is None else format(e, fmt) for e in ci)
    return f"[{lo}, {hi}]"


def significant(v: float | None, digits: int = 4) -> str:
    """``v`` with ``digits`` significant digits, not fixed decimals: 0.01234 N reads
    '0.01234', not '0.0'; a number of ``digits`` or more integer digits reads as a whole
    number ('1235'); 'n/a' for null or a number that is not finite."""
    if v is None or not math.isfinite(v):
        return "n/a"
    if v == 0:
        return "0"
    if abs(v) >= 10 ** (digits - 1):
        return f"{v:.0f}"
    return f"{v:.{digits}g}"


def decimals_for(values: Sequence[float], least: int = 2, digits: int = 2) -> int:
    """Fixed decimals that show the largest finite ``|value|`` with at least ``digits``
    significant digits, and never fewer than ``least`` (a sub-newton property's Table 2:
    0.0123 N reads '0.012', not '0.01'; a column of 1 or more keeps ``least``)."""
    finite = [abs(v) for v in values if v is not None and math.isfinite(v) and v != 0]
    if not finite:
        return least
    return max(least, digits - 1 - math.floor(math.log10(max(finite))))


__all__ = ["decimals_for", "format_relative", "interval_text", "number_text", "significant"]
