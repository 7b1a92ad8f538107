"""Curves prepared for fitting: the elongation origin, per-specimen curves, per-rate averages.

The elongation origin of a fit is a setting (ligfit/docs/model.md, "Fitting and prediction"), never
the properties' load-bearing zero (which serves failure elongation only):

``recorded`` (default)
    Elongation exactly as exported: the reference study measured L0 before the test and
    pulled from there.  Only samples with elongation < 0 before loading are dropped.
``preload:N``
    The origin is the first time the force reaches N newtons (interpolated between samples);
    L0 is taken to be measured at that preload.
``fit``
    Elongation as recorded; a per-specimen slack s_i ≥ 0 (mm) is estimated with the model
    parameters (force = model(ΔL − s_i), zero while ΔL < s_i; see :mod:`.problem`).

Curves end at the failure point of a :class:`~ligfit.properties.CurveAnalysis` when one is
given (its only use here), else at the peak force, and at the strain cut-off.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
import pandas as pd

from ..core.constants import DEFAULT_MAX_STRAIN, MAX_STRAIN_LIMIT
from ..core.errors import FitError
from ..core.noise import noise_sd
from ..core.settings import Origin
from ..io.segments import protocol_of, specimen_ramps
from ..models.loading import smooth_derivative
from ..properties.linear_region import smoothed

if TYPE_CHECKING:  # annotations only (issue 38: the import chain)
    from ..io.study import Study
    from ..properties.curve_analysis import CurveAnalysis


@dataclass(frozen=True)
class FitCurve:
    """One curve prepared for fitting, its elongation measured from its origin.

    ``origin_mm`` is that origin in the export's elongation frame (recorded elongation =
    ``elongation_mm + origin_mm``); ``speed_mm_per_s`` the elongation rate dΔL/dt per
    sample (None: ``log_strain_rate_per_s · (L0 + ΔL)``).
    """

    specimen: str
    group: str
    strain_rate_per_s: float
    time_s: np.ndarray
    elongation_mm: np.ndarray
    force_N: np.ndarray
    log_strain_rate_per_s: np.ndarray
    area_mm2: float
    length_mm: float
    rate_definition: str
    weight: float = 1.0
    force_sd_N: np.ndarray | None = None
    origin_mm: float = 0.0
    n_specimens: int = 1
    note: str = ""
    protocol: str = "ramp"
    ramp: int | None = None

    @property
    def log_strain(self) -> np.ndarray:
        return np.log1p(self.elongation_mm / self.length_mm)

    @property
    def speed(self) -> np.ndarray:
        """Elongation rate dΔL/dt (mm/s) at each sample."""
        return self.log_strain_rate_per_s * (self.length_mm + self.elongation_mm)


def raise_to(reach: float) -> str:
    """A ``max_strain`` that would include a record reaching strain ``reach``, in words,
    within what the settings accept (:data:`ligfit.core.constants.MAX_STRAIN_LIMIT`)."""
    if not reach == reach or reach <= 0:
        return f"a fraction up to {MAX_STRAIN_LIMIT:g}"
    want = min(float(f"{reach * 1.05:.2g}"), MAX_STRAIN_LIMIT)
    return (f"e.g. max_strain = {want:g} ({want:.0%}; the record reaches {reach:.0%}; "
            f"accepted up to {MAX_STRAIN_LIMIT:g})")

def parse_origin(origin: str | Origin) -> tuple[str, float]:
    """``("recorded", 0)``, ``("fit", 0)`` or ``("preload", N)`` from an origin setting
    (parsed by :meth:`ligfit.core.settings.Origin.parse`, the one parser of the language)."""
    o = Origin.parse(origin)
    return o.kind, o.preload_N


def _end_index(spec: Any, a: CurveAnalysis | None) -> int:
    if a is not None:
        return int(a.failure_index)
    return int(np.argmax(np.asarray(spec.curve.force_N, float)))


def _thin(n: int, max_points: int | None) -> np.ndarray:
    if max_points is None or n <= max_points:
        return np.arange(n)
    return np.unique(np.linspace(0, n - 1, max_points).round().astype(int))


def _thin_history(t: np.ndarray, x: np.ndarray, F: np.ndarray, max_points: int | None
                  ) -> np.ndarray:
    """At most about ``max_points`` indices: the samples where the elongation moves, and the
    rest evenly spaced along the curve's arc length in (time, elongation, force), each axis
    scaled to its range, the force smoothed first: ramps keep their samples, long holds and
    rests are thinned.

    A sample moves when its elongation step exceeds 4 noise SDs of the elongation
    (:func:`ligfit.core.noise.noise_sd`); those samples (at most half of ``max_points``,
    else half of them evenly spaced), the sample before each run of them, the first and last
    samples and every turning point of the moving elongation are kept.  The arc length fills
    the rest of the budget; its force is smoothed by a centred moving average over the
    samples one kept sample stands for (n / ``max_points``, at least 3), so noise neither
    spends the budget nor makes the picks fall on noise outliers (a jump of the raw force by
    noise is an arc-length step), and an elongation that only jitters within its noise in a
    hold does not turn at every sample.
    """
    n = len(t)
    if max_points is None or n <= max_points:
        return np.arange(n)
    def rel(a: np.ndarray) -> np.ndarray:
        span = float(np.ptp(a))
        return np.abs(np.diff(a)) / span if span > 0 else np.zeros(n - 1)
    step = np.diff(x)
    mv = np.abs(step) > 4.0 * noise_sd(x) + 1e-12 * (float(np.ptp(x)) or 1.0)
    steps = np.flatnonzero(mv)  # step i goes from sample i to i + 1
    sign = np.sign(step[steps])
    turns = steps[1:][sign[1:] != sign[:-1]]  # the sample where the moving elongation turns
    run_starts = steps[np.concatenate([[True], np.diff(steps) > 1])] if steps.size else steps
    moving = steps + 1
    if moving.size > max_points // 2:
        moving = moving[np.unique(np.linspace(0, moving.size - 1, max_points // 2)
                                  .round().astype(int))]
    fixed = np.unique(np.concatenate([[0, n - 1], turns, run_starts, moving]))
    w = max(3, n // max_points)
    Fs = smoothed(np.asarray(F, float), w)
    arc = np.concatenate([[0.0], np.cumsum(rel(t) + rel(x) + rel(Fs))])
    want = max(max_points - fixed.size, 2)
    m = want
    keep = fixed
    for _ in range(6):  # picks on kept or coincident samples: spend the rest elsewhere
        pick = np.minimum(np.searchsorted(arc, np.linspace(0.0, arc[-1], m)), n - 1)
        keep = np.union1d(fixed, pick)
        added = keep.size - fixed.size
        if added >= 0.95 * want or m >= n:
            break
        m = min(int(m * want / max(added, 1)) + 1, n)
    return keep


def _history_curves(sp: Any, a: CurveAnalysis | None, proto: str, max_strain: float,
                    history: bool, max_points: int | None, origin: str,
                    groups_are_rates: bool = True) -> list[FitCurve]:
    """FitCurves of a ``ramps`` or ``relaxation`` record (see :func:`prepare_curves`).

    Each ramp's rate is its measured nominal rate to 3 significant digits; when the study is
    grouped by rate, a ramp's group is that rate (so averages and per-rate summaries put the
    ramps of all specimens at one rate together)."""
    c = sp.curve
    if c.time_s is None:
        raise FitError(f"specimen {sp.id}: a '{proto}' record needs a time column")
    kind, preload = parse_origin(origin)
    if kind == "fit":
        raise FitError(f"specimen {sp.id}: origin='fit' (a fitted slack) is not available for "
                       f"'{proto}' records; use origin 'recorded' or 'preload:N'")
    t_all = np.asarray(c.time_s, float)
    problem = _time_problem(sp, t_all)
    if problem:
        raise FitError(f"{problem}; a '{proto}' record is fitted along its measured history, "
                       "so fix or sort the record")
    x_all = np.asarray(c.elongation_mm, float)
    F_all = np.asarray(c.force_N, float)
    x0 = 0.0
    if kind == "preload":
        hit = np.flatnonzero(F_all >= preload)
        if not len(hit):
            raise FitError(f"specimen {sp.id}: the force never reaches the preload {preload:g} "
                           "N; lower N in --origin preload:N")
        x0 = float(x_all[int(hit[0])])
    x_all = x_all - x0
    pieces = _history_pieces(sp, a, proto, x_all, max_strain, history)
    return [_piece_curve(sp, t_all, x_all, F_all, piece, proto, max_strain, max_points, x0,
                         groups_are_rates) for piece in pieces]


def _history_pieces(sp: Any, a: CurveAnalysis | None, proto: str, x_all: np.ndarray,
                    max_strain: float, history: bool) -> list[tuple[slice, int | None, float]]:
    """The parts of a ``ramps`` or ``relaxation`` record fitted as curves: (samples, ramp
    index or None for the whole history, nominal rate 1/s); each ramp from its start to its
    peak (the last to failure), up to ``max_strain`` (elongation ``x_all`` in mm from the
    origin).

    Raises
    ------
    FitError
        A relaxation record that passes the cut-off (it is fitted whole).
    """
    fail = len(x_all) - 1 if proto == "relaxation" else _end_index(sp, a)
    cut = max_strain * sp.length_mm
    pieces: list[tuple[slice, int | None, float]] = []
    if proto == "relaxation" or history:
        end = fail + 1
        over = np.flatnonzero(x_all[:end] > cut)
        if proto == "relaxation" and over.size:
            reach = float(np.max(x_all[:end])) / sp.length_mm
            detected = sp.curve.protocol.kind if sp.curve.protocol is not None else ""
            hint = (f" (the record was detected as '{detected}': if it is a ramp to failure, "
                    "set its protocol to ramp)" if detected and detected != "relaxation"
                    else "")
            raise FitError(f"specimen {sp.id}: the relaxation record reaches {reach:.0%} "
                           f"strain, past the {max_strain:.0%} cut-off{hint}; a relaxation "
                           "history is fitted whole: raise max_strain to include it, "
                           f"{raise_to(reach)}")
        end = int(over[0]) if over.size else end
        return [(slice(0, end), None, sp.strain_rate_per_s)]
    for r in specimen_ramps(sp):
        stop = r.peak + 1 if not r.to_failure else fail + 1
        idx = np.arange(r.start, stop)
        idx = idx[x_all[idx] <= cut]
        if idx.size:
            pieces.append((slice(int(idx[0]), int(idx[-1]) + 1), r.index,
                           float(f"{r.strain_rate_per_s:.3g}")))
    return pieces


def _piece_curve(sp: Any, t_all: np.ndarray, x_all: np.ndarray, F_all: np.ndarray,
                 piece: tuple[slice, int | None, float], proto: str, max_strain: float,
                 max_points: int | None, x0: float, groups_are_rates: bool) -> FitCurve:
    """One FitCurve of a history record: the ``piece`` of :func:`_history_pieces` from the
    record's time (s), elongation from the origin ``x0`` (mm) and force (N), its time from
    zero, strictly increasing, thinned (a ramp evenly, a history along its arc length)."""
    sl, ramp, nominal = piece
    t, x, F = t_all[sl] - t_all[sl][0], x_all[sl], F_all[sl]
    keep = np.concatenate([[True], np.diff(t) > 0])
    t, x, F = t[keep], x[keep], F[keep]
    keep = x >= 0
    t, x, F = t[keep], x[keep], F[keep]
    if len(t) < 5:
        reach = float(np.max(x_all)) / sp.length_mm if len(x_all) else float("nan")
        raise FitError(f"specimen {sp.id}: fewer than 5 points in a ramp below "
                       f"{max_strain:.0%} strain; raise max_strain, {raise_to(reach)}")
    v = smooth_derivative(t, x)
    if ramp is not None:  # a loading ramp: the rate is positive
        v = np.where(v > 0, v, nominal * sp.length_mm)
    k = (_thin(len(x), max_points) if ramp is not None
         else _thin_history(t, x, F, None if max_points is None else 2 * max_points))
    group = f"{nominal:g}" if (ramp is not None and groups_are_rates) else sp.group
    return FitCurve(specimen=sp.id, group=group, strain_rate_per_s=float(nominal),
                    time_s=t[k], elongation_mm=x[k], force_N=F[k],
                    log_strain_rate_per_s=(v / (sp.length_mm + x))[k],
                    area_mm2=sp.area_mm2, length_mm=sp.length_mm,
                    rate_definition="measured", origin_mm=x0, protocol=proto,
                    ramp=ramp)


def _time_problem(spec: Any, t: np.ndarray) -> str:
    """Where the time column stops increasing strictly ('' when it does not)."""
    bad = np.flatnonzero(np.diff(t) <= 0)
    if not len(bad):
        return ""
    i = int(bad[0]) + 1
    return (f"specimen {spec.id}: time does not increase at data row {i + 1} of its curve "
            f"({t[i - 1]:g} s then {t[i]:g} s)")


def prepare_curves(study: Study, analyses: Sequence[CurveAnalysis | None] | None = None,
                   max_strain: float = DEFAULT_MAX_STRAIN, rate: str = "auto",
                   max_points_per_curve: int | None = 500, origin: str = "recorded",
                   history: bool = False) -> list[FitCurve]:
    """Per-specimen curves up to ``max_strain`` (engineering ΔL/L0), each with its own geometry.

    Parameters
    ----------
    study : Study
    analyses : sequence of CurveAnalysis, optional
        Used only to end each curve at its failure point (else at its peak force); the
        property analysis is never re-run here.
    max_strain : float
        Cut-off of (ΔL − origin)/L0.
    rate : {"auto", "measured", "crosshead"}
        ``auto`` uses the measured elongation history when a curve has a time column, else
        constant crosshead speed.  The rate is computed on the whole loading part; a time
        column that does not increase strictly is refused (specimen and row named).
    max_points_per_curve : int or None
        Thin each curve to at most this many evenly spaced samples (None: keep all).
    origin : {"recorded", "preload:N", "fit"}
        The elongation origin (module docstring).
    history : bool
        For models with memory: a ``ramps`` record becomes one curve along its whole
        history up to failure instead of one curve per ramp.

    ``ramps`` records (sheet column ``protocol``) give one curve per loading ramp, each with
    its own measured rate (from the ramp's start to its peak, the final ramp to failure), or,
    with ``history=True``, one curve along the whole measured history up to failure.
    ``relaxation`` records always give their whole history (ramp and hold), thinned along
    its arc length so the ramp keeps its samples.  Both need a time column; ``origin='fit'``
    is refused for them.
    """
    if rate not in {"auto", "measured", "crosshead"}:
        raise FitError(f"rate must be auto, measured or crosshead; found '{rate}'")
    parse_origin(origin)
    res: list[CurveAnalysis | None] = (list(analyses) if analyses is not None
                                       else [None] * len(study.specimens))
    out = []
    for sp, a in zip(study.specimens, res, strict=True):
        proto = protocol_of(sp)
        if proto != "ramp":
            out.extend(_history_curves(sp, a, proto, max_strain, history, max_points_per_curve,
                                       origin, study.group_column == "strain_rate_per_s"))
        else:
            out.append(_ramp_curve(sp, a, max_strain, rate, max_points_per_curve, origin))
    return out


def _rate_source(sp: Any, t: np.ndarray | None, rate: str) -> tuple[bool, str]:
    """Whether a ramp's strain rate is measured from its time column ``t`` (s) under the
    ``rate`` option, and a note ('' if none) when ``auto`` falls back to the nominal rate
    because the time does not increase strictly.

    Raises
    ------
    FitError
        ``rate='measured'`` without a time column, or with one that does not increase.
    """
    use_measured = rate == "measured" or (rate == "auto" and t is not None)
    if use_measured and t is None:
        raise FitError(f"specimen {sp.id}: rate='measured' needs a time column; use "
                       "rate='crosshead'")
    if not use_measured:
        return False, ""
    assert t is not None
    problem = _time_problem(sp, t)
    if problem and rate == "measured":
        raise FitError(f"{problem}; the strain rate is measured from the time column, "
                       "so fix the record, or fit with rate='crosshead' "
                       "(--rate crosshead)")
    if problem:  # auto: never re-sort a record; use the nominal rate and say so
        return False, (f"{problem}: its strain rate is the nominal crosshead rate, not the "
                       "measured one; fix the time column to use it")
    return True, ""


def _preload_origin(sp: Any, x: np.ndarray, F: np.ndarray, start: int, preload: float
                    ) -> tuple[int, float]:
    """The first sample at or after ``start`` where the force ``F`` (N) reaches ``preload``
    (N), and the elongation origin (mm) there, interpolated between that sample and the one
    before it."""
    hit = np.flatnonzero(F[start:] >= preload)
    if not len(hit):
        raise FitError(f"specimen {sp.id}: the force never reaches the preload "
                       f"{preload:g} N before failure; lower N in --origin preload:N")
    i = start + int(hit[0])
    if i > start and F[i] > F[i - 1]:
        return i, float(x[i - 1] + (preload - F[i - 1]) * (x[i] - x[i - 1]) / (F[i] - F[i - 1]))
    return i, float(x[i])


def _ramp_curve(sp: Any, a: CurveAnalysis | None, max_strain: float, rate: str,
                max_points: int | None, origin: str) -> FitCurve:
    """The FitCurve of a ramp-to-failure record (see :func:`prepare_curves`): from its
    origin to its failure point (else peak force) or ``max_strain``, thinned to
    ``max_points`` samples, with its measured or crosshead strain rate."""
    kind, preload = parse_origin(origin)
    c = sp.curve
    end = _end_index(sp, a) + 1
    x = np.asarray(c.elongation_mm, float)[:end]
    F = np.asarray(c.force_N, float)[:end]
    t = None if c.time_s is None else np.asarray(c.time_s, float)[:end]
    use_measured, note = _rate_source(sp, t, rate)
    neg = np.flatnonzero(x < 0)
    start = int(neg[-1]) + 1 if len(neg) else 0
    x0 = 0.0
    if kind == "preload":
        start, x0 = _preload_origin(sp, x, F, start, preload)
    sl = slice(start, None)
    xr, Fr = x[sl] - x0, F[sl]
    keep = (xr >= 0) & (xr <= max_strain * sp.length_mm)
    xr, Fr = xr[keep], Fr[keep]
    used = np.arange(start, len(x))[keep]  # the record's samples left, in order
    if use_measured:
        assert t is not None
        tr = t[sl][keep]
        tr = tr - tr[0] if len(tr) else tr
        rdef = "measured"
    else:
        tr = xr / sp.crosshead_mm_per_s
        rdef = "crosshead"
    if len(xr) < 5:
        reach = float(np.max(x[sl] - x0)) / sp.length_mm if len(x[sl]) else float("nan")
        raise FitError(f"specimen {sp.id}: fewer than 5 points below {max_strain:.0%} strain "
                       f"from the origin ({origin}); raise max_strain ({raise_to(reach)}) "
                       "or check the origin")
    k = _thin(len(xr), max_points)
    if use_measured:  # the rate of the whole record, at the samples kept only
        assert t is not None
        vk = smooth_derivative(t, x, at=used[k]) if len(t) >= 3 else np.full(len(k), np.nan)
        vk = np.where(vk > 0, vk, sp.crosshead_mm_per_s)
    else:
        vk = np.full(len(k), sp.crosshead_mm_per_s)
    return FitCurve(specimen=sp.id, group=sp.group, strain_rate_per_s=sp.strain_rate_per_s,
                    time_s=tr[k], elongation_mm=xr[k], force_N=Fr[k],
                    log_strain_rate_per_s=vk / (sp.length_mm + xr[k]),
                    area_mm2=sp.area_mm2, length_mm=sp.length_mm, rate_definition=rdef,
                    origin_mm=x0, note=note)


def cell_of(c: FitCurve) -> tuple[str, float]:
    """The (group, rate) cell of a curve: averages are formed within a cell, never across."""
    return c.group, float(c.strain_rate_per_s)


def _cell_label(group: str, rate: float, groups_are_rates: bool) -> str:
    return group if groups_are_rates else f"{group} @ {rate:g}"


def _average(curves: Sequence[FitCurve], grid: np.ndarray) -> tuple[np.ndarray, ...]:
    stack = []
    for c in curves:
        xm = np.maximum.accumulate(c.elongation_mm)
        stack.append(np.interp(grid, xm, c.force_N, right=np.nan))
    arr = np.array(stack)  # specimens x grid, NaN beyond a specimen's own range
    ok = np.isfinite(arr)
    cnt = ok.sum(axis=0)
    mean = np.where(cnt > 0, np.where(ok, arr, 0.0).sum(axis=0) / np.maximum(cnt, 1), np.nan)
    dev2 = np.where(ok, arr - mean, 0.0) ** 2
    sd = np.where(cnt > 1, np.sqrt(dev2.sum(axis=0) / np.maximum(cnt - 1, 1)), np.nan)
    return mean, sd, cnt


def _average_history(cs: Sequence[FitCurve], length_mm: float, area_mm2: float, n: int,
                     label: str) -> FitCurve:
    """The average of relaxation histories of one cell **on time**: mean elongation, force
    and elongation rate at common times from 0 to the end of the shortest record, ``n // 2``
    samples evenly over the ramp (to the earliest peak of elongation) and as many
    log-spaced over the hold (an elongation grid has no time in a hold)."""
    t_end = min(float(c.time_s[-1]) for c in cs)
    t_pk = min(float(c.time_s[int(np.argmax(c.elongation_mm))]) for c in cs)
    m = max(n // 2, 10)
    ramp = np.linspace(0.0, t_pk, m)
    hold = np.geomspace(t_pk, t_end, m) if 0 < t_pk < t_end else np.zeros(0)
    t = np.unique(np.concatenate([ramp, hold]))
    X = np.array([np.interp(t, c.time_s, c.elongation_mm) for c in cs])
    Fs = np.array([np.interp(t, c.time_s, c.force_N) for c in cs])
    V = np.array([np.interp(t, c.time_s, c.speed) for c in cs])
    x = X.mean(axis=0)
    sd = Fs.std(axis=0, ddof=1) if len(cs) > 1 else np.full(len(t), np.nan)
    c0 = cs[0]
    return FitCurve(specimen=label, group=c0.group, strain_rate_per_s=c0.strain_rate_per_s,
                    time_s=t, elongation_mm=x, force_N=Fs.mean(axis=0),
                    log_strain_rate_per_s=V.mean(axis=0) / (length_mm + x), area_mm2=area_mm2,
                    length_mm=length_mm, rate_definition="measured", force_sd_N=sd,
                    origin_mm=float(np.mean([c.origin_mm for c in cs])), n_specimens=len(cs),
                    protocol="relaxation")


def average_fit_curves(curves: Sequence[FitCurve], max_strain: float, length_mm: float,
                       area_mm2: float, n: int = 200) -> list[FitCurve]:
    """One average curve per (group, rate) cell on the grid 0 … max_strain·length_mm.

    The mean and SD of force across the cell's specimen curves (each interpolated within
    its own range); the curve carries the given area and length and the cell's mean
    crosshead speed.  Relaxation histories (ramp and hold) are averaged on time instead
    (:func:`_average_history`).
    """
    grid = np.linspace(0.0, max_strain * length_mm, n)
    cells: dict[tuple[str, float], list[FitCurve]] = {}
    histories: dict[tuple[str, float], list[FitCurve]] = {}
    for c in curves:  # relaxation histories (ramp and hold) are averaged on time
        (histories if c.protocol == "relaxation" else cells).setdefault(cell_of(c),
                                                                        []).append(c)
    groups_are_rates = all(g == f"{r:g}" for g, r in list(cells) + list(histories))
    out = [_average_history(cs, length_mm, area_mm2, n,
                            f"mean of {_cell_label(g, r, groups_are_rates)}")
           for (g, r), cs in histories.items()]
    for (g, r), cs in cells.items():
        mean, sd, cnt = _average(cs, grid)
        use = cnt > 0
        x = grid[use]
        v = float(np.mean([np.median(c.speed) for c in cs]))
        out.append(FitCurve(specimen=f"mean of {_cell_label(g, r, groups_are_rates)}", group=g,
                            strain_rate_per_s=r, time_s=x / v, elongation_mm=x,
                            force_N=mean[use], log_strain_rate_per_s=v / (length_mm + x),
                            area_mm2=area_mm2, length_mm=length_mm, rate_definition="crosshead",
                            force_sd_N=sd[use], origin_mm=float(np.mean([c.origin_mm
                                                                         for c in cs])),
                            n_specimens=len(cs)))
    return out


def study_geometry(study: Study) -> tuple[float, float]:
    """The study's mean area (mm²) and mean resting length (mm)."""
    return (float(np.mean([s.area_mm2 for s in study.specimens])),
            float(np.mean([s.length_mm for s in study.specimens])))


def average_curves(study: Study, analyses: Sequence[CurveAnalysis | None] | None = None,
                   max_strain: float = DEFAULT_MAX_STRAIN, length_mm: float | None = None,
                   n: int = 200, origin: str = "recorded") -> pd.DataFrame:
    """Mean and SD of force per (group, rate) on a common elongation grid.

    The grid runs 0 … max_strain·length_mm (default: the study's mean resting length);
    ``n_specimens`` says how many specimens contribute at each point.  With
    ``origin='fit'`` the curves are averaged as recorded.
    """
    L = length_mm if length_mm is not None else study_geometry(study)[1]
    per = specimen_curves_for_averaging(study, analyses, max_strain, L, origin)
    grid = np.linspace(0.0, max_strain * L, n)
    cells: dict[tuple[str, float], list[FitCurve]] = {}
    for c in per:
        cells.setdefault(cell_of(c), []).append(c)
    rows = []
    for (g, r), cs in cells.items():
        mean, sd, cnt = _average(cs, grid)
        rows.append(pd.DataFrame({"group": g, "strain_rate_per_s": r, "elongation_mm": grid,
                                  "mean_force_N": mean, "sd_force_N": sd, "n_specimens": cnt}))
    return pd.concat(rows, ignore_index=True)


def paper_curves(study: Study, analyses: Sequence[CurveAnalysis | None] | None = None,
                 max_strain: float = DEFAULT_MAX_STRAIN, length_mm: float | None = None,
                 n: int = 200, origin: str = "recorded") -> list[FitCurve]:
    """The paper's fitting data: one average curve per (group, rate), study-average geometry.

    Area and resting length are the study's means (the reference study's 30 mm was its
    mean); ``length_mm`` fixes the length instead (e.g. 30).
    """
    area, L = study_geometry(study)
    L = float(length_mm) if length_mm is not None else L
    per = specimen_curves_for_averaging(study, analyses, max_strain, L, origin)
    return average_fit_curves(per, max_strain, L, area, n)


def specimen_curves_for_averaging(study: Study, analyses: Sequence[CurveAnalysis | None] | None,
                                  max_strain: float, length_mm: float, origin: str
                                  ) -> list[FitCurve]:
    """Unthinned per-specimen curves long enough to cover the average grid 0 … ε·L."""
    kind, _ = parse_origin(origin)
    reach = max_strain * length_mm / min(s.length_mm for s in study.specimens)
    per = prepare_curves(study, analyses, max_strain=reach, rate="crosshead",
                         max_points_per_curve=None,
                         origin="recorded" if kind == "fit" else origin)
    return per
