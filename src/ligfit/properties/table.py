"""Per-specimen structural and material properties of a study (ligfit/docs/model.md,
"Properties"): each specimen's curve analysed (:func:`analyze_specimen`, by
:func:`ligfit.properties.curve_analysis.analyze_curve`, whose docstring gives the method), what its
protocol changes (:func:`protocol_analysis`), the study-level checks (geometry outliers) and
the per-specimen table (:func:`properties_table`, ``properties.csv``).

The analysis of one curve lives in :mod:`ligfit.properties.curve_analysis`.
"""

from __future__ import annotations

import os
import warnings
from dataclasses import replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import pandas as pd

from ..core.errors import AnalysisError
from ..core.progress import terminal

# moved to ligfit.core.settings (every setting record lives there); re-exported for old imports
from ..core.settings import AnalysisSettings
from ..io.segments import (
    is_failure_test,
    protocol_of,
    record_protocol,
    specimen_ramps,
)
from .curve_analysis import analyze_curve
from .points import ForceSpikeWarning, NoFailureDropWarning
from .protocols import COLUMNS_BY_PROTOCOL, TOP_BAND, protocol_values, top_of_ramp

if TYPE_CHECKING:  # annotations only (issue 38: the import chain)
    from ..io.specimen import Specimen
    from ..io.study import Study
    from .curve_analysis import CurveAnalysis

#: Properties of the failure point: not reported for relaxation or cyclic records.
FAILURE_COLUMNS = ("failure_force_N", "failure_elongation_mm", "energy_to_failure_Nmm",
                   "failure_stress_MPa", "failure_strain", "strain_energy_density_mJ_per_mm3")


def specimen_warnings(table: pd.DataFrame) -> list[str]:
    """One line per specimen with a plausibility or protocol warning (for stderr and reports)."""
    out = []
    for sid, w in zip(table["specimen"], table["warnings"], strict=True):
        items = [x for x in str(w).split("; ") if x.startswith("implausible")
                 or "not a failure test" in x or "disagree" in x or "set-point" in x]
        if items:
            out.append(f"specimen {sid}: " + "; ".join(items))
    return out


def analyze_specimen(spec: Specimen, settings: AnalysisSettings | None = None) -> CurveAnalysis:
    """:func:`analyze_curve` for one specimen of a study.

    A ``ramps`` record (sheet column ``protocol``) is split into its ramps
    (:func:`ligfit.io.segments.split_ramps`) and analysed on the final ramp only; the
    indices of the result still refer to the whole record.  A ``relaxation`` record is analysed as
    recorded, but :func:`properties_table` reports no failure properties for it (NaN); the
    fit uses its whole history.
    """
    name = f"{spec.curve.source} (specimen {spec.id})"
    proto = protocol_of(spec)
    x, F = spec.curve.elongation_mm, spec.curve.force_N
    s = settings or AnalysisSettings()
    local = spec.curve.local_strain if s.strain_source == "local" else None
    start = 0
    note: tuple[str, ...] = ()
    if proto == "ramps":
        ramps = specimen_ramps(spec)
        last = ramps[-1]
        start = last.start
        x, F = x[last.samples], F[last.samples]
        local = local[last.samples] if local is not None else None
        note = (f"multi-ramp record: {len(ramps)} ramps; failure properties from the final "
                f"ramp (samples {last.start}-{last.stop - 1}, "
                f"{last.strain_rate_per_s:.3g} 1/s)",)
        if not last.to_failure:
            note += ("the final ramp does not end in failure (it unloads or stops): its "
                     "'failure' values are those of its peak, not of a rupture",)
    try:
        # manual zero/failure are on the recorded axis, like the (sliced) samples
        a = analyze_curve(x, F, spec.length_mm, spec.area_mm2, settings, spec.linear_range_mm,
                          name=name, failure_test=is_failure_test(spec), zero_mm=spec.zero_mm,
                          failure_mm=spec.failure_mm, local_strain=local)
    except AnalysisError:
        raise
    except (ValueError, IndexError) as exc:  # pragma: no cover - defensive
        raise AnalysisError(f"{name}: {exc}") from None
    if proto == "relaxation":
        note += ("relaxation record: no failure properties (the ramp's stiffness and modulus "
                 "are kept); fitted along its whole history",)
    a = protocol_analysis(spec, a)
    note += tuple(vendor_checks(spec, a, s))
    if start or note:
        a = replace(a, zero_index=a.zero_index + start, failure_index=a.failure_index + start,
                    warnings=a.warnings + note)
    return a


#: ligfit's value and the testing software's own (its header) further apart than this
#: (relative) are named in a warning.
VENDOR_TOLERANCE = 0.01


def vendor_checks(spec: Specimen, a: CurveAnalysis, s: AnalysisSettings) -> list[str]:
    """A warning for each property whose value differs by more than
    :data:`VENDOR_TOLERANCE` from the result the testing software wrote in the export's
    header (:attr:`ligfit.io.curve.Curve.vendor_results`), on the same definition.

    Failure force and stress are compared for failure tests; the failure strain when it
    comes from the local strain (the vendor's strain at tensile strength is the
    extensometer's as recorded; its crosshead strain starts at the test start, not at the
    load-bearing zero); the modulus when it is taken over a strain window
    (``modulus_strain_window``, the vendor's definition), not over the linear region.
    """
    vendor = spec.curve.vendor_results
    if not vendor:
        return []
    same = {"failure_force_N": is_failure_test(spec),
            "failure_stress_MPa": is_failure_test(spec),
            "failure_strain": is_failure_test(spec) and a.failure_strain_source == "local",
            "youngs_modulus_MPa": s.modulus_strain_window is not None}
    out = []
    for prop, (value, key) in vendor.items():
        ours = float(getattr(a, prop))
        if not same.get(prop) or not value or not np.isfinite(ours):
            continue
        rel = ours / value - 1.0
        if abs(rel) > VENDOR_TOLERANCE:
            out.append(f"{prop} {ours:.6g} and the export's own '{key}' {value:.6g} disagree "
                       f"by {rel:+.1%} (more than {VENDOR_TOLERANCE:.0%}): check the geometry "
                       "(length_mm, area_mm2), the channel and the definition (failure "
                       "point, strain window)")
    return out


def protocol_analysis(spec: Specimen, a: CurveAnalysis) -> CurveAnalysis:
    """What a record's protocol changes in its curve analysis (:mod:`ligfit.properties.protocols`).

    Not a failure test: the "no failure drop" note goes (there was no failure to drop
    from).  ``subfailure`` without a manual linear region: stiffness and modulus are fitted
    over the top of the loading ramp (force 80-100 % of the peak), and the method says so.
    """
    rp = record_protocol(spec)
    if rp.failure_test:
        return a
    kept = tuple(w for w in a.warnings if not w.startswith("no failure drop"))
    # the notes on the protocol's own values (a Prony fit, a cycle) reach every check
    kept += tuple(protocol_row(spec, a, rp.name)[1])
    a = replace(a, warnings=kept)
    if rp.name != "subfailure" or spec.linear_range_mm is not None:
        return a
    x = np.asarray(spec.curve.elongation_mm, float)[a.zero_index: a.failure_index + 1]
    F = np.asarray(spec.curve.force_N, float)[a.zero_index: a.failure_index + 1]
    top = top_of_ramp(x - a.zero_offset_mm, F)
    if top is None:
        return replace(a, warnings=a.warnings + (
            "subfailure record: fewer than 3 samples in the top of the loading ramp; the "
            "stiffness is that of the force band",))
    i, j, k, c, r2 = top
    lo, hi = TOP_BAND
    return replace(
        a, stiffness_N_per_mm=k, youngs_modulus_MPa=k * spec.length_mm / spec.area_mm2,
        linear_start_mm=float(x[i] - a.zero_offset_mm),
        linear_end_mm=float(x[j] - a.zero_offset_mm), linear_r2=r2, linear_intercept_N=c,
        linear_method=f"top of the loading ramp (force {lo:.0%}-{hi:.0%} of the peak)",
        toe_end_mm=float("nan"), yield_elongation_mm=float(a.failure_elongation_mm),
        yield_force_N=float(a.failure_force_N),
        warnings=a.warnings + (
            f"subfailure record (test stopped at {a.failure_force_N:.4g} N, before failure): "
            "no failure properties; stiffness and modulus over the top of the loading ramp "
            f"(force {lo:.0%}-{hi:.0%} of the peak), the region the test reached, not a "
            "linear region past the toe",))


def study_settings(study: Study, **overrides: Any) -> AnalysisSettings:
    """Analysis settings of a study's manifest, with keyword overrides."""
    base = AnalysisSettings.from_mapping(dict(study.analysis))
    return base.replace(**overrides) if overrides else base


def analyze_study(study: Study, settings: AnalysisSettings | None = None,
                  progress: bool = False) -> list[CurveAnalysis]:
    """Analyse every specimen of a study, in order."""
    s = settings or study_settings(study)
    it: Any = study.specimens
    if progress and len(study) > 1 and terminal():
        from tqdm import tqdm

        it = tqdm(it, desc="analysing curves", unit="specimen", leave=False, disable=None)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", NoFailureDropWarning)
        warnings.simplefilter("ignore", ForceSpikeWarning)  # both are in the warnings column
        res = [analyze_specimen(sp, s) for sp in it]
    return [replace(a, warnings=a.warnings + tuple(w)) if w else a
            for a, w in zip(res, geometry_outliers(study), strict=True)]


def ratio_words(value: float, reference: float) -> str:
    """'9.09 times' or '1/100 of' (to be followed by the reference): how far off a value is."""
    r = value / reference if value > reference else reference / value
    n = f"{r:,.0f}" if r >= 100 else f"{r:.3g}"
    return f"{n} times" if value > reference else f"1/{n} of"


def geometry_off(what: str, value: float, reference: float, unit: str, against: str
                 ) -> str | None:
    """A note when ``value`` is more than :data:`GEOMETRY_OUTLIER_FACTOR` times larger or
    smaller than ``reference`` (``against`` names it), else None: the unit slip it likely
    is (cm² for mm², m for mm) or a misplaced decimal point."""
    f = GEOMETRY_OUTLIER_FACTOR
    if not reference > 0 or reference / f <= value <= reference * f:
        return None
    slip = "cm² typed as mm²" if unit == "mm²" else "m typed as mm"
    return (f"{what} {value:g} {unit} is {ratio_words(value, reference)} {against} "
            f"({reference:.4g} {unit}): {slip} or a misplaced decimal point?")


def geometry_outliers(study: Study) -> list[list[str]]:
    """Per specimen, a warning when its area or resting length is more than
    :data:`GEOMETRY_OUTLIER_FACTOR` times larger or smaller than the median of the study's
    included specimens (three or more): cm² entered as mm², a decimal point in the wrong
    place, metres for millimetres.  Stress, strain, modulus and energy density of such a
    specimen are off by the same factor, and no per-curve bound catches a factor of 10
    (an ACL's failure stress of 3 MPa or 30 MPa are both plausible)."""
    kept = [sp for sp in study.specimens if not sp.excluded]
    out: list[list[str]] = [[] for _ in study.specimens]
    if len(kept) < 3:
        return out
    for attr, what, unit in (("area_mm2", "cross-sectional area", "mm²"),
                             ("length_mm", "resting length", "mm")):
        med = float(np.median([getattr(sp, attr) for sp in kept]))
        for k, sp in enumerate(study.specimens):
            note = geometry_off(f"implausible {attr}:", float(getattr(sp, attr)), med, unit,
                                f"the study's median {what}")
            if note:
                out[k].append(f"{note} Stress, strain, modulus and energy density follow it")
    return out


#: A specimen whose area or length differs from the study's median by more than this factor
#: is flagged (cm² entered as mm², a misplaced decimal point, m for mm).
GEOMETRY_OUTLIER_FACTOR = 4.0


def curve_path(curve_source: str, study_source: str) -> str:
    """The ``file`` column: the curve's path relative to the study file's folder, '/'-separated.

    One rule, whatever folder ligfit ran in or how the study path was typed; absolute only
    when the study has no file (built in Python) or the curve is on another drive.
    """
    if not curve_source:
        return ""
    curve = Path(curve_source).resolve()
    if not study_source:
        return curve.as_posix()
    try:
        return Path(os.path.relpath(curve, Path(study_source).resolve().parent)).as_posix()
    except ValueError:  # another drive (Windows)
        return curve.as_posix()


def curve_notes(sp: Any) -> tuple[str, ...]:
    """The import notes of a specimen's curve as every output shows them.

    A protocol the sheet declares overrides the detected one: a record detected as "not a
    failure test" but declared ``ramp``/``ramps`` keeps its note, re-worded to say that
    failure properties are reported (one wording for properties.csv, the report's Checks,
    the console and the QA figures).
    """
    notes = tuple(sp.curve.notes)
    rp = record_protocol(sp)
    if rp.disagrees:
        what = ("failure properties are reported" if rp.failure_test else
                "no failure properties are reported")
        fit = {"relaxation": "the fit reads it as a relaxation history",
               "ramps": "the fit reads one curve per ramp"}.get(
            rp.name, "the fit reads its loading ramp")
        notes += (f"the sheet's protocol '{rp.name}' and the record disagree: it was "
                  f"detected as '{rp.detected}' ({rp.reason}); '{rp.name}' is used: {what} "
                  f"and {fit}: check the protocol column",)
    if is_failure_test(sp):
        notes = tuple(n if "not a failure test" not in n else
                      n.split(":")[0] + f" (detected; the sheet declares protocol "
                      f"'{rp.name}', so failure properties are reported)"
                      for n in notes)
    return notes


def analysis_notes(sp: Any, a: CurveAnalysis) -> list[str]:
    """A specimen's warnings as the console, the report's Checks and its QA figure list
    them: its analysis's, its curve's import notes (:func:`curve_notes`) and the values set
    by hand."""
    notes = list(a.warnings) + list(curve_notes(sp))
    if sp.overridden:
        notes.append("manual values: " + ", ".join(sp.overridden))
    return notes


def properties_table(study: Study, settings: AnalysisSettings | None = None,
                     progress: bool = False,
                     analyses: list[CurveAnalysis] | None = None) -> pd.DataFrame:
    """One row per specimen: id, group, rupture site, the eight properties and the regions.

    Extra metadata columns of the sheet are kept.  Excluded specimens are analysed and listed
    like the others, with ``excluded`` True and their ``exclude_reason``; ``overridden`` names
    the values an overrides file set (space-separated, empty when none).
    """
    res = analyses if analyses is not None else analyze_study(study, settings, progress)
    rows = []
    for sp, a in zip(study.specimens, res, strict=True):
        row: dict[str, Any] = {"specimen": sp.id}
        if study.group_column != "strain_rate_per_s":
            row[study.group_column] = sp.group
        row["strain_rate_per_s"] = sp.strain_rate_per_s
        row["rupture_site"] = sp.rupture_site
        row.update(a.properties())
        rp = record_protocol(sp)
        if not rp.failure_test:  # not failure properties
            for k in FAILURE_COLUMNS:
                row[k] = float("nan")
        extra = protocol_row(sp, a, rp.name)
        row.update({
            "linear_start_mm": a.linear_start_mm, "linear_end_mm": a.linear_end_mm,
            "linear_r2": a.linear_r2, "linear_method": a.linear_method,
            "toe_end_mm": a.toe_end_mm, "yield_elongation_mm": a.yield_elongation_mm,
            "yield_force_N": a.yield_force_N, "yield_method": a.yield_method,
            "yield_strain": a.yield_strain, "strain_source": a.strain_source,
            "failure_strain_source": a.failure_strain_source,
            "modulus_method": a.modulus_method,
            "length_mm": sp.length_mm,
            "area_mm2": sp.area_mm2, "crosshead_mm_per_s": sp.crosshead_mm_per_s,
            "file": curve_path(sp.curve.source, study.source), "reader": sp.curve.reader,
            "protocol": rp.name, "protocol_source": rp.evidence,
            "geometry_source": sp.geometry_source,
        })
        row.update(extra[0])
        row.update(dict(sp.metadata))
        row["protocol"] = rp.name  # the sheet's cell as read (empty: detected)
        notes = curve_notes(sp)
        row["excluded"] = sp.excluded
        row["exclude_reason"] = sp.exclude_reason
        row["overridden"] = " ".join(sp.overridden)
        row["warnings"] = "; ".join(a.warnings + notes)  # extra[1] is in a.warnings
        rows.append(row)
    vendor = sorted({k for sp in study.specimens for k in sp.curve.vendor_results})
    for row, sp in zip(rows, study.specimens, strict=True):
        for k in vendor:  # the testing software's own results, beside ligfit's
            got = sp.curve.vendor_results.get(k)
            row[f"vendor_{k}"] = got[0] if got else float("nan")
    df = pd.DataFrame(rows)
    for name, cols in COLUMNS_BY_PROTOCOL.items():  # a protocol's columns, when it is there
        if (df["protocol"] == name).any():
            for c in cols:
                if c not in df.columns:
                    df[c] = float("nan")
    return df


def protocol_row(sp: Specimen, a: CurveAnalysis, name: str) -> tuple[dict[str, float],
                                                                      list[str]]:
    """The columns a specimen's protocol adds to properties.csv, and notes on them
    (:func:`ligfit.properties.protocols.protocol_values`)."""
    c = sp.curve
    if name in ("failure", "ramps") or len(c.force_N) < 5:  # (an unreadable placeholder)
        return {}, []
    peaks = c.protocol.peaks if c.protocol is not None else ()
    try:
        return protocol_values(name, c.time_s, np.asarray(c.elongation_mm, float),
                               np.asarray(c.force_N, float), a, sp.length_mm, tuple(peaks))
    except (ValueError, np.linalg.LinAlgError) as exc:
        return {}, [f"{name} properties could not be computed for specimen {sp.id}: {exc}"]
