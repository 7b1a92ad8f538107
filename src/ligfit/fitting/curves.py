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


def prepare_curves(study: Study, analyses: Sequence[CurveAnalysis] | None = None,
                   max_strain: float = 0.3, rate: str = "auto",
                   max_points_per_curve: int | None = 500) -> list[FitCurve]:
    """Per-specimen curves up to ``max_strain`` (engineering ΔL/L0), each with its own geometry.

    ``rate``: ``"auto"`` uses the measured elongation history when a curve has a
    time column, else constant crosshead speed; ``"measured"`` or ``"crosshead"``
    force one definition.  The rate is computed on the full record; the curve is
    then thinned to at most ``max_points_per_curve`` evenly spaced samples (None:
    keep all), which leaves the fit unchanged within noise and makes it fast.
    """
    if rate not in {"auto", "measured", "crosshead"}:
        raise FitError(f"rate must be auto, measured or crosshead; found '{rate}'")
    res = list(analyses) if analyses is not None else analyze_study(study)
    out = []
    for sp, a in zip(study.specimens, res, strict=True):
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
