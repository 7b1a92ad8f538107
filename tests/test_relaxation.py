"""Stress-relaxation records (protocol = relaxation): fitted along their whole history, no
failure properties, predicting faster ramps.  SYNTHETIC ramp-hold records from known QLV
parameters (Abramowitch & Woo 2004 protocol: ramp to 6 %, 300 s hold)."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

import ligfit
from ligfit.datasets.synthetic import relaxation_record, write_study

TRUE = ligfit.QLV(A_MPa=2.0, B=10.0, g1=0.3, tau1_s=1.0, g2=0.2, tau2_s=100.0)
START = dict(A_MPa=1.0, B=8.0, g1=0.2, tau1_s=3.0, g2=0.3, tau2_s=50.0)


def _study(path, rate, n, seed, declare=True):
    rng = np.random.default_rng(seed)
    specs = []
    for i in range(n):
        rec = relaxation_record(TRUE, rate_per_s=rate, length_mm=float(rng.uniform(28, 34)),
                                area_mm2=float(rng.uniform(45, 90)), noise_N=0.1,
                                seed=seed * 10 + i)
        s = {"specimen": f"RX{rate:g}-{i}", "record": rec, "strain_rate_per_s": rate}
        if declare:
            s["protocol"] = "relaxation"
        specs.append(s)
    return write_study(path, specs, "relaxation test")


@pytest.fixture(scope="module")
def fitted(tmp_path_factory):
    base = tmp_path_factory.mktemp("rx")
    st = ligfit.load_study(_study(base / "slow", 0.01, 3, 1))
    return base, st, ligfit.fit(st, "qlv", initial=START)


def test_relaxation_records_have_no_failure_properties(fitted):
    _, st, _ = fitted
    props = ligfit.properties_table(st)
    assert props["failure_force_N"].isna().all()
    assert props["energy_to_failure_Nmm"].isna().all()
    assert props["warnings"].str.contains("relaxation record").all()


def test_fit_along_the_whole_history_recovers_elastic_parameters_within_2_percent(fitted):
    _, _, r = fitted
    assert r.success
    assert r.values()["A_MPa"] == pytest.approx(2.0, rel=0.02)
    assert r.values()["B"] == pytest.approx(10.0, rel=0.02)
    # the whole 306 s history was fitted, hold included
    assert all(c.time_s[-1] == pytest.approx(306.0, abs=0.02) for c in r.data)
    assert {c["protocol"] for c in r.curves} == {"relaxation"}


def test_relaxation_fit_predicts_records_ramped_ten_times_faster(fitted):
    base, _, r = fitted
    fast = ligfit.load_study(_study(base / "fast", 0.1, 3, 2))
    v = r.validate(fast)
    assert (v.table["nrmse"] <= 0.02).all()
    assert v.table["extrapolated"].all()  # 0.1 1/s is outside the fitted 0.01 1/s
    # the figure shows whole histories against time, not an elongation average
    assert v.average.empty and set(v.history["specimen"]) == set(v.table["specimen"])
    assert "extrapolation" in v.verdict.lower()


def test_undeclared_ramp_hold_record_is_detected_as_relaxation(tmp_path):
    sheet = _study(tmp_path / "nodecl", 0.01, 1, 5, declare=False)
    assert "protocol" not in pd.read_csv(sheet).columns
    st = ligfit.load_study(sheet)
    assert st.specimens[0].curve.protocol.kind == "relaxation"
    curves = ligfit.fitting.prepare_curves(st, history=True)
    assert curves[0].protocol == "relaxation"
    assert curves[0].time_s[-1] == pytest.approx(306.0, abs=0.02)


def test_a_ramp_to_failure_declared_relaxation_is_named_in_properties_and_fit(tmp_path):
    from ligfit.core.errors import LigfitError
    from ligfit.datasets.synthetic import single_ramp_record

    m = ligfit.DeVitaSlaughter(alpha=0.3, beta=2.0, K_MPa=500.0, eta_MPa_s=40.0)
    specs = [{"specimen": f"R{i}", "strain_rate_per_s": 0.03,
              "record": single_ramp_record(m, rate_per_s=0.03, failure_strain=0.4,
                                           length_mm=30.0, area_mm2=60.0, seed=i),
              "protocol": "relaxation" if i == 0 else "ramp"} for i in range(3)]
    st = ligfit.load_study(write_study(tmp_path, specs, "declared relaxation"))
    w = ligfit.properties_table(st).set_index("specimen")["warnings"]
    assert "the sheet's protocol 'relaxation' and the record disagree" in w["R0"]
    assert "disagree" not in w["R1"]
    with pytest.raises(LigfitError, match=r"reaches \d+% strain.*set its protocol to ramp"):
        ligfit.fit(st)
