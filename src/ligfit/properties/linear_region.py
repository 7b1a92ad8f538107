"""The linear region and the yield point of a loading curve (steps 3 and 4 of
:mod:`ligfit.properties.curve_analysis`): a least-squares line through the force band, the stiffest
window or a manual range, and the yield by the tolerance or the offset method.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..core.errors import AnalysisError
from ..core.settings import AnalysisSettings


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


def smoothed(y: np.ndarray, n: int) -> np.ndarray:
    """``y`` smoothed by a centred moving average of ``n`` samples (``smoothing_points``;
    ``y`` itself for ``n`` <= 1); used to locate the regions only, never for a value."""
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


def _region_samples(xs: np.ndarray, Fr: np.ndarray, Ff: float, s: AnalysisSettings,
                    name: str, linear_range_mm: tuple[float, float] | None,
                    notes: list[str]) -> tuple[np.ndarray | slice, str]:
    """The samples of the linear region (a slice, a view, where the region is contiguous)
    and the method's words: a manual range, the force band, or the stiffest window."""
    xf = float(xs[-1])
    if linear_range_mm is not None:
        a_mm, b_mm = linear_range_mm
        if a_mm >= xf:
            raise AnalysisError(f"{name}: the manual linear region {a_mm:g} to {b_mm:g} mm lies "
                                f"past the failure elongation ({xf:.4g} mm from the load-bearing "
                                "zero); fix linear_start_mm and linear_end_mm (elongation from "
                                "the zero)")
        if a_mm < 0 or b_mm > xf:
            notes.append(f"the manual linear region {a_mm:g} to {b_mm:g} mm reaches beyond the "
                         f"loading curve (0 to {xf:.4g} mm from the load-bearing zero): fitted "
                         f"from {max(a_mm, 0.0):g} to {min(b_mm, xf):.4g} mm")
        return np.flatnonzero((xs >= a_mm) & (xs <= b_mm)), "manual"
    if s.linear_method == "force-band":
        lo, hi = s.force_band
        a = int(np.argmax(Fr >= lo * Ff))
        over = np.flatnonzero(Fr[a:] > hi * Ff)
        b = a + int(over[0]) - 1 if over.size else len(Fr) - 1
        return slice(a, b + 1), f"force-band {lo:g}-{hi:g}"  # a view, not an index array
    a, b = _max_slope_window(xs, Fr, s.window_fraction * xf)
    return slice(a, b + 1), f"max-slope window {s.window_fraction:g}"


@dataclass(frozen=True)
class LinearRegion:
    """The linear region of a loading curve and its least-squares line F = k·ΔL + c.

    Attributes
    ----------
    start, end : int
        First and last sample of the region (indices of the curve from the zero).
    stiffness_N_per_mm, intercept_N : float
        Slope k (N/mm) and intercept c (N; ΔL from the load-bearing zero).
    r2 : float
        Coefficient of determination of the line.
    method : str
        How the region was chosen (``manual``, ``force-band 0.2-0.8``, ...).
    """

    start: int
    end: int
    stiffness_N_per_mm: float
    intercept_N: float
    r2: float
    method: str


def linear_region(xs: np.ndarray, Fs: np.ndarray, Fr: np.ndarray, Ff: float,
                  s: AnalysisSettings, name: str = "curve",
                  linear_range_mm: tuple[float, float] | None = None,
                  notes: list[str] | None = None) -> LinearRegion:
    """The linear region (step 3 of the module docstring) of the loading curve from the zero.

    Parameters
    ----------
    xs, Fs : numpy.ndarray
        Elongation from the load-bearing zero (mm) and force (N), up to failure.
    Fr : numpy.ndarray
        ``Fs`` smoothed (``smoothing_points``): locates the region; the line is fitted to
        the raw ``Fs``.
    Ff : float
        Failure force (N).
    s : AnalysisSettings
    name : str
        Used in messages.
    linear_range_mm : (float, float), optional
        Manual region, elongation from the zero (mm).
    notes : list of str, optional
        Receives a note when a manual region reaches beyond the curve.

    Returns
    -------
    LinearRegion
    """
    notes = [] if notes is None else notes
    idx, method = _region_samples(xs, Fr, Ff, s, name, linear_range_mm, notes)
    xl, Fl = xs[idx], Fs[idx]
    if xl.size < 3:
        raise AnalysisError(f"{name}: only {xl.size} points in the linear region "
                            f"({method}); widen it or record more points")
    k, c, r2 = _ols(xl, Fl)
    if isinstance(idx, slice):
        a_i, b_i = int(idx.start), int(idx.stop) - 1
    else:
        a_i, b_i = int(idx[0]), int(idx[-1])
    return LinearRegion(a_i, b_i, k, c, r2, method)


def yield_point(xs: np.ndarray, Fs: np.ndarray, Fr: np.ndarray, region: LinearRegion,
                Ff: float, length_mm: float, s: AnalysisSettings,
                notes: list[str] | None = None) -> tuple[float, float, float]:
    """The yield point (step 4 of the module docstring): tolerance or offset method.

    Parameters
    ----------
    xs, Fs, Fr : numpy.ndarray
        Elongation from the zero (mm), force and smoothed force (N), up to failure.
    region : LinearRegion
    Ff : float
        Failure force (N), the yield force when the offset line is never met.
    length_mm : float
        Resting length L0 (mm): the offset is ``yield_offset`` × L0.
    s : AnalysisSettings
    notes : list of str, optional
        Receives a note when the offset line is never met.

    Returns
    -------
    (float, float, float)
        Yield elongation from the zero (mm), yield force (N), and the offset line's shift
        (mm; 0 for the tolerance method).
    """
    notes = [] if notes is None else notes
    k, c, b_i = region.stiffness_N_per_mm, region.intercept_N, region.end
    xf = float(xs[-1])
    if s.yield_method != "offset":
        yl = Fr[b_i + 1:] < (1.0 - s.yield_tolerance) * (k * xs[b_i + 1:] + c)
        y_i = b_i + 1 + int(np.argmax(yl)) if yl.any() else len(xs) - 1
        return float(xs[y_i]), float(Fs[y_i]), 0.0
    shift = s.yield_offset * length_mm
    g = Fr[b_i:] - (k * (xs[b_i:] - shift) + c)  # > 0 above the shifted line
    cross = np.flatnonzero((g[:-1] > 0) & (g[1:] <= 0))
    if not cross.size:
        notes.append(f"offset yield: the curve never meets the linear fit shifted by "
                     f"{s.yield_offset:g} strain ({shift:.4g} mm); yield taken at failure")
        return xf, Ff, shift
    j = b_i + int(cross[0])
    g0, g1 = float(g[j - b_i]), float(g[j + 1 - b_i])
    yield_x = float(xs[j] + (xs[j + 1] - xs[j]) * g0 / (g0 - g1))
    return yield_x, float(k * (yield_x - shift) + c), shift
