"""Files of a validation on independent specimens: ``validation.csv``, ``validation.json``
and ``figures/validation.png`` (+ ``.svg``), rendered to bytes (written by the caller)."""

from __future__ import annotations

import json
from typing import Any


def validation_files(validation: Any, model_name: str = "", figures: bool = True
                     ) -> dict[str, bytes]:
    """Rendered outputs of a :class:`ligfit.fitting.independent.ValidationResult`."""
    from .figures import plot_validation, save

    files = {"validation.csv": validation.table.to_csv(index=False, lineterminator="\n")
             .encode("utf-8"),
             "validation.json": (json.dumps({"model": model_name, **validation.to_dict()},
                                            indent=2, allow_nan=False) + "\n").encode("utf-8")}
    if figures:
        ax = plot_validation(validation, model_name)
        for name, data in save(ax, "validation").items():
            files[f"figures/{name}"] = data
    return files
