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


__all__ = ["format_relative", "interval_text", "number_text"]
