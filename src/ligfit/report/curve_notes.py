"""The fit's note on a curve it fits worse than the curve's mean force, as the specimen's
QA figure, the Checks box and ``findings.csv`` say it."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

if TYPE_CHECKING:  # pragma: no cover
    from ..fitting import FitResult


def fit_curve_notes(specimen: str, result: FitResult | None) -> list[str]:
    """The fit's note on each curve of ``specimen`` that it fits worse than the curve's mean
    force (R² < 0), as its QA figure and the Checks box say it."""
    out: list[str] = []
    if result is None:
        return out
    for c in result.curves:
        r2 = c.get("r2")
        if c["specimen"] != specimen or r2 is None or not math.isfinite(r2) or r2 >= 0:
            continue
        ramp = f", ramp {c['ramp']}" if c.get("ramp") is not None else ""
        out.append(f"fit: R² {r2:.3f} < 0 on this curve (rate {c['strain_rate_per_s']:g} "
                   f"1/s{ramp}): the {result.model.name} model fits it worse than its "
                   "mean force")
    return out
