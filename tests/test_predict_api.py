"""``ligfit.predict.prediction.predict_specimen``: the prediction behind ``ligfit predict``, usable
from Python (issue 25: the command line only translates and prints).

The study is SYNTHETIC: ramps of a known De Vita-Slaughter material at three rates.
"""

from __future__ import annotations

import numpy as np
import pytest

import ligfit
from ligfit.datasets.synthetic import single_ramp_record, write_study
from ligfit.predict.prediction import CURVE_COLUMNS, geometry_warnings, predict_specimen

TRUE = ligfit.DeVitaSlaughter(alpha=0.06, beta=2.5, K_MPa=150.0, eta_MPa_s=50.0)
START = dict(alpha=0.1, beta=2.0, K_MPa=100.0, eta_MPa_s=30.0)


@pytest.fixture(scope="module")
def res(tmp_path_factory):
    base = tmp_path_factory.mktemp("api")
    specs = [{"specimen": f"S{r:g}", "strain_rate_per_s": r,
              "record": single_ramp_record(TRUE, rate_per_s=r, max_strain=0.1, length_mm=30.0,
                                           area_mm2=50.0, sample_hz=min(2000.0, 3000 * r),
                                           noise_N=0.05, seed=k)}
             for k, r in enumerate((0.003, 0.03, 0.3))]
    st = ligfit.load_study(write_study(base, specs, "SYNTHETIC ramps to 10 % strain"))
    return ligfit.fit(st, initial=START, max_strain=0.3)


def test_defaulted_geometry_is_the_fits_reference_and_named(res):
    p = predict_specimen(res, 0.03, 0.08)
    assert p.defaulted == ["area_mm2", "length_mm"]
    assert p.area_mm2 == res.settings.reference_area_mm2 == pytest.approx(50.0)
    assert p.length_mm == res.settings.reference_length_mm == pytest.approx(30.0)
    assert list(p.table.columns[:4]) == list(CURVE_COLUMNS)
    assert p.synthetic  # the study was written SYNTHETIC
    assert p.record("m")["geometry"] == "the fit's reference geometry (not given)"


def test_twice_the_area_carries_twice_the_force_at_every_sample(res):
    # F = A·σ(ε, ε̇) for a memoryless law at one length: the area scales every force
    one = predict_specimen(res, 0.03, 0.08, area_mm2=40.0, length_mm=30.0)
    two = predict_specimen(res, 0.03, 0.08, area_mm2=80.0, length_mm=30.0)
    assert one.defaulted == [] and two.defaulted == []
    np.testing.assert_allclose(two.table["force_N"], 2 * one.table["force_N"], rtol=1e-12)
    # the prediction at the fitted rate, within the measured 10 %, is not extrapolated
    assert not one.table["extrapolated"].any()


def test_a_strain_beyond_the_measured_is_extrapolated_per_row(res):
    p = predict_specimen(res, 0.03, 0.25)
    strain = p.table["elongation_mm"] / p.length_mm
    assert p.table.loc[strain > 0.12, "extrapolated"].all()
    assert not p.table.loc[strain < 0.09, "extrapolated"].any()
    assert p.record("m")["extrapolated"] is True


def test_a_history_that_never_stretches_the_specimen_is_warned_and_gives_no_force(res,
                                                                                   tmp_path):
    h = tmp_path / "h.csv"
    t = np.linspace(0.0, 10.0, 21)
    h.write_text("time_s,elongation_mm\n" + "".join(f"{a},{-0.1 * a}\n" for a in t))
    p = predict_specimen(res, history=h)
    assert np.all(p.table["force_N"] == 0.0)
    assert any("never stretches the specimen" in w for w in p.warnings)


def test_a_geometry_ten_times_off_is_warned_in_the_callers_words(res):
    ref = res.settings.reference_area_mm2
    w = geometry_warnings(res, 10 * ref, None, names=("--area-mm2", "--length-mm"))
    assert len(w) == 1 and w[0].startswith(f"--area-mm2 {10 * ref:g} mm² is 10 times")
    assert geometry_warnings(res, 2 * ref, 30.0) == []  # within a factor of 4: no warning
