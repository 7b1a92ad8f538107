"""Published human ACL tensile properties (Table 4 of Marieswaran et al. 2021).

One row per study group with its primary reference; ``*_spread_*`` columns are the
± values as printed (the studies mix SD and SEM; the 2021 rows are SEM).  See
``ligfit/data/acl_tensile_literature.md`` for the notes that came with the table.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from ..core.errors import InputFileError

LITERATURE_CSV = Path(__file__).parent.parent / "data" / "acl_tensile_literature.csv"
REQUIRED = ("study", "reference", "species", "sample_type", "strain_rate_per_s")


def load_literature(extra: str | Path | pd.DataFrame | None = None) -> pd.DataFrame:
    """The bundled literature table, optionally with the user's rows appended.

    Parameters
    ----------
    extra : path or DataFrame, optional
        Rows with the same columns (missing property columns are left empty; other
        tissues welcome).  ``study``, ``reference``, ``species``, ``sample_type`` and
        ``strain_rate_per_s`` are required.
    """
    base = pd.read_csv(LITERATURE_CSV)
    base["source"] = "bundled (Marieswaran et al. 2021, Table 4)"
    if extra is None:
        return base
    if isinstance(extra, pd.DataFrame):
        user, where = extra.copy(), "user rows"
    else:
        where = str(extra)
        try:
            user = pd.read_csv(extra)
        except (OSError, pd.errors.ParserError, pd.errors.EmptyDataError) as exc:
            raise InputFileError(extra, f"cannot be read ({exc.__class__.__name__})",
                                 "give a CSV with the literature table's columns") from None
    missing = [c for c in REQUIRED if c not in user.columns]
    if missing:
        raise InputFileError(where, f"missing column(s) {', '.join(missing)}",
                             "use the columns of the bundled literature table")
    unknown = [c for c in user.columns if c not in base.columns and c != "source"]
    if unknown:
        raise InputFileError(where, f"unknown column(s) {', '.join(unknown)}",
                             f"use only: {', '.join(base.columns[:-1])}")
    rates = pd.to_numeric(user["strain_rate_per_s"], errors="coerce")
    if rates.isna().any() or (rates <= 0).any():
        row = int(rates.index[(rates.isna()) | (rates <= 0)][0]) + 2
        raise InputFileError(where, "strain_rate_per_s must be a positive number",
                             "fix that value", f"row {row}")
    if "source" not in user.columns:
        user["source"] = "user"
    return pd.concat([base, user], ignore_index=True)


def nearest_groups(literature: pd.DataFrame, strain_rate_per_s: float,
                   sample_type: str | None = "FATC", n: int = 3,
                   exclude_study: str | None = None) -> pd.DataFrame:
    """The ``n`` literature groups closest in log strain rate, same sample type first."""
    d = literature.copy()
    if exclude_study:
        d = d[~d["study"].astype(str).str.startswith(exclude_study)]
    d["log_rate_distance"] = (np.log10(d["strain_rate_per_s"].astype(float))
                              - np.log10(strain_rate_per_s)).abs()
    d["same_sample_type"] = d["sample_type"] == sample_type if sample_type else True
    d = d.sort_values(["same_sample_type", "log_rate_distance"], ascending=[False, True])
    return d.head(n).drop(columns=["same_sample_type"])
