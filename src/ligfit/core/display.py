"""Rich display in Jupyter: the HTML of ``_repr_html_`` and the numbers of a short
``__repr__`` (standard library only: a study, a fit result, a prediction and a validation
record call these; :mod:`html` escapes every text, so an id or a warning from a file is
shown, never run).

Numbers are printed with :func:`num` (4 significant digits, ``—`` for a missing or
non-finite one); an interval end the data do not bound is ``open``.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from html import escape
from typing import Any

#: the style of every ligfit display: plain, left-aligned, numbers right-aligned
_STYLE = ("<style>.ligfit-display table{border-collapse:collapse;margin:.3em 0}"
          ".ligfit-display th,.ligfit-display td{padding:.15em .6em;text-align:left;"
          "border-bottom:1px solid #ddd}.ligfit-display td.num{text-align:right;"
          "font-variant-numeric:tabular-nums;white-space:nowrap}"
          ".ligfit-display .warn{color:#a33}</style>")


def num(x: Any, digits: int = 4) -> str:
    """``x`` to ``digits`` significant digits; ``—`` when missing or not finite."""
    if x is None or isinstance(x, bool):
        return "—" if x is None else str(x)
    try:
        v = float(x)
    except (TypeError, ValueError):
        return str(x)
    return f"{v:.{digits}g}" if math.isfinite(v) else "—"


def interval(ci: Sequence[float | None] | None) -> str:
    """``[lo, hi]`` of a 95 % interval; an end the data do not bound is ``open``."""
    if not ci:
        return "—"
    lo, hi = (list(ci) + [None, None])[:2]
    return f"[{'open' if lo is None else num(lo)}, {'open' if hi is None else num(hi)}]"


def table(header: Sequence[str], rows: Iterable[Sequence[Any]],
          numeric: Sequence[bool] | None = None) -> str:
    """An HTML table; cells are escaped, ``numeric`` columns right-aligned."""
    numeric = numeric or [False] * len(header)
    head = "".join(f"<th>{escape(h)}</th>" for h in header)
    body = "".join("<tr>" + "".join(
        f"<td class=\"num\">{escape(str(c))}</td>" if n else f"<td>{escape(str(c))}</td>"
        for c, n in zip(r, numeric, strict=True)) + "</tr>" for r in rows)
    return f"<table><thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>"


def notes(items: Sequence[str], title: str = "warnings") -> str:
    """A list of notes (warnings), escaped; empty when there are none."""
    if not items:
        return ""
    li = "".join(f"<li>{escape(str(w))}</li>" for w in items)
    return (f"<details class=\"warn\"><summary>{len(items)} {escape(title)}</summary>"
            f"<ul>{li}</ul></details>")


def block(kind: str, title: str, *parts: str) -> str:
    """The display's frame: ``<div class="ligfit-display ligfit-KIND">`` with a title."""
    return (f"<div class=\"ligfit-display ligfit-{escape(kind)}\">{_STYLE}"
            f"<strong>{escape(title)}</strong>" + "".join(p for p in parts if p) + "</div>")


def paragraph(text: str) -> str:
    return f"<p>{escape(text)}</p>" if text else ""
