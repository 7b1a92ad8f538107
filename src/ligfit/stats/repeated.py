"""Repeated-measures statistics: one specimen tested at several rates (ligfit/docs/statistics.md).

When the same specimen appears in several groups — the ramps of one multi-ramp record
(sheet ``protocol = ramps``), or sheet rows that share a ``subject`` — its values are not
independent, and Kruskal–Wallis or Mann–Whitney on them is pseudo-replication.  This module
gives the tests the design calls for, with SPSS's "Related Samples" conventions (the tests
themselves are :mod:`ligfit.stats.related`; their names are re-exported here):

- **Friedman** χ² with the tie correction (the general form
  χ² = (k − 1) Σⱼ (Rⱼ − n(k + 1)/2)² / (Σ r² − n k (k + 1)²/4), equal to the textbook
  12/(n k (k + 1)) Σ Rⱼ² − 3 n (k + 1) without ties), ``df`` = k − 1, asymptotic p from
  χ²(k − 1) and the **exact** p of the permutation distribution (every within-specimen
  permutation of the observed ranks equally likely), enumerated over the rank sums whenever
  the table of rank sums is small (:data:`EXACT_FRIEDMAN_CELLS`); **Kendall's W** = χ²/(n(k − 1)).
- **Wilcoxon signed-rank**, pairwise between rate levels, two-sided: zero differences
  dropped, ties given mean ranks; ``W`` = sum of the positive ranks of (b − a) (SPSS's "Test
  Statistic"); exact p = 2·P(T ≤ min(T⁺, T⁻)) (capped at 1) for n ≤ 50 without ties, else
  the normal approximation with tie correction and no continuity correction (SPSS "Asymp.
  Sig."); optional Bonferroni or Holm adjustment within each property.
- **Linear mixed model** log(property) = a + b·log(rate) + uᵢ + e with a random intercept uᵢ
  per specimen (statsmodels ``MixedLM``, REML): ``rate_exponent`` = b, the property scaling as
  rate^b, with its Wald 95 % interval.

:func:`ramp_table` gives one row per ramp of every ``ramps`` record; :func:`rate_levels`
groups measured ramp rates into levels; :func:`repeated_statistics` runs the three analyses
on any long table (one row per specimen × level).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from itertools import combinations
from typing import Any

import numpy as np
import pandas as pd

from ..core.errors import LigfitError
from ..properties.segments import protocol_of, specimen_ramps
from ..properties.table import PROPERTY_COLUMNS
from .groups import adjust
from .related import (  # re-exported: the tests' home before they had their own
    EXACT_FRIEDMAN_CELLS,
    EXACT_WILCOXON_MAX_N,
    friedman,
    friedman_exact_p,
    friedman_null_table,
    mixed_model,
    signed_rank_exact_p,
    wilcoxon_signed_rank,
)

#: Ramp rates within this factor of their neighbour (sorted) form one rate level.
RATE_LEVEL_FACTOR = 1.5
#: Fraction of a ramp's rise (elongation above its start) whose top part gives its stiffness.
TOP_FRACTION = 0.25
#: Points of the even elongation grid on which the top of a ramp is interpolated for its slope.
TOP_GRID_POINTS = 41
#: Default strains (engineering, fraction) at which ``ramps.csv`` gives each ramp's force.
DEFAULT_RAMP_STRAINS = (0.01, 0.02, 0.03)

FRIEDMAN_COLUMNS = ["property", "chi2", "df", "p", "kendall_w", "n", "k", "p_exact",
                    "p_asymptotic", "method", "levels", "table", "note"]
WILCOXON_COLUMNS = ["property", "rate_a", "rate_b", "W", "p", "method", "n", "z",
                    "p_unadjusted", "correction", "median_difference", "table", "note"]
MIXED_COLUMNS = ["property", "rate_exponent", "ci95_low", "ci95_high", "n_specimens",
                 "n_observations", "stderr", "intercept", "between_sd_log", "residual_sd_log",
                 "method", "table", "note"]


def force_column(strain: float) -> str:
    """``ramps.csv`` column of the force at an engineering strain (``force_at_strain_0.02_N``)."""
    return f"force_at_strain_{strain:g}_N"


# --- per-ramp properties -------------------------------------------------------------------

def ramp_properties(elongation_mm: np.ndarray, force_N: np.ndarray, ramp: Any, length_mm: float,
                    area_mm2: float, strains: Sequence[float] = DEFAULT_RAMP_STRAINS
                    ) -> dict[str, float]:
    """Properties of one loading ramp of a multi-ramp record (the rules of ligfit/docs/model.md).

    Elongation is measured from the ramp's start (the last rest sample before it).  Peak
    force is the largest force of the ramp, peak strain its largest elongation over L0;
    stiffness is the least-squares slope of force on elongation over the top
    :data:`TOP_FRACTION` of the rise (elongation from 75 % to 100 % of the peak), the
    loading curve linearly interpolated on :data:`TOP_GRID_POINTS` even elongations there
    (so that the slope does not depend on how many samples a fast ramp has), modulus
    = stiffness · L0 / A; energy = trapezoidal area under the loading part (start to peak,
    N·mm); the force at each strain is interpolated on the loading part (NaN where the ramp
    does not reach it).

    Parameters
    ----------
    elongation_mm, force_N : ndarray
        The whole record (mm, N).
    ramp : ligfit.properties.segments.Ramp
        The ramp (indices into the record).
    length_mm, area_mm2 : float
        Resting length L0 (mm) and area A (mm²).
    strains : sequence of float
        Engineering strains (fractions) for the ``force_at_strain_*_N`` columns.
    """
    x = np.asarray(elongation_mm, float)[ramp.loading]
    F = np.asarray(force_N, float)[ramp.loading]
    u = np.maximum.accumulate(x - x[0])  # monotone for interpolation (noisy encoders)
    rise = float(u[-1])
    k = float("nan")
    if rise > 0 and len(u) >= 3:
        # on an even grid, not on the samples: a fast ramp has a handful of samples in its
        # top, and a least-squares line through them weights the toe's curvature by where
        # they fall (3 % stiffer with 4 samples than with 300: a false rate effect)
        grid = np.linspace((1.0 - TOP_FRACTION) * rise, rise, TOP_GRID_POINTS)
        k = float(np.polyfit(grid - grid.mean(), np.interp(grid, u, F), 1)[0])
    peak_force = float(np.asarray(force_N, float)[ramp.samples].max())
    out = {"peak_force_N": peak_force, "peak_elongation_mm": rise,
           "peak_strain": rise / length_mm, "stiffness_N_per_mm": k,
           "youngs_modulus_MPa": k * length_mm / area_mm2,
           "energy_Nmm": float(np.trapezoid(F, u))}
    for e in strains:
        target = float(e) * length_mm
        out[force_column(e)] = float(np.interp(target, u, F)) if target <= rise else float("nan")
    return out


def rate_levels(rates: Sequence[float], factor: float = RATE_LEVEL_FACTOR) -> np.ndarray:
    """Rate level (a label, the median rate of the level with 3 significant digits) of each
    measured rate: sorted rates within ``factor`` of their neighbour form one level."""
    r = np.asarray(rates, float)
    out = np.full(len(r), "", dtype=object)
    ok = np.isfinite(r) & (r > 0)
    if not ok.any():
        return out
    idx = np.flatnonzero(ok)
    order = idx[np.argsort(r[idx])]
    lr = np.log(r[order])
    cut = np.r_[0, np.flatnonzero(np.diff(lr) > math.log(factor)) + 1, len(order)]
    for a, b in zip(cut[:-1], cut[1:], strict=True):
        members = order[a:b]
        out[members] = f"{float(np.median(r[members])):.3g}"
    return out


def ramp_table(study: Any, analyses: Sequence[Any] | None = None,
               strains: Sequence[float] = DEFAULT_RAMP_STRAINS) -> pd.DataFrame:
    """One row per ramp of every ``ramps`` specimen of a study (``ramps.csv``).

    Columns: ``specimen``, ``ramp`` (0-based), ``strain_rate_per_s`` (measured: crosshead
    speed over 10–90 % of the rise / L0), ``crosshead_mm_per_s``, ``rate_level`` (the level of
    :func:`rate_levels`, over the sub-failure ramps of the study), ``final`` (the record's
    last ramp, whose failure properties are in properties.csv), ``to_failure``, the
    properties of :func:`ramp_properties`, ``values_from``, ``length_mm``, ``area_mm2``,
    ``excluded``.  The final ramp's peak force and elongation (strain), stiffness, modulus
    and energy are those of the failure analysis (``analyses``, in study order; NaN without
    them): the top of a ramp to failure is the failure, not a region to fit a slope to.
    An empty frame when no specimen is a ``ramps`` record.
    """
    rows: list[dict[str, Any]] = []
    for k, sp in enumerate(study.specimens):
        if protocol_of(sp) != "ramps":
            continue
        ramps = specimen_ramps(sp)
        for r in ramps:
            row: dict[str, Any] = {
                "specimen": sp.id, "ramp": r.index, "strain_rate_per_s": r.strain_rate_per_s,
                "crosshead_mm_per_s": r.crosshead_mm_per_s, "rate_level": "",
                "final": r.index == len(ramps) - 1, "to_failure": r.to_failure}
            row.update(ramp_properties(sp.curve.elongation_mm, sp.curve.force_N, r,
                                       sp.length_mm, sp.area_mm2, strains))
            row["values_from"] = "ramp"
            if row["final"]:  # its top is the failure: the failure analysis' values
                a = analyses[k] if analyses is not None else None
                row.update({"peak_force_N": a.failure_force_N if a else float("nan"),
                            "peak_elongation_mm": a.failure_elongation_mm if a else float("nan"),
                            "peak_strain": a.failure_strain if a else float("nan"),
                            "stiffness_N_per_mm": a.stiffness_N_per_mm if a else float("nan"),
                            "youngs_modulus_MPa": a.youngs_modulus_MPa if a else float("nan"),
                            "energy_Nmm": a.energy_to_failure_Nmm if a else float("nan"),
                            "values_from": "failure analysis (properties.csv)"})
            row.update({"length_mm": sp.length_mm, "area_mm2": sp.area_mm2,
                        "excluded": sp.excluded})
            rows.append(row)
    df = pd.DataFrame(rows)
    if df.empty:
        return df
    sub = ~df["final"].astype(bool)
    df.loc[sub, "rate_level"] = rate_levels(df.loc[sub, "strain_rate_per_s"].to_numpy(float))
    return df


RAMP_PROPERTIES = ("peak_force_N", "stiffness_N_per_mm", "youngs_modulus_MPa", "energy_Nmm")


def ramp_property_columns(ramps: pd.DataFrame) -> list[str]:
    """The properties of ``ramps.csv`` compared across rates (forces at strains included)."""
    return [c for c in ramps.columns if c in RAMP_PROPERTIES
            or (c.startswith("force_at_strain_") and c.endswith("_N"))]


# --- which specimens repeat --------------------------------------------------------------

def repeated_subjects(df: pd.DataFrame, group_by: str, subject: str) -> dict[str, list[str]]:
    """Subjects that appear in more than one group: subject -> its groups (in table order)."""
    if subject not in df.columns or group_by not in df.columns:
        return {}
    s = df[subject].astype(str).str.strip()
    g = df[group_by].astype(str).str.strip()
    keep = s.ne("") & s.ne("nan")
    groups = pd.DataFrame({"s": s[keep], "g": g[keep]}).drop_duplicates()
    counts = groups.groupby("s", sort=False)["g"].agg(list)
    return {str(k): [str(x) for x in v] for k, v in counts.items() if len(v) > 1}


def subject_column(df: pd.DataFrame, group_by: str) -> str | None:
    """The column naming the specimen a row belongs to when one specimen has several rows:
    ``subject`` when present, else ``specimen`` if an id repeats across groups."""
    if "subject" in df.columns:
        return "subject"
    if "specimen" in df.columns and repeated_subjects(df, group_by, "specimen"):
        return "specimen"
    return None


def repeats_message(repeats: dict[str, list[str]], column: str, group_by: str) -> str:
    """The words of the refusal: which specimens repeat, in which groups."""
    items = [f"{k} ({', '.join(v)})" for k, v in list(repeats.items())[:6]]
    more = f" and {len(repeats) - 6} more" if len(repeats) > 6 else ""
    return (f"the same specimen appears in several {group_by} groups ({column} "
            f"{'; '.join(items)}{more}): independent-group tests (Kruskal-Wallis, "
            "Mann-Whitney) on such rows are pseudo-replication")


# --- the tests ---------------------------------------------------------------------------

def _level_order(levels: Sequence[str]) -> list[str]:
    def key(v: str) -> tuple[int, float, str]:
        try:
            return (0, float(v), v)
        except ValueError:
            return (1, 0.0, v)
    return sorted(dict.fromkeys(levels), key=key)


def _wide(subjects: pd.Series, levels_of_rows: pd.Series, vals: pd.Series,
          levels: list[str]) -> tuple[pd.DataFrame, list[str]]:
    """One row per specimen, one column per level (a specimen's several rows at one level:
    their mean, said in the notes)."""
    long = pd.DataFrame({"s": subjects, "g": levels_of_rows, "v": vals})
    dup = long.duplicated(["s", "g"], keep=False)
    notes = []
    if dup.any():
        notes.append("specimens with several rows at one level take their mean: "
                     + ", ".join(dict.fromkeys(long.loc[dup, "s"])))
    wide = long.groupby(["s", "g"], sort=False)["v"].mean().unstack("g")
    return wide.reindex(columns=levels), notes


def _friedman_row(wide: pd.DataFrame, levels: list[str], notes: list[str]) -> dict[str, Any]:
    """The Friedman test of the specimens with a value at every level (or why there is
    none)."""
    complete = wide.dropna()
    notes = list(notes)
    if len(complete) < len(wide):
        notes.append(f"{len(wide) - len(complete)} specimen(s) without a value at every "
                     "level left out of the Friedman test: "
                     + ", ".join(map(str, wide.index.difference(complete.index))))
    if len(levels) >= 2 and len(complete) >= 2:
        f = friedman(complete.to_numpy(float))
    else:
        f = {"chi2": float("nan"), "df": len(levels) - 1, "p": float("nan"),
             "p_exact": float("nan"), "p_asymptotic": float("nan"),
             "kendall_w": float("nan"), "n": len(complete), "k": len(levels), "method": ""}
        notes.append("fewer than 2 complete specimens or levels: no test")
    return {**f, "levels": " ".join(levels), "note": "; ".join(notes)}


def _wilcoxon_rows(wide: pd.DataFrame, levels: list[str], method: str, correction: str
                   ) -> list[dict[str, Any]]:
    """The pairwise signed-rank tests between levels, p adjusted within the property."""
    rows = []
    for ga, gb in combinations(levels, 2):
        pair = wide[[ga, gb]].dropna()
        w = wilcoxon_signed_rank(pair[ga], pair[gb], method)
        rows.append({"rate_a": ga, "rate_b": gb, **w,
                     "note": "" if w["n"] else "no non-zero paired difference: no test"})
    ps = [r["p"] for r in rows]
    finite = [i for i, p in enumerate(ps) if math.isfinite(p)]
    adj = adjust([ps[i] for i in finite], correction)
    for r in rows:
        r["p_unadjusted"], r["correction"] = r["p"], correction
    for i, p in zip(finite, adj, strict=True):
        rows[i]["p"] = float(p)
    return rows


def _mixed_row(d: pd.DataFrame, rate: str, vals: pd.Series) -> dict[str, Any]:
    """The mixed model log value ~ log rate of one property (or why there is none)."""
    rr = pd.to_numeric(d[rate], errors="coerce").to_numpy(float)
    vv = vals.to_numpy(float)
    ok = np.isfinite(rr) & (rr > 0) & np.isfinite(vv) & (vv > 0)
    subj = d["_subject"].to_numpy()[ok]
    n_sp = len(set(subj))
    base = {"n_specimens": n_sp, "n_observations": int(ok.sum()),
            "method": "MixedLM REML, random intercept per specimen, Wald 95 % interval"}
    dropped = int((np.isfinite(vv) & ~ok).sum())
    left = (f"{dropped} row(s) with a non-positive value or rate left out (a log "
            "needs them positive)") if dropped else ""
    if not (n_sp >= 3 and len(np.unique(np.round(np.log(rr[ok]), 6))) >= 2
            and ok.sum() > n_sp + 1):
        return {**base, "note": "needs 3 or more specimens, 2 or more rates and "
                                "repeated values per specimen: no model"}
    try:
        fitd = mixed_model(np.log(vv[ok]), np.log(rr[ok]), subj)
    except (np.linalg.LinAlgError, ValueError) as exc:
        return {**base, "note": f"the mixed model could not be fitted: {exc}"}
    fitd["note"] = "; ".join(x for x in (left, fitd["note"]) if x)
    return {**base, **fitd}


def repeated_statistics(df: pd.DataFrame, level: str, subject: str, properties: Sequence[str],
                        *, rate: str | None = "strain_rate_per_s", correction: str = "none",
                        table: str = "", wilcoxon_method: str = "auto"
                        ) -> tuple[pd.DataFrame, pd.DataFrame, pd.DataFrame]:
    """Friedman, pairwise Wilcoxon and the mixed model of a long table (module docstring).

    Parameters
    ----------
    df : DataFrame
        One row per specimen × level (a specimen with two rows at one level takes their
        mean, named in ``note``).
    level, subject : str
        Columns of the rate level (group) and of the specimen.
    properties : sequence of str
        Columns compared.
    rate : str, optional
        Column of each row's rate (1/s) for the mixed model (None, or non-positive rates:
        no mixed model).
    correction : {"none", "bonferroni", "holm"}
        Adjustment of the pairwise p values within each property.
    table : str
        Name of the source table, written in the ``table`` column.

    Returns
    -------
    friedman, wilcoxon, mixed_model : DataFrame
        Columns :data:`FRIEDMAN_COLUMNS`, :data:`WILCOXON_COLUMNS`, :data:`MIXED_COLUMNS`.
    """
    d = df.copy()
    d["_level"] = d[level].astype(str).str.strip()
    d["_subject"] = d[subject].astype(str).str.strip()
    d = d[d["_level"].ne("") & d["_subject"].ne("")]
    levels = _level_order(d["_level"].tolist())
    fr: list[dict[str, Any]] = []
    wx: list[dict[str, Any]] = []
    mm: list[dict[str, Any]] = []
    for prop in properties:
        vals = pd.to_numeric(d[prop], errors="coerce")
        wide, notes = _wide(d["_subject"], d["_level"], vals, levels)
        fr.append({"property": prop, **_friedman_row(wide, levels, notes), "table": table})
        wx.extend({"property": prop, **r, "table": table}
                  for r in _wilcoxon_rows(wide, levels, wilcoxon_method, correction))
        if rate is not None and rate in d.columns:
            mm.append({"property": prop, **_mixed_row(d, rate, vals), "table": table})
    return (pd.DataFrame(fr, columns=FRIEDMAN_COLUMNS),
            pd.DataFrame(wx, columns=WILCOXON_COLUMNS),
            pd.DataFrame(mm, columns=MIXED_COLUMNS))


def empty_tables() -> tuple[pd.DataFrame, pd.DataFrame, pd.DataFrame]:
    """The three repeated-measures tables with their columns and no rows."""
    return (pd.DataFrame(columns=FRIEDMAN_COLUMNS), pd.DataFrame(columns=WILCOXON_COLUMNS),
            pd.DataFrame(columns=MIXED_COLUMNS))


class RepeatedMeasuresError(LigfitError):
    """Independent-group tests asked of rows in which one specimen appears in several groups."""


def refuse_repeats(df: pd.DataFrame, group_by: str, source: Any = None) -> None:
    """Raise :class:`RepeatedMeasuresError` when a specimen (``subject``, else a repeated
    ``specimen``) appears in several groups of ``group_by``."""
    col = subject_column(df, group_by)
    reps = repeated_subjects(df, group_by, col) if col else {}
    if reps:
        where = f"{source}: " if source is not None else ""
        raise RepeatedMeasuresError(
            f"{where}{repeats_message(reps, str(col), group_by)}; analyze the study "
            "(ligfit analyze writes friedman.csv, wilcoxon.csv and mixed_model.csv for "
            "repeated specimens), or pass --independent if the rows really are independent")


def study_repeated(properties: pd.DataFrame, ramps: pd.DataFrame | None, group_by: str, *,
                   correction: str = "none"
                   ) -> tuple[pd.DataFrame, pd.DataFrame, pd.DataFrame, dict[str, list[str]],
                              list[str]]:
    """The repeated-measures tables of an analysis.

    From the sub-failure ramps of ``ramps.csv`` (levels :func:`rate_levels`, properties
    :func:`ramp_property_columns`) and, when a ``subject`` column names the specimen of
    several sheet rows in different groups, from ``properties.csv`` (levels: the grouping
    column; the mixed model on each row's ``strain_rate_per_s``).  Excluded rows are left
    out (the caller passes included rows).

    Returns
    -------
    friedman, wilcoxon, mixed_model : DataFrame
    repeats : dict
        Subject -> groups, for the subjects of ``properties.csv`` that repeat.
    notes : list of str
        What was compared, for the log and the report.
    """
    parts: list[tuple[pd.DataFrame, pd.DataFrame, pd.DataFrame]] = []
    notes: list[str] = []
    if ramps is not None and len(ramps):
        sub = ramps[ramps["rate_level"].astype(str).ne("")]
        if "excluded" in sub.columns:
            sub = sub[~sub["excluded"].astype(bool)]
        levels = _level_order(sub["rate_level"].astype(str).tolist())
        if len(levels) >= 2 and sub["specimen"].nunique() >= 2:
            parts.append(repeated_statistics(sub, "rate_level", "specimen",
                                             ramp_property_columns(sub), correction=correction,
                                             table="ramps.csv"))
            notes.append(f"repeated measures: {sub['specimen'].nunique()} specimens' "
                         f"sub-failure ramps at {len(levels)} rate levels "
                         f"({', '.join(levels)} 1/s): Friedman, Wilcoxon signed-rank and a "
                         "mixed model (friedman.csv, wilcoxon.csv, mixed_model.csv)")
    repeats = repeated_subjects(properties, group_by, "subject")
    if repeats:
        cols = [c for c in PROPERTY_COLUMNS if c in properties.columns
                and pd.to_numeric(properties[c], errors="coerce").notna().any()]
        parts.append(repeated_statistics(properties, group_by, "subject", cols,
                                         correction=correction, table="properties.csv"))
        notes.append(f"repeated measures: {len(repeats)} subject(s) appear in several "
                     f"{group_by} groups; properties.csv compared by Friedman, Wilcoxon "
                     "signed-rank and a mixed model, not by Kruskal-Wallis")
    if not parts:
        return (*empty_tables(), repeats, notes)
    fr, wx, mm = (pd.concat([p[i] for p in parts], ignore_index=True) for i in range(3))
    return fr, wx, mm, repeats, notes


def format_repeated(friedman_table: pd.DataFrame, mixed: pd.DataFrame | None) -> str:
    """Console lines of the repeated-measures tests: one per property and source table."""
    lines = ["Repeated measures (Friedman; mixed-model rate exponent, 95 % interval):"]
    mm = mixed.set_index(["table", "property"]) if mixed is not None and len(mixed) else None
    for _, r in friedman_table.iterrows():
        text = (f"  {r['property']} ({r['table']}, n = {r['n']}): chi2 {r['chi2']:.3f} "
                f"(df {r['df']}), p {r['p']:.3g} {r['method']}, Kendall's W "
                f"{r['kendall_w']:.3f}")
        key = (r["table"], r["property"])
        if mm is not None and key in mm.index and pd.notna(mm.loc[key, "rate_exponent"]):
            m = mm.loc[key]
            text += (f"; exponent {m['rate_exponent']:.4f} [{m['ci95_low']:.4f}, "
                     f"{m['ci95_high']:.4f}]")
        lines.append(text)
    return "\n".join(lines)


__all__ = ["DEFAULT_RAMP_STRAINS", "EXACT_FRIEDMAN_CELLS", "EXACT_WILCOXON_MAX_N",
           "FRIEDMAN_COLUMNS", "MIXED_COLUMNS", "RAMP_PROPERTIES", "RATE_LEVEL_FACTOR",
           "RepeatedMeasuresError", "TOP_FRACTION", "TOP_GRID_POINTS", "WILCOXON_COLUMNS",
           "empty_tables", "force_column", "format_repeated", "friedman", "friedman_exact_p",
           "friedman_null_table", "mixed_model", "ramp_properties", "ramp_property_columns",
           "ramp_table", "rate_levels", "refuse_repeats", "repeated_statistics",
           "repeated_subjects", "repeats_message", "signed_rank_exact_p", "study_repeated",
           "subject_column", "wilcoxon_signed_rank"]
