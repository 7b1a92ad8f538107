"""Plain-text reports of a fit (``text``: :func:`fit_report`; ``curve_notes``:
:func:`fit_curve_notes`)."""

from __future__ import annotations

from .curve_notes import fit_curve_notes
from .text import fit_report

__all__ = ["fit_curve_notes", "fit_report"]
