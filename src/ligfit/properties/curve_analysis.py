"""The analysis of one force-elongation curve (ligfit/docs/model.md, "Properties"): its
failure point, load-bearing zero, linear region, toe end and yield, and the properties
from them (:func:`analyze_curve`, a :class:`CurveAnalysis`).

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
   With a local strain channel (extensometer, video, DIC; ``strain_source = "local"``, the
   default when there is one) ε, E (least squares of σ on the local strain over the same
   samples), u = ∫σ dε and the yield strain come from it instead
   (:mod:`ligfit.properties.strain`); ``modulus_strain_window`` gives E over a strain
   window instead of the linear region.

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

Each step is a function of its own (:func:`failure_point`, :func:`load_bearing_zero`,
:func:`linear_region`, :func:`yield_point`); :mod:`ligfit.properties` applies them to the
specimens of a study.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field, replace
from typing import Any

import numpy as np

from ..core.settings import AnalysisSettings
from .linear_region import linear_region, smoothed, yield_point
from .points import failure_point, load_bearing_zero, refuse_spike, remove_spikes
from .strain import loading_strain, material_properties

PROPERTY_COLUMNS = (
    "failure_force_N", "failure_elongation_mm", "stiffness_N_per_mm", "energy_to_failure_Nmm",
    "failure_stress_MPa", "failure_strain", "youngs_modulus_MPa",
    "strain_energy_density_mJ_per_mm3",
)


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
    #: the strain of the material properties: ``local`` (extensometer, video) or
    #: ``crosshead`` (elongation / L0)
    strain_source: str = "crosshead"
    #: ``crosshead`` when the local strain ended before failure (else ``strain_source``)
    failure_strain_source: str = "crosshead"
    #: strain at the yield point, on the strain source
    yield_strain: float = float("nan")
    #: how the modulus was found (the linear region or a strain window, and the strain)
    modulus_method: str = ""
    #: local over crosshead strain at failure (NaN without a local strain to failure)
    local_failure_ratio: float = float("nan")

    def properties(self) -> dict[str, float]:
        """The eight properties of ligfit/docs/model.md."""
        return {k: getattr(self, k) for k in PROPERTY_COLUMNS}

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["warnings"] = "; ".join(self.warnings)
        return d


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


def analyze_curve(elongation_mm: np.ndarray, force_N: np.ndarray, length_mm: float,
                  area_mm2: float, settings: AnalysisSettings | None = None,
                  linear_range_mm: tuple[float, float] | None = None,
                  name: str = "curve", failure_test: bool = True,
                  zero_mm: float | None = None, failure_mm: float | None = None,
                  local_strain: np.ndarray | None = None) -> CurveAnalysis:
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
    local_strain : array_like, optional
        The local strain (extensometer, video, DIC; fraction, NaN where missing) at the
        same samples: the material properties come from it
        (:mod:`ligfit.properties.strain`); None: from the elongation / L0.

    Returns
    -------
    CurveAnalysis
    """
    s = settings or AnalysisSettings()
    x = np.asarray(elongation_mm, dtype=float)
    F = np.asarray(force_N, dtype=float)
    notes: list[str] = []
    if failure_mm is None and F.size >= 10:
        peak = float(np.max(F))
        if peak > 0:
            refuse_spike(F, peak, name)  # an overflow value alone at the top is refused
        F = remove_spikes(F, int(np.argmax(F)), name, x, notes)
    i_fail, Ff, has_drop = failure_point(x, F, s, name, failure_test, failure_mm, notes)
    zero = load_bearing_zero(x, F, i_fail, Ff, s, name, zero_mm, linear_range_mm, notes)
    xs, Fs = zero.elongation_mm, zero.force_N
    xf = float(xs[-1])
    energy = float(np.trapezoid(Fs, xs))
    Fr = smoothed(Fs, s.smoothing_points)
    region = linear_region(xs, Fs, Fr, Ff, s, name, linear_range_mm, notes)
    k, c = region.stiffness_N_per_mm, region.intercept_N
    yield_x, yield_F, shift = yield_point(xs, Fs, Fr, region, Ff, length_mm, s, notes)
    eps = before = None
    if local_strain is not None:
        loc = np.asarray(local_strain, float)
        eps = loading_strain(loc, x, zero, i_fail)
        before = (loc[: zero.index], F[: zero.index], eps.size != i_fail + 1 - zero.index)
    mat = material_properties(xs, Fs, eps, (region.start, region.end, region.method, k),
                              yield_x, energy, length_mm, area_mm2, s.modulus_strain_window,
                              s.modulus_window_method, name, notes, before)
    res = CurveAnalysis(
        failure_force_N=Ff, failure_elongation_mm=xf, stiffness_N_per_mm=k,
        energy_to_failure_Nmm=energy, failure_stress_MPa=Ff / area_mm2,
        failure_strain=mat.failure_strain, youngs_modulus_MPa=mat.youngs_modulus_MPa,
        strain_energy_density_mJ_per_mm3=mat.strain_energy_density_mJ_per_mm3,
        linear_start_mm=float(xs[region.start]), linear_end_mm=float(xs[region.end]),
        linear_r2=region.r2, linear_method=region.method, toe_end_mm=region.toe_end_mm,
        yield_elongation_mm=yield_x, yield_force_N=yield_F, zero_offset_mm=zero.offset_mm,
        zero_index=zero.index, failure_index=i_fail, has_failure_drop=has_drop,
        warnings=tuple(notes), linear_intercept_N=c,
        yield_method=(f"offset {s.yield_offset:g}" if s.yield_method == "offset"
                      else f"tolerance {s.yield_tolerance:.0%}"),
        yield_offset_mm=shift, strain_source=mat.strain_source,
        failure_strain_source=mat.failure_strain_source, yield_strain=mat.yield_strain,
        modulus_method=mat.modulus_method, local_failure_ratio=mat.local_failure_ratio)
    return replace(res, warnings=res.warnings + tuple(
        plausibility_warnings(res, len(F), s, failure_test)))
