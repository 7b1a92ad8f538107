"""Per-specimen structural and material properties (ligfit/docs/model.md, "Properties").

The analysis of one curve is deterministic and vectorised (no per-sample Python
loops):

1. **Failure point** — the force peak before the first drop of more than
   ``drop_fraction`` (default 20 %) below the running maximum, counted once the
   running maximum exceeds 10 % of the curve's peak, that the force never climbs back
   from (a recovered drop — noise in a small specimen's toe, a partial rupture — is
   named in the warnings, not taken).  No such drop: the maximum force, with a warning.
2. **Load-bearing zero** — the last upward crossing, before the failure point, of
   ``zero_force_N`` (if set) or ``zero_force_fraction`` × failure force (default
   1 %), interpolated between samples.  Earlier points are discarded and
   elongation is measured from there (as in Marieswaran et al. 2021).
3. **Linear region** — ``linear_method="force-band"`` (default): least-squares
   line through the loading samples between ``force_band`` = (0.2, 0.8) of the
   failure force; ``"max-slope"``: the stiffest least-squares window of width
   ``window_fraction`` × failure elongation (as testing software's automatic
   modulus); or a manual elongation range per specimen.  Start, end, slope and R²
   are reported.
4. **Toe end** = start of the linear region; **yield** = first point after the
   linear region where force falls more than ``yield_tolerance`` (5 %) below the
   linear fit, else the failure point (``yield_method = "tolerance"``, the default); or,
   with ``yield_method = "offset"``, the offset yield of materials-testing software: the
   first intersection, from the end of the linear region on, of the curve with the linear
   fit shifted right by ``yield_offset`` × L0 (strain, default 0.002), interpolated
   linearly between the two samples that straddle it (none: the failure point, with a note).
5. Energy to failure = trapezoidal area from the zero to the failure point;
   σ = F/A, ε = ΔL/L0, E = k·L0/A (same region in stress–strain), u = W/(A·L0).

6. **Plausibility** (warnings, never errors): values a soft-tissue test cannot
   have are flagged with their likely cause — failure strain outside
   ``plausible_failure_strain`` (0.005–3, i.e. 0.5–300 %: elongation in m
   labelled mm?), Young's modulus outside ``plausible_modulus_MPa`` (0.1–10 000)
   or failure stress outside ``plausible_failure_stress_MPa`` (0.01–500: force
   in kN labelled N? area in cm²?), a linear-region R² below ``min_linear_r2`` (0.9), and a
   failure point within the first ``early_failure_fraction`` (2 %) of the record
   (grip slip?).  Each message starts with "implausible".

Optional smoothing (``smoothing_points``, a centred moving average) is used only
to locate the regions; peak, energy and slope come from the raw samples, so
smoothing never moves the peak.
"""

from __future__ import annotations

import os
import warnings
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from .errors import AnalysisError
from .io.study import Specimen, Study
from .progress import terminal
from .protocol_properties import COLUMNS_BY_PROTOCOL, TOP_BAND, protocol_values, top_of_ramp
from .segments import (
    is_failure_test,
    protocol_of,
    record_protocol,
    specimen_ramps,
)

# moved to ligfit.settings (every setting record lives there); re-exported for old imports
from .settings import AnalysisSettings

PROPERTY_COLUMNS = (
    "failure_force_N", "failure_elongation_mm", "stiffness_N_per_mm", "energy_to_failure_Nmm",
    "failure_stress_MPa", "failure_strain", "youngs_modulus_MPa",
    "strain_energy_density_mJ_per_mm3",
)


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


class NoFailureDropWarning(UserWarning):
    """The curve has no drop after its peak; failure was taken at the maximum force."""


@dataclass(frozen=True)
class CurveAnalysis:
    """Result of analysing one force-elongation curve.

    Elongations are from the load-bearing zero (``zero_offset_mm`` is that zero in
    the export's own coordinate).
    """

    failure_force_N: float
    failure_elongation_mm: float
    stiffness_N_per_mm: float
    energy_to_failure_Nmm: float
    failure_stress_MPa: float
    failure_strain: float
    youngs_modulus_MPa: float
    strain_energy_density_mJ_per_mm3: float
    linear_start_mm: float
    linear_end_mm: float
    linear_r2: float
    linear_method: str
    toe_end_mm: float
    yield_elongation_mm: float
    yield_force_N: float
    zero_offset_mm: float
    zero_index: int
    failure_index: int
    has_failure_drop: bool
    warnings: tuple[str, ...] = field(default=())
    #: intercept of the linear-region line F = k·ΔL + c, ΔL from the load-bearing zero (N)
    linear_intercept_N: float = float("nan")
    #: how the yield point was found: ``tolerance 5%`` or ``offset 0.002``
    yield_method: str = "tolerance"
    #: elongation shift of the offset-yield line (mm; 0 for the tolerance method)
    yield_offset_mm: float = 0.0

    def properties(self) -> dict[str, float]:
        """The eight properties of ligfit/docs/model.md."""
        return {k: getattr(self, k) for k in PROPERTY_COLUMNS}

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["warnings"] = "; ".join(self.warnings)
        return d


def _ols(x: np.ndarray, y: np.ndarray) -> tuple[float, float, float]:
    xm, ym = x.mean(), y.mean()
    dx, dy = x - xm, y - ym
    sxx = float(dx @ dx)
    if sxx <= 0:
        raise AnalysisError("the linear region has no elongation span; widen it")
    slope = float(dx @ dy) / sxx
    resid = dy - slope * dx
    syy = float(dy @ dy)
    r2 = 1.0 - float(resid @ resid) / syy if syy > 0 else 1.0
    return slope, ym - slope * xm, r2


def _smooth(y: np.ndarray, n: int) -> np.ndarray:
    if n <= 1:
        return y
    from scipy.ndimage import uniform_filter1d

    return uniform_filter1d(y, size=int(n), mode="nearest")


def _max_slope_window(x: np.ndarray, y: np.ndarray, width: float) -> tuple[int, int]:
    """Start and end index of the stiffest least-squares window of elongation ``width``."""
    n = len(x)
    xref = x - x[0]
    c1 = np.concatenate([[0.0], np.cumsum(xref)])
    c2 = np.concatenate([[0.0], np.cumsum(xref * xref)])
    cy = np.concatenate([[0.0], np.cumsum(y)])
    cxy = np.concatenate([[0.0], np.cumsum(xref * y)])
    xmono = np.maximum.accumulate(x)
    i = np.arange(n)
    j = np.searchsorted(xmono, x + width, side="right")  # exclusive end
    valid = (x + width <= xmono[-1] + 1e-12) & (j - i >= 3)
    if not valid.any():
        raise AnalysisError("the max-slope window is wider than the loading curve; "
                            "lower window_fraction")
    i, j = i[valid], j[valid]
    m = (j - i).astype(float)
    sx, sxx = c1[j] - c1[i], c2[j] - c2[i]
    sy, sxy = cy[j] - cy[i], cxy[j] - cxy[i]
    den = m * sxx - sx * sx
    with np.errstate(divide="ignore", invalid="ignore"):
        slope = np.where(den > 0, (m * sxy - sx * sy) / den, -np.inf)
    k = int(np.argmax(slope))
    return int(i[k]), int(j[k]) - 1


def plausibility_warnings(a: CurveAnalysis, n_points: int,
                          settings: AnalysisSettings | None = None,
                          failure_test: bool = True) -> list[str]:
    """Messages for values a soft-tissue tensile test cannot have (see the module docstring).

    Parameters
    ----------
    a : CurveAnalysis
    n_points : int
        Samples in the whole record (for the early-failure check).
    settings : AnalysisSettings, optional
        Thresholds (``plausible_*``, ``min_linear_r2``, ``early_failure_fraction``).
    failure_test : bool
        False for relaxation or cyclic records: failure checks are skipped.
    """
    s = settings or AnalysisSettings()
    out: list[str] = []
    lo, hi = s.plausible_failure_strain
    if failure_test and not lo <= a.failure_strain <= hi:
        cause = ("elongation in m labelled mm? (or length_mm too large)"
                 if a.failure_strain < lo else
                 "elongation in µm labelled mm? (or length_mm too small)")
        out.append(f"implausible failure strain {a.failure_strain:.3g} ({a.failure_strain:.2%}; "
                   f"expected {lo:.1%}-{hi:.0%}): {cause}")
    lo, hi = s.plausible_modulus_MPa
    if not lo <= a.youngs_modulus_MPa <= hi:
        cause = ("force in kN labelled N? (or area_mm2 too large, length_mm in m)"
                 if a.youngs_modulus_MPa < lo else
                 "elongation in m labelled mm? (or force in N labelled kN, area_mm2 too small)")
        out.append(f"implausible Young's modulus {a.youngs_modulus_MPa:.4g} MPa (expected "
                   f"{lo:g}-{hi:g} MPa): {cause}")
    lo, hi = s.plausible_failure_stress_MPa
    if failure_test and not lo <= a.failure_stress_MPa <= hi:
        cause = ("force in kN labelled N? (or area_mm2 too large)"
                 if a.failure_stress_MPa < lo else
                 "force in N labelled kN? (or area_mm2 too small: cm² entered as mm²?)")
        out.append(f"implausible failure stress {a.failure_stress_MPa:.4g} MPa (expected "
                   f"{lo:g}-{hi:g} MPa): {cause}")
    if a.linear_r2 < s.min_linear_r2:
        out.append(f"implausible linear region: R² = {a.linear_r2:.3f} < {s.min_linear_r2:g} "
                   f"({a.linear_method}); noisy record, wrong channel, or set the region by "
                   "hand (linear_start_mm, linear_end_mm)")
    if failure_test and a.failure_index < s.early_failure_fraction * n_points:
        out.append(f"implausible early failure: the failure point is sample {a.failure_index} of "
                   f"{n_points} (within the first {s.early_failure_fraction:.0%} of the record): "
                   "grip slip?")
    return out


def _refuse_spike(F: np.ndarray, Ff: float, name: str) -> None:
    """Refuse a failure force that only a few samples reach while every other sample stays
    below a fifth of it: a spike or an overflow value in the export (1e9 N, 99999), not a
    loading curve, whose samples climb continuously through half the peak."""
    high = F >= 0.5 * Ff
    n_high = int(np.count_nonzero(high))
    if n_high >= 20:
        return
    below = max(float(np.max(F, where=~high, initial=-np.inf)), 0.0)
    if below < 0.2 * Ff:
        rows = np.flatnonzero(high) + 1
        where = f"sample {rows[0]}" if n_high == 1 else f"samples {rows[0]}-{rows[-1]}"
        raise AnalysisError(f"{name}: the peak force {Ff:.6g} N is reached by {n_high} "
                            f"sample{'s' if n_high > 1 else ''} only ({where} of the curve) while "
                            "every other "
                            f"stays below {below:.4g} N: a spike or an overflow value in the "
                            "export, not a loading curve; remove those rows (or set failure_mm "
                            "in the overrides)")


#: a run of at most this many samples below the zero threshold, after the force has carried
#: load (:data:`HELD_SAMPLES` samples above it, reaching :data:`HELD_FACTOR` × the
#: threshold), is a signal dropout: it does not move the load-bearing zero
DROPOUT_SAMPLES = 3
HELD_SAMPLES = 5
HELD_FACTOR = 3.0


def _held_crossing(below: np.ndarray, x: np.ndarray, F: np.ndarray, thr: float
                   ) -> tuple[int | None, list[str]]:
    """The last sample before the load-bearing zero: the end of the last run of samples
    below ``thr`` (up to the failure point) that is not a dropout.

    A dropout is a run of at most :data:`DROPOUT_SAMPLES` samples after the force held above
    the threshold (:data:`HELD_SAMPLES` samples, peaking above :data:`HELD_FACTOR` × thr);
    it is skipped and named.  A longer run after such a held load moves the zero past it,
    and is named too.  None: every run below is a dropout (the curve starts loaded).
    """
    d = np.diff(below.astype(np.int8))
    starts = np.flatnonzero(d == 1) + 1
    ends = np.flatnonzero(d == -1)  # below[-1] (the failure point) is False: every run ends
    if below[0]:
        starts = np.concatenate(([0], starts))
    notes: list[str] = []
    skipped: list[str] = []
    for k in range(len(starts) - 1, -1, -1):
        a, b = int(starts[k]), int(ends[k])
        held_from = int(ends[k - 1]) + 1 if k else 0
        held = a - held_from >= HELD_SAMPLES and a > 0 and \
            float(F[held_from:a].max()) >= HELD_FACTOR * thr
        if held and b - a + 1 <= DROPOUT_SAMPLES:
            skipped.append(f"{b - a + 1} sample(s) at {float(x[a]):.4g} mm (recorded axis, "
                           f"{float(F[a:b + 1].min()):.4g} N)")
            continue
        if held:
            notes.append(f"the force fell below the zero threshold ({thr:.4g} N) for {b - a + 1} "
                         f"samples at {float(x[a]):.4g}-{float(x[b]):.4g} mm (recorded axis) after "
                         f"carrying up to {float(F[held_from:a].max()):.4g} N: the load-bearing "
                         "zero is placed after it; if that was a signal dropout or a grip slip, "
                         "set zero_mm by hand (overrides)")
        if skipped:
            notes.append("signal dropout(s) below the zero threshold inside the loading ramp "
                         f"ignored for the load-bearing zero: {'; '.join(skipped)}")
        return b, notes
    if skipped:
        notes.append("signal dropout(s) below the zero threshold inside the loading ramp "
                     f"ignored for the load-bearing zero: {'; '.join(skipped)}")
    return None, notes


def analyze_curve(elongation_mm: np.ndarray, force_N: np.ndarray, length_mm: float,
                  area_mm2: float, settings: AnalysisSettings | None = None,
                  linear_range_mm: tuple[float, float] | None = None,
                  name: str = "curve", failure_test: bool = True,
                  zero_mm: float | None = None, failure_mm: float | None = None
                  ) -> CurveAnalysis:
    """Find zero, failure, linear region, toe end and yield; compute the properties
    (ligfit/docs/model.md).

    Parameters
    ----------
    elongation_mm, force_N : array_like
        The recorded curve (any elongation offset; tension positive).
    length_mm : float
        Resting length L0 (mm).
    area_mm2 : float
        Cross-sectional area A (mm²).
    settings : AnalysisSettings, optional
    linear_range_mm : (float, float), optional
        Manual linear region, elongation from the load-bearing zero (mm).
    name : str
        Used in messages.
    failure_test : bool
        False for a relaxation or cyclic record (no failure plausibility checks).
    zero_mm : float, optional
        Manual load-bearing zero on the recorded elongation axis (mm): elongation is
        measured from there, the force at it interpolated between samples.
    failure_mm : float, optional
        Manual failure point on the recorded elongation axis (mm): the sample nearest to
        it is the failure point.

    Returns
    -------
    CurveAnalysis
    """
    s = settings or AnalysisSettings()
    x = np.asarray(elongation_mm, dtype=float)
    F = np.asarray(force_N, dtype=float)
    notes: list[str] = []
    peak = float(F.max()) if F.size else 0.0
    if F.size < 10 or not peak > 0:
        raise AnalysisError(f"{name}: no positive force in the curve; check the force column "
                            "and the sign setting")
    if np.ptp(F) < CONSTANT_FORCE_FRACTION * peak:
        raise AnalysisError(f"{name}: the force never rises (it stays between {F.min():g} and "
                            f"{peak:g} N over the whole record), so there is no loading curve; "
                            "check that the force column is the load-cell channel")
    cm = np.maximum.accumulate(F)
    drop = (cm >= 0.1 * peak) & (F < (1.0 - s.drop_fraction) * cm)
    # a drop the force later climbs back above (noise in a toe region, a partial rupture)
    # is not the failure: the failure drop is the first one after which the force never
    # again exceeds its running maximum
    recovered = np.maximum.accumulate(F[::-1])[::-1] > cm
    kept = drop & ~recovered
    first_any = int(np.argmax(drop)) if drop.any() else -1
    first = int(np.argmax(kept)) if kept.any() else -1
    recovered_from_N = float(cm[first_any]) if 0 <= first_any != first else 0.0
    del cm, drop, recovered, kept  # memory: n-sized temporaries (80 MB each at 10 M samples)
    has_drop = first >= 0
    i_fail = int(np.argmax(F[:first])) if has_drop else int(np.argmax(F))
    if recovered_from_N and failure_mm is None and failure_test:
        notes.append(f"a drop of more than {s.drop_fraction:.0%} from {recovered_from_N:.4g} N at "
                     f"{float(x[first_any]):.4g} mm (recorded axis) was followed by higher "
                     f"forces: not taken as the failure (noise, or a partial rupture); check "
                     "the QA figure, or set failure_mm by hand")
    if failure_mm is not None:
        i_fail = int(np.argmin(np.abs(x - failure_mm)))
        if abs(float(x[i_fail]) - failure_mm) > 0.05 * (np.ptp(x) or 1.0):
            raise AnalysisError(f"{name}: the manual failure point {failure_mm:g} mm is off the "
                                f"recorded elongation range {x.min():g}–{x.max():g} mm; fix "
                                "failure_mm in the overrides")
        notes.append(f"failure point set by hand at {float(x[i_fail]):.3f} mm (recorded axis)")
        if float(F[i_fail]) < 0.5 * peak:
            notes.append(f"implausible manual failure point: its force {float(F[i_fail]):.4g} N "
                         f"is {float(F[i_fail]) / peak:.0%} of the curve's peak {peak:.4g} N; "
                         "check failure_mm (on the recorded elongation axis)")
        has_drop = True
    elif not has_drop:
        notes.append("no failure drop: failure taken at the maximum force")
        warnings.warn(f"{name}: no failure drop larger than {s.drop_fraction:.0%}; failure "
                      "taken at the maximum force", NoFailureDropWarning, stacklevel=2)
    Ff = float(F[i_fail])
    if failure_mm is None:
        _refuse_spike(F, Ff, name)
    if failure_mm is not None and not Ff > 0:
        raise AnalysisError(f"{name}: the force at the manual failure point "
                            f"{float(x[i_fail]):g} mm is {Ff:.4g} N: the specimen carries no "
                            "load there; fix failure_mm in the overrides (on the recorded "
                            "elongation axis)")
    thr = s.zero_force_N if s.zero_force_N is not None else s.zero_force_fraction * Ff
    if thr >= Ff:
        raise AnalysisError(f"{name}: zero_force_N ({thr:g} N) is not below the failure force "
                            f"({Ff:g} N); lower it")
    below = F[: i_fail + 1] < thr  # the last such sample, without an index array of all
    j_zero = None
    if zero_mm is None and below.any():
        j_zero, zero_notes = _held_crossing(below, x, F, thr)
        notes.extend(zero_notes)
    if zero_mm is not None:
        if not float(np.min(x)) <= zero_mm <= float(np.max(x)):
            raise AnalysisError(f"{name}: the manual zero {zero_mm:g} mm is off the recorded "
                                f"elongation range {float(np.min(x)):g}-{float(np.max(x)):g} mm; "
                                "fix zero_mm in the overrides (on the recorded axis)")
        if linear_range_mm is not None:
            notes.append(f"the manual linear region {linear_range_mm[0]:g} to "
                         f"{linear_range_mm[1]:g} mm is measured from the hand-set zero "
                         f"({zero_mm:g} mm on the recorded axis): moving the zero moved it "
                         "along the curve")
        before = np.flatnonzero(x[: i_fail + 1] <= zero_mm)
        if not before.size or before[-1] >= i_fail - 1:
            raise AnalysisError(f"{name}: the manual zero {zero_mm:g} mm is not before the "
                                f"failure point ({float(x[i_fail]):g} mm on the recorded axis); "
                                "fix zero_mm in the overrides")
        j = int(before[-1])
        x0 = float(zero_mm)
        dxj = x[j + 1] - x[j]
        f0 = float(F[j] + (F[j + 1] - F[j]) * (x0 - x[j]) / dxj) if dxj > 0 else float(F[j])
        xs = np.concatenate([[0.0], x[j + 1: i_fail + 1] - x0])
        Fs = np.concatenate([[f0], F[j + 1: i_fail + 1]])
        zero_idx = j + 1
        notes.append(f"load-bearing zero set by hand at {x0:.3f} mm (recorded axis)")
    elif j_zero is not None:
        j = j_zero
        f0, f1 = F[j], F[j + 1]
        x0 = float(x[j] + (thr - f0) / (f1 - f0) * (x[j + 1] - x[j]))
        xs = np.concatenate([[0.0], x[j + 1: i_fail + 1] - x0])
        Fs = np.concatenate([[thr], F[j + 1: i_fail + 1]])
        zero_idx = j + 1
    else:
        x0 = float(x[0])
        xs, Fs = x[: i_fail + 1] - x0, F[: i_fail + 1]
        zero_idx = 0
        notes.append(f"the curve starts above the zero-force threshold, at {float(F[0]):.4g} N "
                     f"({float(F[0]) / Ff:.1%} of the failure force): a preload, or a load "
                     "cell not zeroed (its offset is in every force)")
    # a load cell not zeroed before the test: the slack region before the load-bearing zero
    # reads a steady negative force, and every force and the zero are off by it
    slack = F[: max(5, zero_idx // 5)] if zero_idx >= 5 else F[:0]  # its first fifth
    offset = float(np.median(slack)) if slack.size else 0.0
    if offset < -TARE_OFFSET_FRACTION * Ff:
        notes.append(f"implausible force offset: the force before loading reads {offset:.4g} N "
                     f"({-offset / Ff:.1%} of the failure force) where a slack specimen "
                     "carries none: the load cell was not zeroed? Every force, the zero and "
                     "the failure values are off by it; re-zero the export or shift it")
    if xs.size < 5:
        raise AnalysisError(f"{name}: only {xs.size} points between the load-bearing zero and "
                            "failure; at least 5 are needed (record at a higher sampling rate)")
    xf = float(xs[-1])
    if not xf > 0:
        raise AnalysisError(f"{name}: the failure elongation is not positive; check the "
                            "elongation column and its sign")
    energy = float(np.trapezoid(Fs, xs))
    Fr = _smooth(Fs, s.smoothing_points)
    idx: np.ndarray | slice  # a slice (a view) where the region is contiguous
    if linear_range_mm is not None:
        a_mm, b_mm = linear_range_mm
        if a_mm >= xf:
            raise AnalysisError(f"{name}: the manual linear region {a_mm:g} to {b_mm:g} mm lies "
                                f"past the failure elongation ({xf:.4g} mm from the load-bearing "
                                "zero); fix linear_start_mm and linear_end_mm (elongation from "
                                "the zero)")
        idx = np.flatnonzero((xs >= a_mm) & (xs <= b_mm))
        method = "manual"
        if a_mm < 0 or b_mm > xf:
            notes.append(f"the manual linear region {a_mm:g} to {b_mm:g} mm reaches beyond the "
                         f"loading curve (0 to {xf:.4g} mm from the load-bearing zero): fitted "
                         f"from {max(a_mm, 0.0):g} to {min(b_mm, xf):.4g} mm")
    elif s.linear_method == "force-band":
        lo, hi = s.force_band
        a = int(np.argmax(Fr >= lo * Ff))
        over = np.flatnonzero(Fr[a:] > hi * Ff)
        b = a + int(over[0]) - 1 if over.size else len(Fr) - 1
        idx = slice(a, b + 1)  # a view, not an index array (memory)
        method = f"force-band {lo:g}-{hi:g}"
    else:
        a, b = _max_slope_window(xs, Fr, s.window_fraction * xf)
        idx = slice(a, b + 1)
        method = f"max-slope window {s.window_fraction:g}"
    xl, Fl = xs[idx], Fs[idx]
    if xl.size < 3:
        raise AnalysisError(f"{name}: only {xl.size} points in the linear region "
                            f"({method}); widen it or record more points")
    k, c, r2 = _ols(xl, Fl)
    if isinstance(idx, slice):
        a_i, b_i = a, b
    else:
        a_i, b_i = int(idx[0]), int(idx[-1])
    del below, xl, Fl
    yield_x = yield_F = float("nan")
    shift = 0.0
    if s.yield_method == "offset":
        shift = s.yield_offset * length_mm
        g = Fr[b_i:] - (k * (xs[b_i:] - shift) + c)  # > 0 above the shifted line
        cross = np.flatnonzero((g[:-1] > 0) & (g[1:] <= 0))
        if cross.size:
            j = b_i + int(cross[0])
            g0, g1 = float(g[j - b_i]), float(g[j + 1 - b_i])
            yield_x = float(xs[j] + (xs[j + 1] - xs[j]) * g0 / (g0 - g1))
            yield_F = float(k * (yield_x - shift) + c)
        else:
            yield_x, yield_F = xf, Ff
            notes.append(f"offset yield: the curve never meets the linear fit shifted by "
                         f"{s.yield_offset:g} strain ({shift:.4g} mm); yield taken at failure")
    else:
        yl = Fr[b_i + 1:] < (1.0 - s.yield_tolerance) * (k * xs[b_i + 1:] + c)
        y_i = b_i + 1 + int(np.argmax(yl)) if yl.any() else len(xs) - 1
        yield_x, yield_F = float(xs[y_i]), float(Fs[y_i])
    res = CurveAnalysis(
        failure_force_N=Ff, failure_elongation_mm=xf, stiffness_N_per_mm=k,
        energy_to_failure_Nmm=energy, failure_stress_MPa=Ff / area_mm2,
        failure_strain=xf / length_mm, youngs_modulus_MPa=k * length_mm / area_mm2,
        strain_energy_density_mJ_per_mm3=energy / (area_mm2 * length_mm),
        linear_start_mm=float(xs[a_i]), linear_end_mm=float(xs[b_i]), linear_r2=r2,
        linear_method=method, toe_end_mm=float(xs[a_i]), yield_elongation_mm=yield_x,
        yield_force_N=yield_F, zero_offset_mm=x0, zero_index=zero_idx,
        failure_index=i_fail, has_failure_drop=has_drop, warnings=tuple(notes),
        linear_intercept_N=c,
        yield_method=(f"offset {s.yield_offset:g}" if s.yield_method == "offset"
                      else f"tolerance {s.yield_tolerance:.0%}"),
        yield_offset_mm=shift)
    return replace(res, warnings=res.warnings + tuple(
        plausibility_warnings(res, len(F), s, failure_test)))


def analyze_specimen(spec: Specimen, settings: AnalysisSettings | None = None) -> CurveAnalysis:
    """:func:`analyze_curve` for one specimen of a study.

    A ``ramps`` record (sheet column ``protocol``) is split into its ramps
    (:func:`ligfit.segments.split_ramps`) and analysed on the final ramp only; the indices
    of the result still refer to the whole record.  A ``relaxation`` record is analysed as
    recorded, but :func:`properties_table` reports no failure properties for it (NaN); the
    fit uses its whole history.
    """
    name = f"{spec.curve.source} (specimen {spec.id})"
    proto = protocol_of(spec)
    x, F = spec.curve.elongation_mm, spec.curve.force_N
    start = 0
    note: tuple[str, ...] = ()
    if proto == "ramps":
        ramps = specimen_ramps(spec)
        last = ramps[-1]
        start = last.start
        x, F = x[last.samples], F[last.samples]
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
                          failure_mm=spec.failure_mm)
    except AnalysisError:
        raise
    except (ValueError, IndexError) as exc:  # pragma: no cover - defensive
        raise AnalysisError(f"{name}: {exc}") from None
    if proto == "relaxation":
        note += ("relaxation record: no failure properties (the ramp's stiffness and modulus "
                 "are kept); fitted along its whole history",)
    a = protocol_analysis(spec, a)
    if start or note:
        a = replace(a, zero_index=a.zero_index + start, failure_index=a.failure_index + start,
                    warnings=a.warnings + note)
    return a


def protocol_analysis(spec: Specimen, a: CurveAnalysis) -> CurveAnalysis:
    """What a record's protocol changes in its curve analysis (:mod:`ligfit.protocol_properties`).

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


#: A record whose force varies by less than this fraction of its peak never loads the tissue.
CONSTANT_FORCE_FRACTION = 0.05
#: A median force below minus this fraction of the failure force before the load-bearing
#: zero is a load cell that was not zeroed (noise about zero stays well inside it).
TARE_OFFSET_FRACTION = 0.02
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
            "length_mm": sp.length_mm,
            "area_mm2": sp.area_mm2, "crosshead_mm_per_s": sp.crosshead_mm_per_s,
            "file": curve_path(sp.curve.source, study.source), "reader": sp.curve.reader,
            "protocol": rp.name, "protocol_source": rp.source,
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
    (:func:`ligfit.protocol_properties.protocol_values`)."""
    c = sp.curve
    if name in ("failure", "ramps") or len(c.force_N) < 5:  # (an unreadable placeholder)
        return {}, []
    peaks = c.protocol.peaks if c.protocol is not None else ()
    try:
        return protocol_values(name, c.time_s, np.asarray(c.elongation_mm, float),
                               np.asarray(c.force_N, float), a, sp.length_mm, tuple(peaks))
    except (ValueError, np.linalg.LinAlgError) as exc:
        return {}, [f"{name} properties could not be computed for specimen {sp.id}: {exc}"]
