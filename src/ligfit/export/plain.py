"""Plain exports with units: predicted curves and fitted parameters."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pandas as pd

from ..io.write import write_csv_atomic


def export_parameters_csv(result: Any, path: str | Path) -> Path:
    """One row per parameter: name, value, unit, stderr, 95 % interval, fixed."""
    rows = [{"model": result.model.name, "parameter": n, "value": p["value"], "unit": p["unit"],
             "stderr": p["stderr"], "ci95_low": p["ci95"][0], "ci95_high": p["ci95"][1],
             "fixed": p.get("fixed", False)} for n, p in result.parameters.items()]
    return write_csv_atomic(path, pd.DataFrame(rows))


def export_curve_csv(sim: Any, path: str | Path, strain_rate_per_s: float | None = None) -> Path:
    """A simulated curve as CSV (time_s, elongation_mm, force_N, log strain and rate)."""
    df = sim.to_frame()
    if strain_rate_per_s is not None:
        df.insert(0, "strain_rate_per_s", strain_rate_per_s)
    return write_csv_atomic(path, df)
