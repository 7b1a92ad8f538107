"""Multi-ramp splitting and the SYNTHETIC multi-ramp / relaxation generators."""

from __future__ import annotations

import numpy as np
import pytest

import ligfit
from ligfit.core.errors import LigfitError
from ligfit.datasets.synthetic import multi_ramp_record, relaxation_record, single_ramp_record
from ligfit.properties import analyze_curve
from ligfit.properties.segments import split_ramps

# An identifiable De Vita-Slaughter parameter set (fibres recruit within the tested range);
# the published set is not separately identifiable (SPEC §4).
TRUE = ligfit.DeVitaSlaughter(alpha=0.06, beta=2.5, K_MPa=400.0, eta_MPa_s=10.0)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_split_finds_the_generated_ramps_exactly(seed):
    rec = multi_ramp_record(TRUE, seed=seed)
    ramps = split_ramps(rec.time_s, rec.elongation_mm, rec.force_N, length_mm=rec.length_mm)
    assert [(r.start, r.peak, r.stop) for r in ramps] == rec.ramps
    # each ramp starts at zero elongation (a sample at rest)
    assert all(rec.elongation_mm[r.start] == 0.0 for r in ramps)


def test_split_measures_each_ramp_rate_and_flags_the_failure_ramp():
    rec = multi_ramp_record(TRUE, seed=3)
    ramps = split_ramps(rec.time_s, rec.elongation_mm, rec.force_N, length_mm=rec.length_mm)
    # crosshead speed = rate × L0 by construction of the generator
    np.testing.assert_allclose([r.strain_rate_per_s for r in ramps], [0.003, 0.03, 0.3, 0.03],
                               rtol=1e-9)
    assert [r.to_failure for r in ramps] == [False, False, False, True]
    np.testing.assert_allclose([r.peak_elongation_mm for r in ramps[:3]], [0.04 * 30] * 3)


def test_failure_properties_from_the_final_ramp_equal_the_final_ramp_alone():
    rec = multi_ramp_record(TRUE, seed=4)
    last = split_ramps(rec.time_s, rec.elongation_mm, rec.force_N)[-1]
    sl = last.samples
    a = analyze_curve(rec.elongation_mm[sl], rec.force_N[sl], 30.0, 50.0)
    s0, _, s1 = rec.ramps[-1]
    b = analyze_curve(rec.elongation_mm[s0:s1], rec.force_N[s0:s1], 30.0, 50.0)
    assert a.properties() == b.properties()
    # and, noise-free, equal (to sampling) to a separate single ramp of the same specimen
    quiet = multi_ramp_record(TRUE, noise_N=0.0)
    q = split_ramps(quiet.time_s, quiet.elongation_mm, quiet.force_N)[-1].samples
    c = analyze_curve(quiet.elongation_mm[q], quiet.force_N[q], 30.0, 50.0)
    one = single_ramp_record(TRUE, noise_N=0.0)
    d = analyze_curve(one.elongation_mm, one.force_N, 30.0, 50.0)
    for k in ("failure_force_N", "failure_elongation_mm", "energy_to_failure_Nmm",
              "stiffness_N_per_mm"):
        assert c.properties()[k] == pytest.approx(d.properties()[k], rel=2e-3), k
    # the failure force is that of the model at 20 % strain (closed form)
    e = np.log1p(0.2)
    F_true = 50.0 * TRUE.nominal_stress_MPa(e, 0.9 / (30.0 * 1.2))
    assert d.failure_force_N == pytest.approx(float(F_true), rel=1e-9)


def test_split_rejects_records_without_ramps_and_unsorted_time():
    t = np.linspace(0, 1, 50)
    with pytest.raises(LigfitError, match="never changes"):
        split_ramps(t, np.zeros(50), np.zeros(50))
    with pytest.raises(LigfitError, match="increase strictly"):
        split_ramps(t[::-1], t, t)


def test_relaxation_record_follows_the_qlv_closed_form_during_the_hold():
    qlv = ligfit.models.get_model("qlv")(A_MPa=2.0, B=10.0, g1=0.3, tau1_s=1.0, g2=0.2,
                                         tau2_s=100.0)
    rec = relaxation_record(qlv, noise_N=0.0, sample_hz=200.0)
    _, p, _ = rec.ramps[0]
    assert rec.elongation_mm[p] == pytest.approx(0.06 * 30.0)
    assert rec.time_s[-1] == pytest.approx(6.0 + 300.0)
    # fast-ramp limit check: at the end of a 300 s hold the stress has relaxed to
    # σᵉ(ε₀) × ∫ G(t − s) dσᵉ/ds ds / σᵉ; compare with quadrature of the hereditary integral
    from scipy.integrate import quad
    tr = 6.0

    def dse(s):  # dσᵉ/ds along the ramp, engineering strain 0.01 s
        return 2.0 * 10.0 * 0.01 * np.exp(10.0 * 0.01 * s)

    T = rec.time_s[-1]
    expected = quad(lambda s: float(qlv.relaxation(T - s)) * dse(s), 0.0, tr, limit=200)[0]
    assert rec.force_N[-1] / 50.0 == pytest.approx(expected, rel=1e-4)


def test_a_record_stopped_during_unloading_is_not_a_failure():
    rec = multi_ramp_record(TRUE, seed=5)
    s0, peak, _ = rec.ramps[1]  # cut the record half-way down the second ramp's unloading
    end = peak + (peak - s0) // 2
    ramps = split_ramps(rec.time_s[:end], rec.elongation_mm[:end], rec.force_N[:end])
    assert len(ramps) == 2 and ramps[-1].stop == end
    assert not ramps[-1].to_failure


def test_inspect_lists_the_ramps_of_a_multi_ramp_export(tmp_path):
    from ligfit.io import inspect

    rec = multi_ramp_record(TRUE, seed=5)
    path = tmp_path / "multi.csv"
    path.write_text(rec.to_csv_text())
    ins = inspect(path)
    assert ins.protocol.kind in ("cyclic", "preconditioning+ramp")
    # the generator's own ramp boundaries, found from the exported text (6-7 digits)
    assert [(r.start, r.peak, r.stop) for r in ins.ramps] == rec.ramps
    text = ins.text()
    assert text.count("\nramp ") == len(rec.ramps) == 4
    assert "protocol = ramps" in text
    # crosshead speed = rate × L0: 0.003 × 30 mm = 0.09 mm/s for the first ramp
    assert "crosshead 0.09 mm/s" in text
