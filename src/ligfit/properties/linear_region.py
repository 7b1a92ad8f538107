"""The linear region and the yield point of a loading curve (steps 3 and 4 of
:mod:`ligfit.properties.curve_analysis`): a least-squares line through the force band, the stiffest
window or a manual range, and the yield by the tolerance or the offset method.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from ..core.errors import AnalysisError
from ..core.noise import noise_sd

if TYPE_CHECKING:  # annotations only (issue 38: the import chain)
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
    toe_end_mm : float
        Where the toe ends (mm from the load-bearing zero, :func:`toe_end`): where the curve
        joins the line of its linear part (this region's, or the stiffest window's when the
        force band is curved).
    """

    start: int
    end: int
    stiffness_N_per_mm: float
    intercept_N: float
    r2: float
    method: str
    toe_end_mm: float = float("nan")


#: a band's quadratic term is significant beyond this many standard errors (from the
#: curve's robust noise SD) ...
CURVATURE_T = 5.0
#: ... and names the band as curved when its slope changes by more than this fraction across it
CURVATURE_SLOPE_CHANGE = 0.1
#: ... and a curved band is named when the stiffest window's stiffness differs from the band's
#: by more than this fraction (a few per cent separate any two definitions on a real curve)
CURVATURE_STIFFNESS_CHANGE = 0.075


def band_curvature(xl: np.ndarray, Fl: np.ndarray, sigma: float) -> tuple[float, float]:
    """The curvature of a region's force: (relative slope change across it, t statistic).

    A least-squares quadratic F = a + b·u + q·u² in u ∈ [−1, 1] (the region's elongation
    mapped onto it) has slope b ± 2q at the region's ends; the relative change is 4q/b
    (> 0: steeper at the end, a toe reaching into it; < 0: yield).  The t statistic is q over
    its standard error for white noise of SD ``sigma`` (N; infinite when ``sigma`` is 0 and
    q is not).
    """
    lo, hi = float(xl[0]), float(xl[-1])
    if not hi > lo or xl.size < 5:
        return 0.0, 0.0
    u = (2.0 * xl - (lo + hi)) / (hi - lo)
    V = np.column_stack([np.ones_like(u), u, u * u])
    coef, *_ = np.linalg.lstsq(V, Fl, rcond=None)
    b, q = float(coef[1]), float(coef[2])
    change = 4.0 * q / b if b != 0 else 0.0
    try:
        se = sigma * float(np.sqrt(np.linalg.inv(V.T @ V)[2, 2]))
    except np.linalg.LinAlgError:
        return change, 0.0
    t = abs(q) / se if se > 0 else (np.inf if abs(q) > 1e-9 * abs(b) else 0.0)
    return change, float(t)


#: the toe end is found on the distance above the line smoothed over this many samples
TOE_SMOOTHING = 11


def toe_end(xs: np.ndarray, Fs: np.ndarray, k: float, c: float, end: int, Ff: float,
            sigma: float) -> float:
    """Where the toe ends (mm from the load-bearing zero): where the curve joins the line
    F = k·ΔL + c of its linear part.

    A convex toe lies above the tangent line of its linear part and joins it with a
    continuous slope, so its distance above the line falls as the square of the distance to
    the join: gap(ΔL) ≈ a·(ΔL_t − ΔL)², and √gap is a straight line that reaches zero at
    ΔL_t.  The gap is smoothed over :data:`TOE_SMOOTHING` samples (a noisy curve only);
    ΔL_t is the zero of a least-squares line through √gap over the approach: the samples, up
    to the linear part's last sample ``end``, from the last whose gap exceeds
    hi = max(2 % of Ff, 4·lo) to the first after it below lo = max(3σ, 0.1 % of Ff)
    (σ the robust noise SD), with a gap between lo and hi.  Fewer than 4 such samples, or no
    zero in the curve: the last sample up to ``end`` whose gap exceeds ``lo`` (the first
    sample when none does).
    """
    lo = max(3.0 * sigma, 1e-3 * Ff)
    hi = max(0.02 * Ff, 4.0 * lo)
    gap = Fs[: end + 1] - (k * xs[: end + 1] + c)
    w = min(TOE_SMOOTHING, end // 40)  # a coarse curve: fewer (its toe has few samples)
    gs = smoothed(gap, w) if sigma > 1e-9 * Ff and w > 1 else gap
    deep = np.flatnonzero(gs > hi)
    a = int(deep[-1]) if deep.size else 0
    near = np.flatnonzero(gs[a:] < lo)
    b = a + int(near[0]) if near.size else end
    sel = np.arange(a, b)
    sel = sel[(gs[sel] >= lo) & (gs[sel] <= hi)]
    if sel.size >= 4:
        slope, icpt = np.polyfit(xs[sel], np.sqrt(gs[sel]), 1)
        if slope < 0:
            xt = -icpt / slope
            if float(xs[0]) <= xt <= float(xs[end]):
                return float(xt)
    out = np.flatnonzero(gs > lo)
    return float(xs[int(out[-1])]) if out.size else float(xs[0])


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
    sigma = noise_sd(Fs)
    k_lin, c_lin, end_lin = k, c, b_i
    better = None
    if method.startswith("force-band"):
        change, t = band_curvature(xl, Fl, sigma)
        if t > CURVATURE_T and abs(change) > CURVATURE_SLOPE_CHANGE:
            better = _better_region(xs, Fs, Fr, s, name)
    if better is not None:
        # a curved band: the toe ends where the curve joins the stiffest window's line
        a2, b2, k2, c_lin = better
        k_lin, end_lin = k2, b2
        if abs(k2 / k - 1) > CURVATURE_STIFFNESS_CHANGE:
            cause = ("the toe reaches into it" if change > 0
                     else "it reaches into the yield region")
            # a noise-free record makes t astronomically large: say so, not the count
            beyond = (f"{t:.0f} standard errors of its quadratic term from the noise of "
                      f"{sigma:.3g} N" if t < 1e4 else
                      f"its quadratic term far beyond the noise of {sigma:.3g} N")
            notes.append(
                f"curved linear region: the force band's slope changes by {change:+.0%} "
                f"across it ({beyond}): {cause}, so its stiffness {k:.4g} N/mm is not "
                f"the linear part's; the stiffest window ({float(xs[a2]):.4g}-"
                f"{float(xs[b2]):.4g} mm from the zero, width window_fraction "
                f"{s.window_fraction:g}) gives {k2:.4g} N/mm ({k2 / k - 1:+.1%}): set "
                "linear_method = \"max-slope\", another force_band, or the region by hand "
                "(linear_start_mm, linear_end_mm)")
    toe = toe_end(xs, Fs, k_lin, c_lin, end_lin, Ff, sigma)
    return LinearRegion(a_i, b_i, k, c, r2, method, toe)


def _better_region(xs: np.ndarray, Fs: np.ndarray, Fr: np.ndarray, s: AnalysisSettings,
                   name: str) -> tuple[int, int, float, float] | None:
    """The stiffest window (``max-slope``) of the loading curve, named when a force band is
    curved: its first and last sample, slope (N/mm) and intercept (N); None when the curve
    is too short for it."""
    try:
        a, b = _max_slope_window(xs, Fr, s.window_fraction * float(xs[-1]))
        k, c, _ = _ols(xs[a:b + 1], Fs[a:b + 1])
    except AnalysisError:
        return None
    return a, b, k, c


#: the offset-yield crossing is located on a force whose noise is at most this fraction of
#: the offset line's distance k·offset·L0 below the linear fit (10 noise SDs from a crossing);
#: a noisier curve is named in a note
OFFSET_NOISE_RATIO = 0.1


def _offset_yield_force(Fs: np.ndarray, Fr: np.ndarray, gap_N: float, s: AnalysisSettings,
                        notes: list[str]) -> np.ndarray:
    """The force on which the offset-yield crossing is located: ``Fr`` (smoothed by
    ``smoothing_points``), or, when the curve's robust noise SD σ
    (:func:`ligfit.core.noise.noise_sd`) exceeds :data:`OFFSET_NOISE_RATIO` × ``gap_N``
    (k·offset·L0, the distance of the offset line below the linear fit), ``Fs`` smoothed by
    a centred moving average of n = ⌈(σ / (ratio·gap))²⌉ samples, so that a noise dip does
    not reach the line (at most a tenth of the curve), named in ``notes``."""
    sigma = noise_sd(Fs)
    if not gap_N > 0 or not sigma > OFFSET_NOISE_RATIO * gap_N:
        return Fr
    n_need = int(np.ceil((sigma / (OFFSET_NOISE_RATIO * gap_N)) ** 2))
    n = max(min(n_need, max(Fs.size // 10, 1)), s.smoothing_points)
    capped = ("" if n >= n_need else
              f" (capped at a tenth of the curve: {n_need} would be needed, so the "
              "crossing may still be a noise dip)")
    notes.append(f"offset yield: the force noise ({sigma:.3g} N SD) is more than a tenth "
                 f"of the offset line's distance below the linear fit (k·offset·L0 = "
                 f"{gap_N:.3g} N); the crossing was located on the force smoothed over "
                 f"{n} samples{capped}: check it on the QA figure, or raise yield_offset")
    return smoothed(Fs, n) if n > s.smoothing_points else Fr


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
    Fr_in = Fr
    Fr = _offset_yield_force(Fs, Fr, k * shift, s, notes)
    g = Fr[b_i:] - (k * (xs[b_i:] - shift) + c)  # > 0 above the shifted line
    cross = np.flatnonzero((g[:-1] > 0) & (g[1:] <= 0))
    if not cross.size:
        notes.append(f"offset yield: the curve never meets the linear fit shifted by "
                     f"{s.yield_offset:g} strain ({shift:.4g} mm); yield taken at failure")
        return xf, Ff, shift
    j = b_i + int(cross[0])
    g0, g1 = float(g[j - b_i]), float(g[j + 1 - b_i])
    yield_x = float(xs[j] + (xs[j + 1] - xs[j]) * g0 / (g0 - g1))
    if Fr is not Fr_in:  # noisy: the root of a local quadratic through the raw force
        yield_x = _refined_crossing(xs, Fs - (k * (xs - shift) + c), g, b_i, j, k * shift,
                                    yield_x)
    return yield_x, float(k * (yield_x - shift) + c), shift


def _refined_crossing(xs: np.ndarray, g_raw: np.ndarray, g_s: np.ndarray, b_i: int, j: int,
                      gap_N: float, x_cross: float) -> float:
    """The offset-yield crossing of a noisy curve: the root, nearest to the crossing
    ``x_cross`` of the smoothed force, of a least-squares quadratic through the raw distance
    ``g_raw`` (N) above the offset line over the samples where the smoothed distance ``g_s``
    (from sample ``b_i`` on) goes from +``gap_N`` to −``gap_N`` around the crossing sample
    ``j``.  The first crossing of a smoothed force is still pulled early by its remaining
    noise; the fit uses every sample of the approach and is not.  ``x_cross`` when the
    window holds fewer than 6 samples or the quadratic has no root in it."""
    jj = j - b_i
    above = np.flatnonzero(g_s[: jj + 1] >= gap_N)
    a = b_i + (int(above[-1]) if above.size else 0)
    below = np.flatnonzero(g_s[jj + 1:] <= -gap_N)
    b = b_i + jj + 1 + (int(below[0]) if below.size else len(g_s) - jj - 2)
    if b - a + 1 < 6:
        return x_cross
    u = xs[a:b + 1] - x_cross
    q = np.polyfit(u, g_raw[a:b + 1], 2)
    roots = np.roots(q)
    roots = roots[np.isreal(roots)].real
    roots = roots[(roots >= u[0]) & (roots <= u[-1])]
    if not roots.size:
        return x_cross
    return float(x_cross + roots[np.argmin(np.abs(roots))])
