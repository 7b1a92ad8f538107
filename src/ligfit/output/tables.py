"""Tables as they are shown to people: human labels with units, the one Table-2 formatter,
and CSV serialisation."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import pandas as pd

from ..core.findings import FINDINGS_COLUMNS, Finding
from ..core.formats import decimals_for
from ..io.write import csv_text

#: Human label with unit of each per-specimen property column.
LABELS = {
    "failure_force_N": "Failure force (N)",
    "failure_elongation_mm": "Failure elongation (mm)",
    "stiffness_N_per_mm": "Stiffness (N/mm)",
    "energy_to_failure_Nmm": "Energy to failure (N·mm)",
    "failure_stress_MPa": "Failure stress (MPa)",
    "failure_strain": "Failure strain (–)",
    "youngs_modulus_MPa": "Young's modulus (MPa)",
    "strain_energy_density_mJ_per_mm3": "Strain energy density (mJ/mm³)",
}

#: Short column headings of the per-specimen table in the report.
SHORT = {"specimen": "specimen", "strain_rate_per_s": "rate (1/s)", "rupture_site": "site",
         "failure_force_N": "F_f (N)", "failure_elongation_mm": "ΔL_f (mm)",
         "stiffness_N_per_mm": "k (N/mm)", "energy_to_failure_Nmm": "W (N·mm)",
         "failure_stress_MPa": "σ_f (MPa)", "failure_strain": "ε_f",
         "youngs_modulus_MPa": "E (MPa)", "strain_energy_density_mJ_per_mm3": "u (mJ/mm³)",
         "linear_method": "linear-region method"}


#: Headings with units of the validation and model-comparison tables in the report.
HEADINGS = {"model": "model", "n_parameters": "parameters", "aic": "AIC", "bic": "BIC",
            "r2": "R²", "rmse_N": "RMSE (N)", "nrmse": "NRMSE (–)",
            "held_out_nrmse_mean": "held-out NRMSE, mean (–)",
            "held_out_rmse_N_mean": "held-out RMSE, mean (N)",
            "held_out_group": "held-out group", "held_out_rate_per_s": "held-out rate (1/s)",
            "n_curves": "curves", "train_r2": "R² of the fit to the other rates",
            "strain_rate_per_s": "rate (1/s)"}


def heading(column: str) -> str:
    """Human heading with unit of a table column (the column name itself when unknown)."""
    return LABELS.get(column) or HEADINGS.get(column) or column


def csv_bytes(df: pd.DataFrame) -> bytes:
    """A DataFrame as UTF-8 CSV bytes (see :func:`ligfit.io.write.csv_text`)."""
    return csv_text(df).encode("utf-8")


def table2_rows(summary: pd.DataFrame, kruskal: pd.DataFrame) -> list[dict[str, Any]]:
    """The cells of a Table-2 layout (as in Marieswaran et al. 2021, Table 2).

    One entry per property: ``property``, ``cells`` (group -> (``mean ± SEM``,
    ``median (min–max)``), 2 decimals), ``H`` and ``p`` (3 decimals, empty without a test)
    and ``note`` (why there is no test, e.g. "n = 1: no test").
    Every other rendering of Table 2 (console, report, workbook) is built from these cells.
    """
    rows = []
    for prop in dict.fromkeys(summary["property"]):
        sub = summary[summary["property"] == prop]
        cells: dict[str, tuple[str, str]] = {}
        # 2 decimals as published; more for a property below 1 (sub-newton forces)
        d = decimals_for([float(v) for v in sub["median"]])
        for r in sub.itertuples():
            sem = f"{r.sem:.{d}f}" if r.n > 1 else "–"
            cells[str(r.group)] = (f"{r.mean:.{d}f} ± {sem}",
                                   f"{r.median:.{d}f} ({r.min:.{d}f}–{r.max:.{d}f})")
        k = kruskal[kruskal["property"] == prop]
        tested = bool(len(k)) and bool(pd.notna(k["H"].iloc[0]))
        note = str(k["note"].iloc[0]) if len(k) and "note" in k.columns else ""
        rows.append({"property": prop, "cells": cells,
                     "H": f"{float(k['H'].iloc[0]):.3f}" if tested else "",
                     "p": f"{float(k['p'].iloc[0]):.3f}" if tested else "",
                     "note": "" if tested else (note if note != "nan" else "no test")})
    return rows


def format_table2(summary: pd.DataFrame, kruskal: pd.DataFrame, unit: str = "",
                  width: int = 100) -> str:
    """Plain-text Table 2 for a console of ``width`` columns.

    Per property a title line with Kruskal–Wallis H and p, then a 'mean ± SEM' and a
    'median (min–max)' line with one column per group; groups that do not fit side by side
    are printed in further blocks.
    """
    rows = table2_rows(summary, kruskal)
    groups = list(dict.fromkeys(str(g) for g in summary["group"]))
    heads = {g: f"{g}{unit}" for g in groups}
    label_w = len("  median (min–max)")
    cell_w = 2 + max([len(h) for h in heads.values()]
                     + [len(c) for r in rows for pair in r["cells"].values() for c in pair])
    per_block = max(1, (width - label_w) // cell_w)
    lines: list[str] = []
    for start in range(0, len(groups), per_block):
        block = groups[start:start + per_block]
        if lines:
            lines.append("")
        lines.append(f"{'':<{label_w}}" + "".join(heads[g].rjust(cell_w) for g in block))
        for row in rows:
            title = LABELS.get(row["property"], row["property"])
            if row["H"]:
                title += f"   Kruskal–Wallis H = {row['H']}, p = {row['p']}"
            elif row.get("note"):
                title += f"   Kruskal–Wallis: {row['note']}"
            lines.append(title[:width])
            for i, what in enumerate(("  mean ± SEM", "  median (min–max)")):
                lines.append(f"{what:<{label_w}}"
                             + "".join(row["cells"].get(g, ("–", "–"))[i].rjust(cell_w)
                                       for g in block))
    return "\n".join(lines)


def table2(summary: pd.DataFrame, kruskal: pd.DataFrame) -> pd.DataFrame:
    """Table-2 layout as a DataFrame: property × group cells 'mean ± SEM\\nmedian (min–max)'."""
    out = []
    for row in table2_rows(summary, kruskal):
        d: dict[str, Any] = {"property": row["property"]}
        d.update({g: f"{a}\n{b}" for g, (a, b) in row["cells"].items()})
        d["H"], d["p"] = row["H"] or row["note"], row["p"]
        out.append(d)
    return pd.DataFrame(out)


def findings_table(findings: Sequence[Finding]) -> pd.DataFrame:
    """``findings.csv``: one row per finding (:data:`~ligfit.core.findings.FINDINGS_COLUMNS`),
    problems first; ``specimens`` ';'-separated."""
    cols = [c for c, _ in FINDINGS_COLUMNS]
    return pd.DataFrame([{"severity": f.severity, "kind": f.kind,
                          "specimens": ";".join(f.specimens), "message": f.message,
                          "fix": f.fix} for f in findings], columns=cols)


def influence_table(fit: Any) -> pd.DataFrame:
    """``influence.csv``: one row per fitted specimen of a fit's ``influence`` (the fit
    without it, :mod:`ligfit.fitting.influence`): ``delta_<p>_se`` (change of each free
    parameter in standard errors of the least-squares fit), ``<p>_without`` (parameter's
    unit), ``r2_rest`` / ``r2_rest_without`` / ``delta_r2_rest`` (R² of the other curves
    with and without it), ``beyond_interval`` (parameters changed by more than their 95 %
    interval, ';'-separated), ``influential``, ``robust_weight`` (0–1), ``flagged`` (the
    plausibility checks' notes), ``converged``.  Empty without an influence."""
    rows = [dict(r, beyond_interval=";".join(r.get("beyond_interval", [])))
            for r in fit.influence]
    return pd.DataFrame(rows)
