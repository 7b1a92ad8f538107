"""The review page: every specimen's curve with its picked points, editable in a browser.

``ligfit review STUDY`` writes one self-contained ``review.html`` (no server, no network: the
drawing is hand-written SVG and a small vanilla script in the page). Per specimen the user can
drag the start and end of the linear region, the load-bearing zero and the failure point,
exclude the specimen with a reason, and download ``overrides.csv`` — the file
``ligfit analyze --overrides`` reads (:func:`ligfit.io.study.read_overrides`).

Everything that comes from the user (ids, groups, reasons, warnings, the study name) reaches
the page through Jinja2 with auto-escaping, or as JSON (``tojson``, which escapes ``<``, ``>``,
``&`` and quotes) that the script only ever inserts as text.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ..core.findings import relative_text
from ..io.sheet import OVERRIDE_COLUMNS
from ..properties.table import curve_notes
from ..stats.groups import group_label
from .report import environment

if TYPE_CHECKING:  # annotations only (issue 38: the import chain)
    from ..io.specimen import Specimen
    from ..io.study import Study
    from ..properties.curve_analysis import CurveAnalysis

#: points of each drawn curve (the detected points are kept exactly)
MAX_POINTS = 400


def _thin(sp: Specimen, a: CurveAnalysis, max_points: int) -> tuple[list[float], list[float]]:
    x = np.asarray(sp.curve.elongation_mm, float)
    F = np.asarray(sp.curve.force_N, float)
    n = len(x)
    keep = np.unique(np.concatenate([
        np.linspace(0, n - 1, min(n, max_points)).round().astype(int),
        [a.zero_index, a.failure_index, max(a.zero_index - 1, 0)]]))
    return ([round(float(v), 5) for v in x[keep]], [round(float(v), 4) for v in F[keep]])


def _num(v: float) -> float | None:
    return None if v is None or not math.isfinite(v) else round(float(v), 5)


def specimen_data(sp: Specimen, a: CurveAnalysis, group_by: str,
                  max_points: int = MAX_POINTS) -> dict[str, Any]:
    """What the page needs of one specimen (elongations on the recorded axis, mm)."""
    x, F = _thin(sp, a, max_points)
    x0 = a.zero_offset_mm
    return {
        "id": sp.id, "group": group_label(sp.group, group_by), "x": x, "F": F,
        "zero": _num(x0), "lin_start": _num(x0 + a.linear_start_mm),
        # the failure point is a recorded sample: the page snaps to the drawn samples
        "lin_end": _num(x0 + a.linear_end_mm),
        "fail": round(float(sp.curve.elongation_mm[a.failure_index]), 5),
        "fail_F": _num(a.failure_force_N), "stiffness": _num(a.stiffness_N_per_mm),
        "excluded": sp.excluded, "reason": sp.exclude_reason,
        "overridden": list(sp.overridden),
        "warnings": list(a.warnings) + list(curve_notes(sp)),
        "area": sp.area_mm2, "length": sp.length_mm,
    }


def render_review(study: Study, analyses: Sequence[CurveAnalysis]) -> str:
    """The HTML text of the review page of ``study`` (one panel per specimen, sheet order)."""
    data = [specimen_data(sp, a, study.group_column)
            for sp, a in zip(study.specimens, analyses, strict=True)]
    # the page is shared: files named from the study's folder, never the user's machine's
    base = Path(study.source).resolve().parent if study.source else None
    for d in data:
        d["reason"] = relative_text(d["reason"], base)
        d["warnings"] = [relative_text(w, base) for w in d["warnings"]]
    return environment().get_template("review.html.j2").render(
        title=study.name or Path(study.source).stem, source=Path(study.source).name,
        synthetic=study.synthetic, specimens=data,
        notes=[relative_text(n, base) for n in study.notes],
        override_columns=list(OVERRIDE_COLUMNS))
