"""Files of a validation on independent specimens: ``validation.csv``, ``validation.json``
and ``figures/validation.png`` (+ ``.svg``/``.pdf`` on request), rendered to bytes (written by
the caller)."""

from __future__ import annotations

import json
from collections.abc import Sequence
from typing import Any

from ..constants import DEFAULT_FIGURE_FORMATS
from ..io.write import csv_text


def validation_files(validation: Any, model_name: str = "", figures: bool = True,
                     figure_formats: Sequence[str] = DEFAULT_FIGURE_FORMATS
                     ) -> dict[str, bytes]:
    """Rendered outputs of a :class:`ligfit.fitting.independent.ValidationResult`; the figure
    in each of ``figure_formats`` (PNG only by default)."""
    from .figures import plot_validation, save

    files = {"validation.csv": csv_text(validation.table).encode("utf-8"),
             "validation.json": (json.dumps({"model": model_name, **validation.to_dict()},
                                            indent=2, allow_nan=False) + "\n").encode("utf-8")}
    if figures:
        ax = plot_validation(validation, model_name)
        for name, data in save(ax, "validation", figure_formats).items():
            files[f"figures/{name}"] = data
    return files
