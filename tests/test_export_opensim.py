"""The written .osim, loaded by the real OpenSim, reproduces ligfit's prediction."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

import ligfit
from ligfit.fitting import fit
from ligfit.predict import predict

from .conftest import run_cli
from .synthetic import synthetic_curves

osim = pytest.importorskip("opensim")  # the 'opensim' extra; CI installs it

from ligfit.export.opensim import export_opensim, forward_simulate, ligament_forces  # noqa: E402

STRAINS = np.array([0.01, 0.03, 0.06, 0.1, 0.15, 0.2, 0.25, 0.29])


@pytest.fixture(scope="module")
def fitted():
    true = ligfit.DeVitaSlaughter(alpha=0.2, beta=2.5, K_MPa=300.0, eta_MPa_s=50.0)
    return fit(synthetic_curves(true, noise_N=1.0), initial=dict(alpha=0.3, beta=2.2,
                                                                 K_MPa=400.0, eta_MPa_s=40.0))


@pytest.mark.parametrize("rate, area, length", [(1.0, 60.0, 30.0), (0.05, 45.0, 34.0)])
def test_ligament_and_blankevoort_forces_match_ligfit_within_1_percent(fitted, tmp_path, rate,
                                                                       area, length):
    out = tmp_path / "knee.osim"
    info = export_opensim(fitted, out, strain_rate_per_s=rate, area_mm2=area, length_mm=length)
    f = ligament_forces(out, STRAINS)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        sim = predict(fitted, rate, 0.3, area_mm2=area, length_mm=length, n=3001)
    # fitted at 0.003-0.3 1/s: 1 1/s is more than a factor 2 beyond, 0.05 1/s inside
    assert any("extrapolation" in str(c.message) for c in caught) == (rate > 0.6)
    ref = np.interp(STRAINS * length, sim.elongation_mm, sim.force_N)
    np.testing.assert_allclose(f["ligament"], ref, rtol=0.01)
    # Blankevoort component: OpenSim's computed force equals ligfit's Blankevoort model with
    # the exported parameters (guards the k*l0 getter trap by checking the force itself)
    bm = ligfit.Blankevoort(E_MPa=info["blankevoort_E_MPa"],
                            transition_strain=info["blankevoort_transition_strain"])
    bref = area * bm.spring_stress_MPa(STRAINS)
    np.testing.assert_allclose(f["blankevoort"], bref, rtol=0.01)
    assert info["blankevoort_nrmse"] < 0.1  # stated fit error of the toe-linear law
    assert info["resting_length_m"] == pytest.approx(length / 1000)


def test_forward_simulation_of_the_exported_model_runs(fitted, tmp_path):
    out = tmp_path / "knee.osim"
    export_opensim(fitted, out, strain_rate_per_s=0.3, area_mm2=60.0, length_mm=30.0)
    t, q = forward_simulate(out, initial_strain=0.1, duration_s=0.02)
    assert t[-1] == pytest.approx(0.02) and np.isfinite(q).all()
    assert q[0] == pytest.approx(0.003) and q[-1] < q[0]  # the stretched ligament pulls back


def test_cli_export_and_forces_only(fitted, tmp_path):
    fj = tmp_path / "fit.json"
    fitted.to_json(fj)
    out = tmp_path / "acl.osim"
    code, _, err = run_cli("export", "opensim", str(fj), "--strain-rate", "1", "--area-mm2", "60",
                           "--length-mm", "30", "--out", str(out))
    assert code == 0, err
    text = out.read_text()
    assert "<Ligament name=\"ligament_ligfit\">" in text
    assert "<Blankevoort1991Ligament name=\"blankevoort_ligfit\">" in text
    assert "<resting_length>0.029999999999999999</resting_length>" in text or \
        "<resting_length>0.03</resting_length>" in text
    # the exported Ligament reproduces what `ligfit predict` writes for the same case
    cur = tmp_path / "curve.csv"
    code, _, err = run_cli("predict", str(fj), "--strain-rate", "1", "--area-mm2", "60",
                           "--length-mm", "30", "--out", str(cur))
    assert code == 0, err
    import pandas as pd

    c = pd.read_csv(cur)
    f = ligament_forces(out, STRAINS)
    ref = np.interp(STRAINS * 30.0, c["elongation_mm"], c["force_N"])
    np.testing.assert_allclose(f["ligament"], ref, rtol=0.01)
    only = tmp_path / "forces.xml"
    code, _, err = run_cli("export", "opensim", str(fj), "--strain-rate", "1", "--area-mm2", "60",
                           "--length-mm", "30", "--out", str(only), "--forces-only")
    assert code == 0, err
    t = only.read_text()
    assert "<ForceSet" in t and "<BodySet" not in t
    code, _, err = run_cli("export", "opensim", str(fj), "--strain-rate", "-1", "--area-mm2",
                           "60", "--length-mm", "30", "--out", str(tmp_path / "x.osim"))
    assert code == 2 and "must be a number in (0, 10000]" in err
    assert not (tmp_path / "x.osim").exists()


def test_export_beyond_the_fitted_rates_warns_of_extrapolation(fitted, tmp_path):
    fj = tmp_path / "fit.json"
    fitted.to_json(fj)
    out = tmp_path / "knee.osim"
    code, _, err = run_cli("export", "opensim", str(fj), "--strain-rate", "3", "--area-mm2",
                           "60", "--length-mm", "30", "--out", str(out))
    assert code == 0, err
    assert "extrapolation: rate 3 1/s" in err  # 10 x the fitted top rate 0.3
    assert "extrapolated: true" in out.read_text()
    code, _, err = run_cli("export", "opensim", str(fj), "--strain-rate", "0.1", "--area-mm2",
                           "60", "--length-mm", "30", "--out", str(out))
    assert code == 0 and "extrapolation" not in err
    assert "extrapolated" not in out.read_text()
