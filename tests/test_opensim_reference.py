"""OpenSim ligament calibrated by a reference strain or force (issue 31): the slack length,
checked with OpenSim's own computed tension, and the Blankevoort ``linear_stiffness`` in
OpenSim's unit (N per unit strain) from the predicted curve's linear region.

The reference values are the De Vita-Slaughter closed form of known parameters, evaluated
here (not ligfit's simulation): under constant crosshead speed at nominal rate r the log
strain rate at engineering strain e is r / (1 + e), so F(e) = A P(ln(1 + e), r / (1 + e)).
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import brentq

import ligfit
from ligfit.cli import main
from ligfit.fitting import FitResult
from ligfit.predict import predict

osim = pytest.importorskip("opensim")

from ligfit.export.opensim import export_opensim  # noqa: E402

MODEL = ligfit.DeVitaSlaughter(alpha=0.08, beta=2.5, K_MPa=300.0, eta_MPa_s=40.0)
RATE, AREA, LENGTH = 0.1, 60.0, 32.0  # 1/s, mm², mm (the length in the reference pose)


def closed_form_force(e: np.ndarray | float) -> np.ndarray:
    e = np.asarray(e, float)
    return AREA * MODEL.nominal_stress_MPa(np.log1p(e), RATE / (1 + e))


@pytest.fixture(scope="module")
def fit_result():
    return FitResult(model=MODEL, parameters={k: {"value": v, "stderr": 0, "ci95": [v, v],
                                                  "unit": ""} for k, v in MODEL.values().items()},
                     correlation={}, goodness={}, curves=[],
                     settings={"reference_area_mm2": AREA, "reference_length_mm": 30.0,
                               "rates_per_s": [0.03, 0.3], "max_strain": 0.3})


def opensim_tensions(path: str, lengths_m: list[float]) -> dict[str, np.ndarray]:
    """OpenSim's own tension of both components at the given path lengths (m): the slider
    coordinate is the path length minus the reference-pose length the model holds."""
    model = osim.Model(path)
    state = model.initSystem()
    coord = model.getCoordinateSet().get("elongation")
    lig = osim.Ligament.safeDownCast(model.getForceSet().get("ligament_ligfit"))
    bl = osim.Blankevoort1991Ligament.safeDownCast(model.getForceSet().get("blankevoort_ligfit"))
    coord.setValue(state, 0.0)
    model.realizePosition(state)
    ref = lig.getLength(state)
    out: dict[str, list[float]] = {"ligament": [], "blankevoort": [], "length": []}
    for L in lengths_m:
        coord.setValue(state, L - ref)
        coord.setSpeedValue(state, 0.0)
        model.realizeVelocity(state)
        out["ligament"].append(lig.getTension(state))
        out["blankevoort"].append(bl.getTotalForce(state))
        out["length"].append(lig.getLength(state))
    out["reference_length"] = [ref]
    out["slack"] = [lig.get_resting_length(), bl.get_slack_length()]
    out["linear_stiffness"] = [bl.get_linear_stiffness()]
    out["transition_strain"] = [bl.get_transition_strain()]
    return {k: np.array(v) for k, v in out.items()}


def test_reference_strain_sets_the_slack_length_and_opensim_reproduces_the_prediction(
        fit_result, tmp_path):
    out = tmp_path / "knee.osim"
    info = export_opensim(fit_result, out, strain_rate_per_s=RATE, area_mm2=AREA,
                          length_mm=LENGTH, reference_strain=0.03)
    slack_m = LENGTH / 1.03 / 1000
    strains = np.array([0.05, 0.12, 0.2])
    t = opensim_tensions(str(out), [slack_m, *(slack_m * (1 + strains)), LENGTH / 1000])
    assert info["slack_length_m"] == pytest.approx(slack_m, rel=1e-12)
    np.testing.assert_allclose(t["slack"], slack_m, rtol=1e-12)
    assert t["reference_length"][0] == pytest.approx(LENGTH / 1000, rel=1e-12)
    assert abs(t["ligament"][0]) < 1e-9 and abs(t["blankevoort"][0]) < 1e-9  # 0 at slack
    np.testing.assert_allclose(t["ligament"][1:4], closed_form_force(strains), rtol=0.01)
    # and ligfit's own prediction for a specimen of the slack length (what `predict` gives)
    sim = predict(fit_result, RATE, 0.3, area_mm2=AREA, length_mm=slack_m * 1000, n=3001)
    pred = np.interp(strains * slack_m * 1000, sim.elongation_mm, sim.force_N)
    np.testing.assert_allclose(t["ligament"][1:4], pred, rtol=0.01)
    # in the reference pose the ligament carries the force of its reference strain
    assert t["ligament"][4] == pytest.approx(float(closed_form_force(0.03)), rel=0.01)


def test_blankevoort_linear_stiffness_is_the_linear_region_slope_in_newtons_per_strain(
        fit_result, tmp_path):
    out = tmp_path / "knee.osim"
    export_opensim(fit_result, out, strain_rate_per_s=RATE, area_mm2=AREA, length_mm=LENGTH,
                   reference_strain=0.03)
    # independent: the closed-form curve to 30 % strain, points between 20 % and 80 % of its
    # peak force, least-squares slope of force on strain
    e = np.linspace(0, 0.3, 3001)
    F = closed_form_force(e)
    sel = (F >= 0.2 * F.max()) & (F <= 0.8 * F.max())
    k_ref = np.polyfit(e[sel], F[sel], 1)[0]
    slack_m = LENGTH / 1.03 / 1000
    t = opensim_tensions(str(out), [slack_m * 1.25, slack_m * 1.28])
    k = t["linear_stiffness"][0]
    assert k == pytest.approx(k_ref, rel=0.01)
    assert t["transition_strain"][0] < 0.25  # both points are in the linear region
    # OpenSim's own force rises by linear_stiffness per unit strain there: N per strain
    slope = (t["blankevoort"][1] - t["blankevoort"][0]) / 0.03
    assert slope == pytest.approx(k, rel=1e-6)


def test_reference_force_sets_the_slack_where_the_prediction_carries_that_force(fit_result,
                                                                              tmp_path):
    out = tmp_path / "knee.osim"
    info = export_opensim(fit_result, out, strain_rate_per_s=RATE, area_mm2=AREA,
                          length_mm=LENGTH, reference_force_N=50.0)
    e50 = brentq(lambda e: float(closed_form_force(e)) - 50.0, 1e-6, 0.3, xtol=1e-12)
    assert info["reference_strain"] == pytest.approx(e50, rel=2e-3)
    slack_m = LENGTH / (1 + e50) / 1000
    t = opensim_tensions(str(out), [slack_m, LENGTH / 1000])
    assert t["slack"][0] == pytest.approx(slack_m, rel=1e-3)
    assert abs(t["ligament"][0]) < 1e-9
    assert t["ligament"][1] == pytest.approx(50.0, rel=0.01)  # the reference pose: 50 N


def test_cli_reference_options_and_their_refusals(fit_result, tmp_path, capsys):
    fj = tmp_path / "fit.json"
    fit_result.to_json(fj)
    base = ["export", "opensim", str(fj), "--strain-rate", str(RATE), "--area-mm2", str(AREA),
            "--length-mm", str(LENGTH)]
    assert main([*base, "--reference-strain", "0.03", "--out", str(tmp_path / "a.osim")]) == 0
    err = capsys.readouterr().err
    assert f"slack length {LENGTH / 1.03:.4g} mm" in err
    assert "the slack length; 32 mm in the reference pose" in (tmp_path / "a.osim").read_text()
    with pytest.raises(SystemExit) as exc:  # refused by the option's declared range
        main([*base, "--reference-strain", "3", "--out", str(tmp_path / "b.osim")])
    assert exc.value.code == 2
    assert "--reference-strain: must be a number in (-0.5, 1]" in capsys.readouterr().err
    assert main([*base, "--reference-force-N", "1e6", "--out", str(tmp_path / "c.osim")]) == 2
    assert "never carries" in capsys.readouterr().err
    assert not (tmp_path / "b.osim").exists() and not (tmp_path / "c.osim").exists()
    with pytest.raises(SystemExit) as exc:
        main([*base, "--reference-strain", "0.03", "--reference-force-N", "50", "--out",
              str(tmp_path / "d.osim")])
    assert exc.value.code == 2
