"""Relaxation fits on ramp-hold records (issue 28): paper mode averages on time, a curve a
memory model cannot use is named, QLV starts from each record's Prony fit.

SYNTHETIC ramp-hold records from known QLV parameters (the generator of
ligfit.datasets.synthetic: ramp to 6 % strain at 0.01 1/s, 300 s hold).
"""

from __future__ import annotations

import numpy as np
import pytest

import ligfit
from ligfit.core.errors import FitError
from ligfit.datasets.synthetic import relaxation_record, write_study
from ligfit.fitting.curves import FitCurve
from ligfit.fitting.starts import data_start

TRUE = ligfit.QLV(A_MPa=2.0, B=10.0, g1=0.3, tau1_s=1.0, g2=0.2, tau2_s=100.0)


@pytest.fixture(scope="module")
def study(tmp_path_factory):
    rng = np.random.default_rng(1)
    specs = []
    for i in range(3):
        rec = relaxation_record(TRUE, rate_per_s=0.01, length_mm=float(rng.uniform(28, 34)),
                                area_mm2=float(rng.uniform(45, 90)), noise_N=0.1, seed=10 + i)
        specs.append({"specimen": f"RX-{i}", "record": rec, "strain_rate_per_s": 0.01})
    return ligfit.load_study(write_study(tmp_path_factory.mktemp("rxfit"), specs, "rx"))


def test_paper_mode_averages_relaxation_histories_on_time(study):
    curves = ligfit.fitting.paper_curves(study)
    (c,) = curves
    assert c.protocol == "relaxation" and c.n_specimens == 3
    assert np.all(np.diff(c.time_s) > 0)
    # the whole 306 s history (ramp 6 s and hold), not an elongation grid whose time is 0
    # in the hold
    assert c.time_s[-1] == pytest.approx(306.0, abs=0.05)
    # the mean elongation at the end of the hold is the mean held elongation, 6 % of each L0
    L = [sp.length_mm for sp in study.specimens]
    assert c.elongation_mm[-1] == pytest.approx(0.06 * np.mean(L), rel=1e-3)


def test_paper_mode_qlv_recovers_the_relaxation_function(study):
    r = ligfit.fit(study, "qlv", mode="paper")
    v = r.values()
    assert r.success
    for k in ("g1", "tau1_s", "g2", "tau2_s", "B"):
        assert v[k] == pytest.approx(TRUE.values()[k], rel=0.02), k


def test_qlv_starts_from_the_prony_fit_of_each_records_relaxation(study):
    curves = ligfit.fitting.prepare_curves(study, history=True)
    s = data_start("qlv", curves, {})
    # the hold's time constants are the material's for a QLV response (ramp or not)
    assert s["tau1_s"] == pytest.approx(1.0, rel=0.02)
    assert s["tau2_s"] == pytest.approx(100.0, rel=0.02)
    assert s["g1"] == pytest.approx(0.3, rel=0.1) and s["g2"] == pytest.approx(0.2, rel=0.1)
    assert s["A_MPa"] > 0 and s["B"] > 0
    assert data_start("qlv", curves, {"tau1_s": 1.0}).keys() == s.keys() - {"tau1_s"}
    assert data_start("devita-slaughter", curves, {}) == {}


def test_a_curve_a_memory_model_cannot_integrate_is_named():
    t = np.array([0.0, 1.0, 1.0, 2.0, 3.0, 4.0])
    x = np.linspace(0, 1, 6)
    c = FitCurve(specimen="T7", group="0.01", strain_rate_per_s=0.01, time_s=t,
                 elongation_mm=x, force_N=10 * x, log_strain_rate_per_s=np.full(6, 0.01),
                 area_mm2=10.0, length_mm=30.0, rate_definition="measured")
    with pytest.raises(FitError, match=r"curve T7 .*time does not increase at sample 3"):
        ligfit.fit([c], "qlv")
