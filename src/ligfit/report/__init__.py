"""Plain-text reports of a fit (``text``: :func:`fit_report`)."""

from __future__ import annotations

from .text import fit_report

__all__ = ["fit_report"]
