"""Curves prepared for fitting: per-specimen loading parts and per-rate average curves."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import pandas as pd

from ..errors import FitError
from ..io.study import Study
from ..properties import CurveAnalysis, analyze_study
from ..simulate import smooth_derivative


@dataclass(frozen=True)
class FitCurve:
    """One curve prepared for fitting: loading part from the load-bearing zero to the cut-off."""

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
    protocol: str = "ramp"
    ramp: int | None = None

    @property
    def log_strain(self) -> np.ndarray:
        return np.log1p(self.elongation_mm / self.length_mm)


def _loading_part(spec: Any, a: CurveAnalysis) -> tuple[np.ndarray | None, np.ndarray, np.ndarray]:
    c = spec.curve
    sl = slice(a.zero_index, a.failure_index + 1)
    x = np.asarray(c.elongation_mm[sl]) - a.zero_offset_mm
    F = np.asarray(c.force_N[sl])
    t = None if c.time_s is None else np.asarray(c.time_s[sl]) - float(c.time_s[sl][0])
    return t, x, F


def _thin(n: int, max_points: int | None) -> np.ndarray:
    if max_points is None or n <= max_points:
        return np.arange(n)
    return np.unique(np.linspace(0, n - 1, max_points).round().astype(int))


def _thin_history(t: np.ndarray, x: np.ndarray, F: np.ndarray, max_points: int | None
                  ) -> np.ndarray:
    """Indices evenly spaced along the curve's arc length in (time, elongation, force), each
    axis scaled to its range: fast ramps keep their samples, long holds and rests are thinned.
    The first and last samples and every turning point of elongation are kept."""
    n = len(t)
    if max_points is None or n <= max_points:
        return np.arange(n)
    def rel(a: np.ndarray) -> np.ndarray:
        span = float(np.ptp(a))
        return np.abs(np.diff(a)) / span if span > 0 else np.zeros(n - 1)
    arc = np.concatenate([[0.0], np.cumsum(rel(t) + rel(x) + rel(F))])
    pick = np.searchsorted(arc, np.linspace(0.0, arc[-1], max_points))
    dx = np.sign(np.diff(x))
    turns = np.flatnonzero(dx[1:] != dx[:-1]) + 1
    return np.unique(np.concatenate([[0, n - 1], np.minimum(pick, n - 1), turns]))


def _history_curves(sp: Any, a: CurveAnalysis, proto: str, max_strain: float, history: bool,
                    max_points: int | None) -> list[FitCurve]:
    """FitCurves of a ``ramps`` or ``relaxation`` record (see :func:`prepare_curves`)."""
    from ..segments import specimen_ramps

    c = sp.curve
    if c.time_s is None:
        raise FitError(f"specimen {sp.id}: a '{proto}' record needs a time column")
    t_all = np.asarray(c.time_s, float)
    # elongation origin: the record's rest level (its minimum elongation, where every ramp
    # starts), not the load-bearing zero of the final ramp, which serves failure only
    x_all = np.asarray(c.elongation_mm, float)
    x_all = x_all - float(x_all.min())
    F_all = np.asarray(c.force_N, float)
    cut = max_strain * sp.length_mm
    pieces: list[tuple[slice, int | None, float]] = []
    if proto == "relaxation" or history:
        end = a.failure_index + 1 if proto == "ramps" else len(t_all)
        over = np.flatnonzero(x_all[:end] > cut)
        if proto == "relaxation" and over.size:
            raise FitError(f"specimen {sp.id}: the relaxation record exceeds the "
                           f"{max_strain:.0%} strain cut-off; raise max_strain")
        end = int(over[0]) if over.size else end
        pieces.append((slice(0, end), None, sp.strain_rate_per_s))
    else:
        for r in specimen_ramps(sp):
            stop = r.peak + 1 if not r.to_failure else a.failure_index + 1
            idx = np.arange(r.start, stop)
            idx = idx[x_all[idx] <= cut]
            if idx.size:
                pieces.append((slice(int(idx[0]), int(idx[-1]) + 1), r.index,
                               r.strain_rate_per_s))
    out = []
    for sl, ramp, nominal in pieces:
        t, x, F = t_all[sl] - t_all[sl][0], x_all[sl], F_all[sl]
        keep = np.concatenate([[True], np.diff(t) > 0])
        t, x, F = t[keep], x[keep], F[keep]
        if len(t) < 5:
            raise FitError(f"specimen {sp.id}: fewer than 5 points in a ramp below "
                           f"{max_strain:.0%} strain; raise max_strain")
        v = smooth_derivative(t, x)
        if ramp is not None:  # a loading ramp: the rate is positive
            v = np.where(v > 0, v, nominal * sp.length_mm)
        k = (_thin(len(x), max_points) if ramp is not None
             else _thin_history(t, x, F, None if max_points is None else 2 * max_points))
        out.append(FitCurve(specimen=sp.id, group=sp.group, strain_rate_per_s=float(nominal),
                            time_s=t[k], elongation_mm=x[k], force_N=F[k],
                            log_strain_rate_per_s=(v / (sp.length_mm + x))[k],
                            area_mm2=sp.area_mm2, length_mm=sp.length_mm,
                            rate_definition="measured", protocol=proto, ramp=ramp))
    return out


def prepare_curves(study: Study, analyses: Sequence[CurveAnalysis] | None = None,
                   max_strain: float = 0.3, rate: str = "auto",
                   max_points_per_curve: int | None = 500, history: bool = False
                   ) -> list[FitCurve]:
    """Per-specimen curves up to ``max_strain`` (engineering ΔL/L0), each with its own geometry.

    ``rate``: ``"auto"`` uses the measured elongation history when a curve has a
    time column, else constant crosshead speed; ``"measured"`` or ``"crosshead"``
    force one definition.  The rate is computed on the full record; the curve is
    then thinned to at most ``max_points_per_curve`` evenly spaced samples (None:
    keep all), which leaves the fit unchanged within noise and makes it fast.

    ``ramps`` records (sheet column ``protocol``) give one curve per loading ramp, each with
    its own measured rate (from the ramp's start to its peak, the final ramp to failure;
    elongation from the record's rest level, where every ramp starts), or,
    with ``history=True`` (models with memory), one curve along the whole measured history
    up to failure.  ``relaxation`` records always give their whole history (ramp and hold),
    thinned along its arc length so the ramp keeps its samples.
    """
    from ..segments import protocol_of

    if rate not in {"auto", "measured", "crosshead"}:
        raise FitError(f"rate must be auto, measured or crosshead; found '{rate}'")
    res = list(analyses) if analyses is not None else analyze_study(study)
    out = []
    for sp, a in zip(study.specimens, res, strict=True):
        proto = protocol_of(sp)
        if proto != "ramp":
            out.extend(_history_curves(sp, a, proto, max_strain, history, max_points_per_curve))
            continue
        t, x, F = _loading_part(sp, a)
        keep = x <= max_strain * sp.length_mm
        x, F = x[keep], F[keep]
        t = t[keep] if t is not None else None
        use_measured = rate == "measured" or (rate == "auto" and t is not None)
        if use_measured:
            if t is None:
                raise FitError(f"specimen {sp.id}: rate='measured' needs a time column; use "
                               "rate='crosshead'")
            order = np.argsort(t, kind="stable")
            t, x, F = t[order], x[order], F[order]
            uniq = np.concatenate([[True], np.diff(t) > 0])
            t, x, F = t[uniq], x[uniq], F[uniq]
            v = smooth_derivative(t, x)
            v = np.where(v > 0, v, sp.crosshead_mm_per_s)
            rdef = "measured"
        else:
            v = np.full(len(x), sp.crosshead_mm_per_s)
            t = x / sp.crosshead_mm_per_s
            rdef = "crosshead"
        if len(x) < 5:
            raise FitError(f"specimen {sp.id}: fewer than 5 points below {max_strain:.0%} strain;"
                           " raise max_strain")
        k = _thin(len(x), max_points_per_curve)
        out.append(FitCurve(specimen=sp.id, group=sp.group, strain_rate_per_s=sp.strain_rate_per_s,
                            time_s=t[k], elongation_mm=x[k], force_N=F[k],
                            log_strain_rate_per_s=(v / (sp.length_mm + x))[k],
                            area_mm2=sp.area_mm2, length_mm=sp.length_mm, rate_definition=rdef))
    return out


def average_curves(study: Study, analyses: Sequence[CurveAnalysis] | None = None,
                   max_strain: float = 0.3, length_mm: float = 30.0, n: int = 200
                   ) -> pd.DataFrame:
    """Mean and SD of force per group on a common elongation grid 0 … max_strain·length_mm.

    Each specimen's loading curve is interpolated on the grid within its own range;
    ``n_specimens`` says how many contribute at each point.
    """
    res = list(analyses) if analyses is not None else analyze_study(study)
    grid = np.linspace(0.0, max_strain * length_mm, n)
    rows = []
    for g in study.groups:
        stack = []
        for sp, a in zip(study.specimens, res, strict=True):
            if sp.group != g:
                continue
            _, x, F = _loading_part(sp, a)
            xm = np.maximum.accumulate(x)
            y = np.interp(grid, xm, F, right=np.nan)
            stack.append(y)
        arr = np.array(stack)  # specimens x grid, NaN beyond a specimen's own range
        ok = np.isfinite(arr)
        cnt = ok.sum(axis=0)
        mean = np.where(cnt > 0, np.where(ok, arr, 0.0).sum(axis=0) / np.maximum(cnt, 1), np.nan)
        dev2 = np.where(ok, arr - mean, 0.0) ** 2
        sd = np.where(cnt > 1, np.sqrt(dev2.sum(axis=0) / np.maximum(cnt - 1, 1)), np.nan)
        rows.append(pd.DataFrame({"group": g, "elongation_mm": grid, "mean_force_N": mean,
                                  "sd_force_N": sd, "n_specimens": cnt}))
    return pd.concat(rows, ignore_index=True)


def paper_curves(study: Study, analyses: Sequence[CurveAnalysis] | None = None,
                 max_strain: float = 0.3, length_mm: float = 30.0, n: int = 200
                 ) -> list[FitCurve]:
    """The paper's fitting data: one average curve per rate, study-average area, L0 = 30 mm."""
    avg = average_curves(study, analyses, max_strain, length_mm, n)
    area = float(np.mean([s.area_mm2 for s in study.specimens]))
    out = []
    for g, d in avg.groupby("group", sort=False):
        specs = [s for s in study.specimens if s.group == g]
        v = float(np.mean([s.crosshead_mm_per_s for s in specs]))
        d = d[d["n_specimens"] > 0]
        x = d["elongation_mm"].to_numpy()
        out.append(FitCurve(specimen=f"mean of {g}", group=str(g),
                            strain_rate_per_s=float(np.mean([s.strain_rate_per_s for s in specs])),
                            time_s=x / v, elongation_mm=x, force_N=d["mean_force_N"].to_numpy(),
                            log_strain_rate_per_s=v / (length_mm + x), area_mm2=area,
                            length_mm=length_mm, rate_definition="crosshead",
                            force_sd_N=d["sd_force_N"].to_numpy()))
    return out
