"""The strain of the material properties: the export's local strain channel (extensometer,
video, DIC) or the crosshead elongation / L0, and the modulus over a strain window.

Structural properties (force, elongation, stiffness, energy) always come from the crosshead
elongation.  Material properties (failure strain, Young's modulus, strain energy density,
yield strain) come from the *strain source* (``[analysis] strain_source``): by default the
local strain when the export has one, else ΔL/L0 from the load-bearing zero.

The local strain is used as recorded, on the channel's own zero (the extensometer is
balanced before the test, as the vendor's software reports it); the crosshead strain is
measured from the load-bearing zero.  A local channel that ends before failure (an
extensometer removed, the video lost) is found by :func:`local_end`; a property that needs
it beyond that point falls back to the crosshead, and a note says so.

:func:`window_modulus` is the modulus of the test standards (ISO 527-1, ASTM D638): over a
strain window ``[low, high]`` (``[analysis] modulus_strain_window``), the least-squares line
of stress on strain through the samples in the window (``regression``) or the chord between
the stresses interpolated at its two ends (``chord``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..core.errors import AnalysisError
from .points import LoadBearingZero

#: A local strain that stops changing for at least this many samples ...
FROZEN_SAMPLES = 5
#: ... while the crosshead moves on by more than this fraction of the failure elongation
#: has frozen (an extensometer removed, its value held).
FROZEN_MOVE_FRACTION = 0.02
#: A local strain that falls below this fraction of its largest value so far while the
#: specimen is loaded has been reset (an extensometer removed, its channel back to zero).
RESET_FRACTION = 0.5
#: Local and crosshead strains further apart than this (relative) are both shown.
STRAIN_DIFFERENCE = 0.05


def loading_strain(local: np.ndarray, x: np.ndarray, zero: LoadBearingZero, i_fail: int
                   ) -> np.ndarray:
    """The local strain at the samples of the loading curve from the zero (``zero``'s
    elongation and force): the zero's own point interpolated on the recorded elongation,
    then the recorded samples to failure.

    Parameters
    ----------
    local, x : numpy.ndarray
        The recorded local strain (fraction) and elongation (mm), sample by sample.
    zero : LoadBearingZero
        The load-bearing zero (:func:`ligfit.properties.points.load_bearing_zero`).
    i_fail : int
        Index of the failure sample.
    """
    j = zero.index
    n = zero.elongation_mm.size
    tail = local[j: i_fail + 1]
    if n == tail.size:  # the curve starts loaded: no interpolated first point
        return tail.astype(float)
    x0 = zero.offset_mm
    dx = float(x[j] - x[j - 1]) if j > 0 else 0.0
    t = (x0 - float(x[j - 1])) / dx if dx > 0 else 1.0
    first = float(local[j - 1] + t * (local[j] - local[j - 1])) if j > 0 else float(local[j])
    return np.concatenate([[first], tail]).astype(float)


def local_end(eps: np.ndarray, xs: np.ndarray) -> tuple[int, str]:
    """The last sample of the loading curve at which the local strain still measures, and
    why it ends there ('' when it measures up to failure).

    It ends at its first missing value, where it falls back below
    :data:`RESET_FRACTION` of its largest value so far (reset to zero), or where it stops
    changing for :data:`FROZEN_SAMPLES` samples or more up to failure while the crosshead
    moves on by more than :data:`FROZEN_MOVE_FRACTION` of the failure elongation (frozen).
    """
    n = eps.size
    end, why = n - 1, ""
    missing = np.flatnonzero(~np.isfinite(eps))
    if missing.size:
        end, why = int(missing[0]) - 1, "no values"
    e = eps[: end + 1]
    if e.size >= 2:
        top = np.maximum.accumulate(e)
        big = RESET_FRACTION * float(np.max(e))  # a fall from near the top, not noise at zero
        reset = np.flatnonzero((top > 0) & (top >= big) & (e < RESET_FRACTION * top))
        if reset.size:
            end, why = int(reset[0]) - 1, "reset (it fell back towards zero)"
            e = eps[: end + 1]
    if e.size > FROZEN_SAMPLES:
        tol = 1e-12 + 1e-9 * float(np.max(np.abs(e)))
        moving = np.flatnonzero(np.abs(np.diff(e)) > tol)
        last = int(moving[-1]) + 1 if moving.size else 0  # last sample that changed
        span = float(xs[-1] - xs[0]) or 1.0
        if (e.size - 1 - last >= FROZEN_SAMPLES
                and float(xs[end] - xs[last]) > FROZEN_MOVE_FRACTION * span):
            end, why = last, "frozen (it stopped changing while the crosshead moved on)"
    return max(end, -1), why


def _ols_slope(x: np.ndarray, y: np.ndarray) -> float:
    dx = x - x.mean()
    sxx = float(dx @ dx)
    if not sxx > 0:
        raise AnalysisError("the strain does not change over the modulus samples")
    return float(dx @ (y - y.mean())) / sxx


def regression_modulus(strain: np.ndarray, stress_MPa: np.ndarray) -> float:
    """Slope (MPa) of the least-squares line of stress on strain."""
    return _ols_slope(np.asarray(strain, float), np.asarray(stress_MPa, float))


def _stress_at(strain: np.ndarray, stress: np.ndarray, target: float) -> float | None:
    """The stress where the strain first reaches ``target``, interpolated linearly between
    the two samples that straddle it (None when it never does, or starts above it)."""
    at = np.flatnonzero(strain >= target)
    if not at.size or at[0] == 0 and strain[0] > target:
        return None
    k = int(at[0])
    if k == 0 or strain[k] == target:
        return float(stress[k])
    e0, e1 = float(strain[k - 1]), float(strain[k])
    return float(stress[k - 1] + (stress[k] - stress[k - 1]) * (target - e0) / (e1 - e0))


@dataclass(frozen=True)
class WindowModulus:
    """The modulus over a strain window: its value (MPa), method words and samples used."""

    modulus_MPa: float
    method: str
    n: int


def window_modulus(strain: np.ndarray, stress_MPa: np.ndarray, window: tuple[float, float],
                   method: str, source: str, name: str = "curve") -> WindowModulus:
    """Young's modulus over the strain window ``window`` = (low, high).

    Parameters
    ----------
    strain, stress_MPa : numpy.ndarray
        The loading curve up to failure (or up to where the strain still measures).
    window : (float, float)
        Strains (fractions) of the window.
    method : {"regression", "chord"}
        Least-squares line through the samples with low <= strain <= high, or the chord
        (σ(high) − σ(low)) / (high − low) with σ interpolated at both ends.
    source : str
        ``local`` or ``crosshead`` (for the method words).
    name : str
        Used in messages.

    Raises
    ------
    AnalysisError
        When the curve does not reach the window, or fewer than 3 samples lie in it
        (regression).
    """
    lo, hi = window
    e = np.asarray(strain, float)
    s = np.asarray(stress_MPa, float)
    words = f"strain window {lo:g}-{hi:g} ({method}, {source} strain)"
    top = float(np.nanmax(e)) if e.size else float("nan")
    if not top >= hi:
        raise AnalysisError(f"{name}: the {source} strain reaches {top:.4g}, below the end of "
                            f"the modulus strain window {hi:g}; lower [analysis] "
                            "modulus_strain_window")
    if method == "chord":
        s_lo, s_hi = _stress_at(e, s, lo), _stress_at(e, s, hi)
        if s_lo is None or s_hi is None:
            raise AnalysisError(f"{name}: the {source} strain starts at {float(e[0]):.4g}, above "
                                f"the start of the modulus strain window {lo:g}; raise "
                                "[analysis] modulus_strain_window")
        return WindowModulus((s_hi - s_lo) / (hi - lo), words, 2)
    inside = np.flatnonzero((e >= lo) & (e <= hi))
    if inside.size < 3:
        raise AnalysisError(f"{name}: only {inside.size} samples lie in the modulus strain "
                            f"window {lo:g}-{hi:g} ({source} strain); widen it, record more "
                            "points, or set modulus_window_method = \"chord\"")
    return WindowModulus(regression_modulus(e[inside], s[inside]), words, int(inside.size))


def strain_at_elongation(xs: np.ndarray, eps: np.ndarray, x_mm: float) -> float:
    """The strain ``eps`` where the elongation ``xs`` first reaches ``x_mm``, interpolated
    between the two samples that straddle it."""
    at = np.flatnonzero(xs >= x_mm)
    if not at.size:
        return float(eps[-1])
    k = int(at[0])
    if k == 0 or xs[k] == x_mm:
        return float(eps[k])
    t = (x_mm - float(xs[k - 1])) / float(xs[k] - xs[k - 1])
    return float(eps[k - 1] + t * (eps[k] - eps[k - 1]))


@dataclass(frozen=True)
class MaterialProperties:
    """The material properties of one curve and where their strain came from.

    Attributes
    ----------
    failure_strain, youngs_modulus_MPa, strain_energy_density_mJ_per_mm3, yield_strain
        As in ligfit/docs/model.md, on the strain source.
    strain_source : str
        ``local`` or ``crosshead``: the strain the material properties use.
    failure_strain_source : str
        ``crosshead`` when a local channel ended before failure (else as ``strain_source``).
    modulus_method : str
        Words: the linear region or the strain window, and the strain used.
    local_failure_ratio : float
        Local over crosshead strain at failure (NaN without a local strain up to failure).
    """

    failure_strain: float
    youngs_modulus_MPa: float
    strain_energy_density_mJ_per_mm3: float
    yield_strain: float
    strain_source: str
    failure_strain_source: str
    modulus_method: str
    local_failure_ratio: float = float("nan")


def material_properties(xs: np.ndarray, Fs: np.ndarray, eps_local: np.ndarray | None,
                        region: tuple[int, int, str, float], yield_mm: float, energy_Nmm: float,
                        length_mm: float, area_mm2: float,
                        window: tuple[float, float] | None, window_method: str,
                        name: str, notes: list[str],
                        before: tuple[np.ndarray, np.ndarray, bool] | None = None
                        ) -> MaterialProperties:
    """Failure strain, modulus, strain energy density and yield strain of a loading curve
    from the local strain (``eps_local``, aligned with ``xs``; None: the crosshead).

    Parameters
    ----------
    xs, Fs : numpy.ndarray
        Elongation from the load-bearing zero (mm) and force (N), up to failure.
    eps_local : numpy.ndarray or None
        The local strain at the same samples (:func:`loading_strain`), or None.
    region : (int, int, str, float)
        First and last sample of the linear region, its method words and its stiffness
        (N/mm; the crosshead modulus is k·L0/A).
    yield_mm : float
        Yield elongation from the zero (mm).
    energy_Nmm : float
        Energy to failure (N·mm).
    length_mm, area_mm2 : float
        L0 (mm) and A (mm²).
    window : (float, float) or None
        ``modulus_strain_window``; None: the modulus over the linear region.
    window_method : str
        ``regression`` or ``chord``.
    name : str
        Used in messages.
    notes : list of str
        Receives the notes (a local channel that ends, a fallback, strains that differ).
    before : (numpy.ndarray, numpy.ndarray, bool), optional
        The local strain and force (N) of the recorded samples before the load-bearing zero,
        and whether the first loading sample is the interpolated zero (not a recorded
        one): the strain window of a local strain is taken on the recorded samples from the
        start of the record (the channel has its own zero), the crosshead's from the
        load-bearing zero.
    """
    a, b, region_words, k = region
    stress = Fs / area_mm2
    eps_x = xs / length_mm
    if eps_local is None:
        if window is not None:
            wm = window_modulus(eps_x, stress, window, window_method, "crosshead", name)
            E, how = wm.modulus_MPa, wm.method
        else:
            E = k * length_mm / area_mm2
            how = f"linear region ({region_words}, crosshead strain)"
        return MaterialProperties(
            failure_strain=float(xs[-1]) / length_mm, youngs_modulus_MPa=E,
            strain_energy_density_mJ_per_mm3=energy_Nmm / (area_mm2 * length_mm),
            yield_strain=yield_mm / length_mm, strain_source="crosshead",
            failure_strain_source="crosshead", modulus_method=how)
    end, why = local_end(eps_local, xs)
    n = xs.size
    full = end == n - 1
    if not full:
        at = f"{float(xs[max(end, 0)]):.4g} mm" if end >= 0 else "the load-bearing zero"
        notes.append(f"the local strain ends before failure: {why} from {at} (elongation "
                     f"from the zero; {float(xs[-1]):.4g} mm at failure)")
    e = eps_local
    # failure strain and strain energy density need the local strain up to failure
    if full:
        eps_f = float(e[-1])
        sed = float(np.trapezoid(stress, e))
        f_src = "local"
        ratio = eps_f / float(eps_x[-1]) if eps_x[-1] > 0 else float("nan")
        if abs(ratio - 1.0) > STRAIN_DIFFERENCE:
            notes.append(f"local and crosshead strain differ at failure: local {eps_f:.4g}, "
                         f"crosshead {float(eps_x[-1]):.4g} ({ratio:.3g} x): material "
                         "properties from the local strain (grip slip or insertion "
                         "compliance in the crosshead?); the QA figure shows both")
    else:
        eps_f = float(xs[-1]) / length_mm
        sed = energy_Nmm / (area_mm2 * length_mm)
        f_src = "crosshead"
        ratio = float("nan")
        notes.append("failure strain and strain energy density from the crosshead "
                     "(elongation / L0): the local strain does not reach the failure point")
    # modulus: the local strain over the region or window, where it still measures
    if window is not None:
        try:
            e_w, s_w = e[: end + 1], stress[: end + 1]
            if before is not None:  # the recorded samples from the start of the record
                b_eps, b_F, interpolated = before
                k0 = 1 if interpolated else 0
                e_w = np.concatenate([b_eps, e_w[k0:]])
                s_w = np.concatenate([b_F / area_mm2, s_w[k0:]])
            wm = window_modulus(e_w, s_w, window, window_method, "local", name)
            E, how = wm.modulus_MPa, wm.method
        except AnalysisError:
            if full:
                raise
            wm = window_modulus(eps_x, stress, window, window_method, "crosshead", name)
            E, how = wm.modulus_MPa, wm.method
            notes.append("modulus from the crosshead strain: the local strain ends before "
                         "the end of the modulus strain window")
    else:
        last = min(b, end)
        if last - a + 1 >= 3:
            E = regression_modulus(e[a: last + 1], stress[a: last + 1])
            how = f"linear region ({region_words}, local strain)"
            if last < b:
                how += f", up to sample {last - a + 1} of {b - a + 1} (the local strain ends)"
                notes.append("modulus from the part of the linear region the local strain "
                             "still measures")
        else:
            E = k * length_mm / area_mm2
            how = f"linear region ({region_words}, crosshead strain)"
            notes.append("modulus from the crosshead strain: the local strain ends before "
                         "the linear region")
    # yield strain: the local strain at the yield point, where it still measures
    if end >= 0 and yield_mm <= float(xs[end]):
        y_eps = strain_at_elongation(xs[: end + 1], e[: end + 1], yield_mm)
    else:
        y_eps = yield_mm / length_mm
        notes.append("yield strain from the crosshead: the local strain ends before the "
                     "yield point")
    return MaterialProperties(
        failure_strain=eps_f, youngs_modulus_MPa=E, strain_energy_density_mJ_per_mm3=sed,
        yield_strain=y_eps, strain_source="local", failure_strain_source=f_src,
        modulus_method=how, local_failure_ratio=ratio)
