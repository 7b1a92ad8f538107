"""OpenSim export of a population band: median, low and high ligaments (SYNTHETIC fit)."""

from __future__ import annotations

import numpy as np
import pytest

import ligfit
from ligfit.predict import population_band
from tests.synthetic import population_curves

opensim = pytest.importorskip("opensim")


def _tension(model_path, name, strains):
    from ligfit.export.opensim import _opensim

    osim = _opensim()
    m = osim.Model(str(model_path))
    lig = osim.Ligament.safeDownCast(m.getForceSet().get(name))
    lig.set_appliesForce(True)
    state = m.initSystem()
    coord = m.getCoordinateSet().get("elongation")
    L = lig.get_resting_length()
    out = []
    for e in strains:
        coord.setValue(state, float(e) * L)
        m.realizeVelocity(state)
        out.append(lig.getTension(state))
    return np.array(out), lig.get_appliesForce()


def test_band_ligaments_reproduce_the_predicted_band(tmp_path):
    curves, _ = population_curves(seed=1)
    r = ligfit.fit(curves, initial=dict(alpha=0.1, beta=2.0, K_MPa=100.0, eta_MPa_s=30.0),
                   max_strain=0.2, population=True)
    out = tmp_path / "band.osim"
    from ligfit.cli import main

    fit_json = tmp_path / "FIT.json"
    r.to_json(fit_json)
    assert main(["export", "opensim", str(fit_json), "--strain-rate", "0.1", "--area-mm2", "70",
                 "--length-mm", "32", "--max-strain", "0.2", "--band", "0.9", "--out", str(out),
                 "--quiet"]) == 0
    x, lo, hi = population_band(ligfit.FitResult.from_json(fit_json), 0.9, 0.1, 0.2, area_mm2=70.0,
                                                          length_mm=32.0, n=61)
    strains = np.array([0.1, 0.15, 0.2])
    for name, ref in (("ligament_ligfit_low", lo), ("ligament_ligfit_high", hi)):
        F, _ = _tension(out, name, strains)
        np.testing.assert_allclose(F, np.interp(strains * 32.0, x, ref), rtol=0.01)
    text = out.read_text()
    assert text.count("<Ligament ") == 3
    assert text.count("<appliesForce>false</appliesForce>") == 2
