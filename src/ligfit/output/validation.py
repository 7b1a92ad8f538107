"""Files of a validation on independent specimens: ``validation.csv``, ``validation.json``
and ``figures/validation.png`` (+ ``.svg``/``.pdf`` on request), rendered to bytes (written by
the caller)."""

from __future__ import annotations

import json
from collections.abc import Sequence
from typing import Any

from ..core.constants import DEFAULT_FIGURE_FORMATS
from ..io.write import csv_text


def validation_files(validation: Any, model_name: str = "", figures: bool = True,
                     figure_formats: Sequence[str] = DEFAULT_FIGURE_FORMATS,
                     synthetic: bool = False) -> dict[str, bytes]:
    """Rendered outputs of a :class:`ligfit.fitting.independent.ValidationResult`; the figure
    in each of ``figure_formats`` (PNG only by default).  ``synthetic``: the fit or the
    validation study is SYNTHETIC (``"data": "SYNTHETIC"`` in the JSON, a mark on the
    figure)."""
    from .figures import mark_synthetic, plot_validation, save

    head = {"model": model_name, **({"data": "SYNTHETIC"} if synthetic else {})}
    files = {"validation.csv": csv_text(validation.table).encode("utf-8"),
             "validation.json": (json.dumps({**head, **validation.to_dict()},
                                            indent=2, allow_nan=False) + "\n").encode("utf-8")}
    if figures:
        ax = plot_validation(validation, model_name)
        if synthetic:  # one panel returns its axes, two panels the figure
            # bottom right: its title spans the top of the figure
            mark_synthetic(ax if hasattr(ax, "savefig") else ax.figure, corner="bottom")
        for name, data in save(ax, "validation", figure_formats).items():
            files[f"figures/{name}"] = data
    return files
