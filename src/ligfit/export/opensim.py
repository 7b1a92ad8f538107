"""Export a fitted ligament to OpenSim: a bone-ligament-bone model with standard components.

The only module that imports ``opensim`` (the optional extra ``ligfit[opensim]``).  Two
force components, both rate-specific (the curve at the chosen nominal strain rate under
constant crosshead speed is baked in, as OpenSim's components have no strain-rate memory):

* ``Ligament`` with a ``SimmSpline`` force-length curve: normalised length l/l0 against
  force / ``pcsa_force``, ``resting_length`` = L0 in metres, ``pcsa_force`` = the peak of the
  exported curve in newtons.
* ``Blankevoort1991Ligament`` fitted (least squares) to the same force-strain curve, damping
  off (the rate is already in the curve).  Its ``linear_stiffness`` property is set in
  newtons per unit strain directly: OpenSim 4.6's force-per-length getter/setter report
  k·l0 instead of k/l0, so ligfit never uses them and checks the force OpenSim computes.
"""

from __future__ import annotations

import math
import tempfile
from pathlib import Path
from typing import Any

import numpy as np
from scipy.optimize import least_squares

from ..core.constants import DEFAULT_MAX_STRAIN, check_max_strain
from ..core.errors import LigfitError
from ..io.write import atomic_write_text
from ..models import Blankevoort
from ..models.loading import ConstantCrosshead, simulate


def _opensim() -> Any:
    try:
        import opensim
    except ImportError:
        raise LigfitError("the OpenSim export needs the opensim package, which is not "
                          "installed; install it with: pip install 'ligfit[opensim]'") from None
    # OpenSim would log into ./opensim.log (created at its first message) and at info level on
    # every model load: no file log at all, and only warnings on the console
    opensim.Logger.removeFileSink()
    opensim.Logger.setLevelString("warn")
    return opensim


def fit_blankevoort(elongation_mm: np.ndarray, force_N: np.ndarray, length_mm: float,
                    area_mm2: float) -> tuple[Blankevoort, float, float]:
    """Least-squares toe-linear (damping-free) fit to a force-elongation curve.

    Returns the model (stress form), RMSE (N) and RMSE / peak force.
    """
    eng = np.asarray(elongation_mm) / length_mm
    F = np.asarray(force_N)

    def resid(p: np.ndarray) -> np.ndarray:
        m = Blankevoort(E_MPa=float(np.exp(p[0])), transition_strain=float(np.exp(p[1])))
        return area_mm2 * m.spring_stress_MPa(eng) - F

    slope = np.polyfit(eng[len(eng) // 2:], F[len(F) // 2:], 1)[0] / area_mm2
    sol = least_squares(resid, [math.log(max(slope, 1e-3)), math.log(0.05)],
                        bounds=([math.log(1e-6), math.log(1e-4)], [math.log(1e6), math.log(2.0)]))
    m = Blankevoort(E_MPa=float(np.exp(sol.x[0])), transition_strain=float(np.exp(sol.x[1])))
    rmse = float(np.sqrt(np.mean(sol.fun**2)))
    return m, rmse, rmse / float(F.max())


def reference_slack(result: Any, *, strain_rate_per_s: float, area_mm2: float,
                    length_mm: float, max_strain: float = DEFAULT_MAX_STRAIN,
                    reference_strain: float | None = None,
                    reference_force_N: float | None = None) -> tuple[float, float]:
    """Slack (zero-force) length (mm) and reference strain of a ligament whose length in the
    model's reference pose is ``length_mm``.

    ``reference_strain`` ε_ref: slack = L / (1 + ε_ref) (the calibration of knee ligaments in
    musculoskeletal models).  ``reference_force_N`` F_ref: ε_ref is the engineering strain at
    which ligfit's predicted curve (this rate, constant crosshead speed) first carries F_ref,
    interpolated on 2001 points; the force-strain curve at a nominal rate does not depend on
    the resting length, so ε_ref does not either.  Neither: slack = L, ε_ref = 0.
    """
    if reference_strain is not None and reference_force_N is not None:
        raise LigfitError("give a reference strain or a reference force, not both")
    if reference_force_N is not None:
        if not reference_force_N > 0:
            raise LigfitError(f"the reference force must be positive; found "
                              f"{reference_force_N:g} N; give e.g. --reference-force-N 50")
        sim = simulate(result.model, ConstantCrosshead(strain_rate_per_s, max_strain=max_strain,
                                                       n=2001),
                       area_mm2=area_mm2, length_mm=length_mm)
        eps, F = sim.elongation_mm / length_mm, sim.force_N
        above = np.flatnonzero(F >= reference_force_N)
        if not above.size:
            raise LigfitError(f"the predicted curve never carries {reference_force_N:g} N up to "
                              f"{max_strain:g} strain (its peak is {float(F.max()):.4g} N); "
                              "lower --reference-force-N or raise --max-strain")
        j = int(above[0])
        if j == 0:
            ref = float(eps[0])
        else:
            ref = float(np.interp(reference_force_N, F[j - 1:j + 1], eps[j - 1:j + 1]))
        return length_mm / (1.0 + ref), ref
    if reference_strain is None:
        return length_mm, 0.0
    if not -0.5 < reference_strain < max_strain:
        raise LigfitError(f"the reference strain must lie in (-0.5, max_strain = {max_strain:g})"
                          f"; found {reference_strain:g} (a fraction, not %); give e.g. "
                          "--reference-strain 0.03")
    return length_mm / (1.0 + reference_strain), float(reference_strain)


def linear_region_stiffness(strain: np.ndarray, force_N: np.ndarray,
                            band: tuple[float, float] = (0.2, 0.8)) -> float:
    """Slope (N per unit strain) of a force-strain curve over its linear region: the
    least-squares line through the points between ``band`` fractions of its peak force (the
    default linear-region rule of :mod:`ligfit.properties`)."""
    e, F = np.asarray(strain, float), np.asarray(force_N, float)
    lo, hi = band[0] * F.max(), band[1] * F.max()
    sel = (F >= lo) & (F <= hi)
    if sel.sum() < 3:
        raise LigfitError("the exported curve has fewer than 3 points in its linear region; "
                          "raise the number of points or --max-strain")
    return float(np.polyfit(e[sel], F[sel], 1)[0])


def fit_transition(strain: np.ndarray, force_N: np.ndarray, linear_stiffness_N: float
                   ) -> tuple[float, float]:
    """Transition strain of a Blankevoort toe-linear law of the given linear stiffness
    (N per unit strain), least squares on the curve; returns it and the RMSE (N)."""
    e, F = np.asarray(strain, float), np.asarray(force_N, float)

    def resid(p: np.ndarray) -> np.ndarray:
        m = Blankevoort(E_MPa=linear_stiffness_N, transition_strain=float(np.exp(p[0])))
        return m.spring_stress_MPa(e) - F  # "area" 1 mm²: stiffness in N

    sol = least_squares(resid, [math.log(0.05)], bounds=([math.log(1e-4)], [math.log(2.0)]))
    return float(np.exp(sol.x[0])), float(np.sqrt(np.mean(sol.fun**2)))


def build_model(result: Any, *, strain_rate_per_s: float, area_mm2: float, length_mm: float,
                max_strain: float = DEFAULT_MAX_STRAIN, n_points: int = 61,
                blankevoort: bool = True, band: float | None = None,
                reference_strain: float | None = None,
                reference_force_N: float | None = None
                ) -> tuple[Any, dict[str, Any]]:
    """The OpenSim Model (femur welded to ground, tibia on a slider along the ligament axis).

    With ``band`` (a population fit), two more ``Ligament`` components carry the low and
    high curves of the band holding that fraction of specimens (``ligament_ligfit_low``,
    ``ligament_ligfit_high``); they are written with ``appliesForce`` off, so the model's
    force is the median ligament's until the user switches one of them on instead.

    With ``reference_strain`` or ``reference_force_N`` (:func:`reference_slack`),
    ``length_mm`` is the ligament's length in the model's reference pose (the slider at 0),
    where it carries that strain or force; the slack length L / (1 + ε_ref) is the
    ``Ligament``'s ``resting_length`` and the ``Blankevoort1991Ligament``'s ``slack_length``,
    and the curve is ligfit's prediction for a specimen of that resting length.  The
    Blankevoort ``linear_stiffness`` is then the slope of the predicted force-strain curve
    over its linear region (:func:`linear_region_stiffness`), in newtons per unit strain
    (OpenSim's unit for it: force per strain, not per length), and only its transition
    strain is fitted.  Without a reference both are fitted by least squares, as before.
    """
    check_max_strain(max_strain, "max_strain")
    osim = _opensim()
    for name, v in (("strain_rate_per_s", strain_rate_per_s), ("area_mm2", area_mm2),
                    ("length_mm", length_mm)):
        if not v > 0:
            raise LigfitError(f"{name} must be positive; found {v}; give a positive value")
    calibrated = reference_strain is not None or reference_force_N is not None
    reference_mm = length_mm
    length_mm, eps_ref = reference_slack(
        result, strain_rate_per_s=strain_rate_per_s, area_mm2=area_mm2, length_mm=length_mm,
        max_strain=max_strain, reference_strain=reference_strain,
        reference_force_N=reference_force_N)
    sim = simulate(result.model, ConstantCrosshead(strain_rate_per_s, max_strain=max_strain,
                                                   n=n_points),
                   area_mm2=area_mm2, length_mm=length_mm)
    L_m = length_mm / 1000.0
    F = sim.force_N
    pcsa = float(F.max())
    if not pcsa > 0:
        raise LigfitError("the predicted curve carries no force up to max_strain; raise "
                          "--max-strain")
    model = osim.Model()
    model.setName("ligfit_bone_ligament_bone")
    model.setGravity(osim.Vec3(0, 0, 0))
    femur = osim.Body("femur", 1.0, osim.Vec3(0), osim.Inertia(1e-3, 1e-3, 1e-3))
    tibia = osim.Body("tibia", 0.5, osim.Vec3(0), osim.Inertia(1e-3, 1e-3, 1e-3))
    model.addBody(femur)
    model.addBody(tibia)
    model.addJoint(osim.WeldJoint("femur_to_ground", model.getGround(), osim.Vec3(0),
                                  osim.Vec3(0), femur, osim.Vec3(0), osim.Vec3(0)))
    # slider along x: the tibia origin sits at x = L0 + q from the femur attachment
    slider = osim.SliderJoint("tibia_slider", femur, osim.Vec3(reference_mm / 1000.0, 0, 0),
                              osim.Vec3(0),
                              tibia, osim.Vec3(0), osim.Vec3(0))
    coord = slider.upd_coordinates(0)
    coord.setName("elongation")
    coord.setRangeMin(-0.5 * L_m)
    coord.setRangeMax(2.0 * L_m)
    model.addJoint(slider)

    def ligament(name: str, elongation_mm: np.ndarray, force_N: np.ndarray, peak_N: float,
                 applies_force: bool = True) -> Any:
        """An ``osim.Ligament`` femur to tibia whose force-length spline is ``force_N`` /
        ``peak_N`` against ``1 + elongation_mm / length_mm`` (slack below 0.97), added."""
        spline = osim.SimmSpline()
        for x in (0.5, 0.9, 0.97):
            spline.addPoint(x, 0.0)
        for dl, f in zip(elongation_mm, force_N, strict=True):
            spline.addPoint(1.0 + dl / length_mm, f / peak_N)
        lig = osim.Ligament()
        lig.setName(name)
        lig.set_resting_length(L_m)
        lig.set_pcsa_force(peak_N)
        lig.set_force_length_curve(spline)
        if not applies_force:
            lig.set_appliesForce(False)
        gp = lig.updGeometryPath()
        gp.appendNewPathPoint("on_femur", femur, osim.Vec3(0, 0, 0))
        gp.appendNewPathPoint("on_tibia", tibia, osim.Vec3(0, 0, 0))
        model.addForce(lig)
        return spline

    spline = ligament("ligament_ligfit", sim.elongation_mm, F, pcsa)
    info: dict[str, Any] = {"ligament_points": spline.getSize(), "pcsa_force_N": pcsa,
                            "resting_length_m": L_m, "strain_rate_per_s": strain_rate_per_s,
                            "model": result.model.name, "max_strain": max_strain,
                            "slack_length_m": L_m, "reference_length_m": reference_mm / 1000.0,
                            "reference_strain": eps_ref}
    if reference_force_N is not None:
        info["reference_force_N"] = float(reference_force_N)
    if band is not None:
        xb, lo, hi = result.band(band, strain_rate_per_s, max_strain, area_mm2=area_mm2,
                                 length_mm=length_mm, n=n_points)
        for tag, Fb in (("low", lo), ("high", hi)):
            peak = float(np.max(Fb))
            if not peak > 0:
                raise LigfitError(f"the {tag} band curve carries no force up to max_strain; "
                                  "raise --max-strain")
            ligament(f"ligament_ligfit_{tag}", xb, Fb, peak, applies_force=False)
            info[f"pcsa_force_{tag}_N"] = peak
        info["band"] = band
    if blankevoort and calibrated:
        k_lin = linear_region_stiffness(sim.elongation_mm / length_mm, F)
        et, rmse = fit_transition(sim.elongation_mm / length_mm, F, k_lin)
        bm, nrmse = Blankevoort(E_MPa=k_lin / area_mm2, transition_strain=et), rmse / pcsa
        info["blankevoort_stiffness_from"] = "linear region (20-80 % of peak force)"
    elif blankevoort:
        bm, rmse, nrmse = fit_blankevoort(sim.elongation_mm, F, length_mm, area_mm2)
    if blankevoort:
        b = osim.Blankevoort1991Ligament()
        b.setName("blankevoort_ligfit")
        b.set_slack_length(L_m)
        b.set_linear_stiffness(bm.E_MPa * area_mm2)  # N per unit strain (not per length)
        b.set_transition_strain(bm.transition_strain)
        b.set_damping_coefficient(0.0)
        bp = b.updGeometryPath()
        bp.appendNewPathPoint("on_femur", femur, osim.Vec3(0, 0, 0))
        bp.appendNewPathPoint("on_tibia", tibia, osim.Vec3(0, 0, 0))
        model.addForce(b)
        info.update({"blankevoort_linear_stiffness_N": bm.E_MPa * area_mm2,
                     "blankevoort_transition_strain": bm.transition_strain,
                     "blankevoort_rmse_N": rmse, "blankevoort_nrmse": nrmse,
                     "blankevoort_E_MPa": bm.E_MPa})
    model.finalizeConnections()
    return model, info


def export_opensim(result: Any, out: str | Path, *, strain_rate_per_s: float, area_mm2: float,
                   length_mm: float, max_strain: float = DEFAULT_MAX_STRAIN,
                   forces_only: bool = False, blankevoort: bool = True,
                   band: float | None = None, reference_strain: float | None = None,
                   reference_force_N: float | None = None) -> dict[str, Any]:
    """Write ``out`` (.osim): the whole model, or with ``forces_only`` just its ForceSet;
    ``band``: also the low and high ligaments of a population band; ``reference_strain`` /
    ``reference_force_N``: the slack length from the reference pose (see :func:`build_model`)."""
    osim = _opensim()
    model, info = build_model(result, strain_rate_per_s=strain_rate_per_s, area_mm2=area_mm2,
                              length_mm=length_mm, max_strain=max_strain, blankevoort=blankevoort,
                              band=band, reference_strain=reference_strain,
                              reference_force_N=reference_force_N)
    p = Path(out)
    p.parent.mkdir(parents=True, exist_ok=True)
    # OpenSim prints to a path: a fresh private folder of ligfit's own, so that no file or
    # link of the user's (a ``.NAME.osim.tmp`` beside the target) is followed or removed
    with tempfile.TemporaryDirectory(prefix="ligfit-osim-") as private:
        tmp = Path(private) / "model.osim"
        if forces_only:
            fs = osim.ForceSet()
            for i in range(model.getForceSet().getSize()):
                fs.cloneAndAppend(model.getForceSet().get(i))
            fs.printToXML(str(tmp))
        else:
            model.printToXML(str(tmp))
        text = tmp.read_text(encoding="utf-8")
    notes = result.extrapolation(strain_rate_per_s, max_strain) \
        if hasattr(result, "extrapolation") else []
    info["extrapolated"] = bool(notes)
    info["warnings"] = notes
    extra = "; extrapolated: true (" + "; ".join(notes) + ")" if notes else ""
    synthetic = bool(getattr(getattr(result, "settings", None), "synthetic", False))
    info["synthetic"] = synthetic
    note = (f"<!-- written by ligfit from a {'SYNTHETIC-data ' if synthetic else ''}"
            f"{info['model']} fit at {strain_rate_per_s:g} 1/s "
            f"(constant crosshead speed), A = {area_mm2:g} mm^2, L0 = "
            f"{info['slack_length_m'] * 1000:g} mm"
            + (f" (the slack length; {length_mm:g} mm in the reference pose, at strain "
               f"{info['reference_strain']:.4g})" if info["reference_strain"] else "")
            + f"{extra.replace('--', '-')} -->\n")
    first, _, rest = text.partition("\n")
    atomic_write_text(p, first + "\n" + note + rest)
    info["path"] = str(p)
    return info


def ligament_forces(osim_path: str | Path, strains: np.ndarray, speed_m_per_s: float = 0.0
                    ) -> dict[str, np.ndarray]:
    """Force (N) of every ligament in a written model at the given engineering strains
    (path length (1 + strain) × the ``Ligament``'s resting length)."""
    osim = _opensim()
    model = osim.Model(str(osim_path))
    state = model.initSystem()
    coord = model.getCoordinateSet().get("elongation")
    lig = osim.Ligament.safeDownCast(model.getForceSet().get("ligament_ligfit"))
    L = lig.get_resting_length()
    coord.setValue(state, 0.0)
    model.realizePosition(state)
    at_zero = lig.getLength(state)  # the path length in the reference pose (slider at 0)
    bl = None
    if model.getForceSet().contains("blankevoort_ligfit"):
        bl = osim.Blankevoort1991Ligament.safeDownCast(
            model.getForceSet().get("blankevoort_ligfit"))
    out: dict[str, list[float]] = {"ligament": [], "blankevoort": []}
    for e in strains:
        coord.setValue(state, (1.0 + float(e)) * L - at_zero)
        coord.setSpeedValue(state, speed_m_per_s)
        model.realizeVelocity(state)
        out["ligament"].append(lig.getTension(state))
        if bl is not None:
            out["blankevoort"].append(bl.getTotalForce(state))
    return {k: np.array(v) for k, v in out.items() if v}


def forward_simulate(osim_path: str | Path, initial_strain: float = 0.1,
                     duration_s: float = 0.05) -> tuple[np.ndarray, np.ndarray]:
    """Release the stretched tibia and integrate; returns time (s) and elongation (m)."""
    osim = _opensim()
    model = osim.Model(str(osim_path))
    state = model.initSystem()
    coord = model.getCoordinateSet().get("elongation")
    lig = osim.Ligament.safeDownCast(model.getForceSet().get("ligament_ligfit"))
    coord.setValue(state, initial_strain * lig.get_resting_length())
    manager = osim.Manager(model)
    state.setTime(0.0)
    manager.initialize(state)
    manager.integrate(duration_s)
    table = manager.getStatesTable()
    t = np.array(table.getIndependentColumn())
    labels = list(table.getColumnLabels())
    col = next(i for i, c in enumerate(labels) if c.endswith("elongation/value"))
    q = table.getDependentColumnAtIndex(col).to_numpy()
    return t, np.asarray(q)
