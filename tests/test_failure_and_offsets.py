"""Failure point, force offset and geometry checks on curves a lab really records: noise in a
small specimen's toe, a partial rupture, a load cell not zeroed, an area typed in cm².
Curves are the closed-form curve of ``test_properties`` (peak 850 N at 11 mm), SYNTHETIC."""

from __future__ import annotations

import dataclasses
import warnings

import numpy as np
import pytest

from ligfit.properties import AnalysisSettings, analyze_curve, analyze_study, properties_table

from .test_properties import AREA, FP, L0, XP, XY, analytic, sample


def test_noise_in_a_small_specimens_toe_is_not_taken_as_its_failure():
    # a 23 N specimen recorded with 0.3 N of load-cell noise: near 10 % of the peak (2.3 N)
    # the noise alone drops the force by more than 20 % below its running maximum
    x, F = sample(8001)
    F = F * (23.0 / FP) + np.random.default_rng(7).normal(0.0, 0.3, x.size)
    a = analyze_curve(x, F, L0, AREA)
    loading = (x - 5.0) <= XP  # the samples up to the closed-form peak (offset 5 mm)
    assert a.failure_force_N == pytest.approx(F[loading].max(), abs=1e-12)
    assert a.failure_force_N > 20.0  # the old rule took a 2.3 N noise peak
    assert any("followed by higher forces" in w for w in a.warnings)


def test_a_partial_rupture_followed_by_a_higher_peak_is_reported_not_taken():
    x, F = sample(20001)
    u = x - 5.0
    dip = (u > XY - 0.6) & (u < XY - 0.4)  # 30 % down for 0.2 mm, then loading resumes
    F = np.where(dip, 0.7 * F, F)
    a = analyze_curve(x, F, L0, AREA)
    assert a.failure_force_N == pytest.approx(FP, rel=1e-6)  # the ultimate load
    note = next(w for w in a.warnings if "followed by higher forces" in w)
    assert f"{analytic(np.array([XY - 0.6]))[0]:.4g} N" in note  # the force before the dip


def test_a_clean_curve_gets_no_failure_or_offset_note():
    x, F = sample(8001)
    a = analyze_curve(x, F + np.random.default_rng(1).normal(0.0, 0.5, x.size), L0, AREA)
    assert not [w for w in a.warnings if "followed by higher" in w or "offset" in w]


def test_a_load_cell_not_zeroed_is_named_with_its_offset():
    x, F = sample(8001, slack=2.0)  # 2 mm of slack before loading
    a = analyze_curve(x, F - 30.0, L0, AREA)
    note = next(w for w in a.warnings if w.startswith("implausible force offset"))
    assert "-30 N" in note and f"{30.0 / (FP - 30.0):.1%}" in note
    # a preload (or a positive offset) was already said; it now says how large
    b = analyze_curve(x, F + 30.0, L0, AREA)
    start = next(w for w in b.warnings if w.startswith("the curve starts above"))
    assert "at 30 N" in start and f"{30.0 / (FP + 30.0):.1%}" in start


def test_a_failure_stress_no_soft_tissue_reaches_is_flagged():
    x, F = sample(8001)
    a = analyze_curve(x, F, L0, FP / 800.0)  # 800 MPa: an area in cm² typed as mm²
    assert a.failure_stress_MPa == pytest.approx(800.0, rel=1e-9)
    assert any(w.startswith("implausible failure stress") for w in a.warnings)
    assert AnalysisSettings().plausible_failure_stress_MPa == (0.01, 500.0)


def test_an_area_typed_in_cm2_or_a_tenfold_typo_is_flagged_against_the_study():
    from ligfit.datasets import demo_study_path
    from ligfit.io import load_study

    demo_study = load_study(demo_study_path())
    specimens = list(demo_study.specimens)
    areas = [s.area_mm2 for s in specimens if not s.excluded]
    median = float(np.median(areas))
    specimens[2] = dataclasses.replace(specimens[2], area_mm2=specimens[2].area_mm2 / 100)
    specimens[5] = dataclasses.replace(specimens[5], area_mm2=specimens[5].area_mm2 * 10)
    st = dataclasses.replace(demo_study, specimens=tuple(specimens))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        table = properties_table(st, analyses=analyze_study(st))
    flagged = {sid for sid, w in zip(table["specimen"], table["warnings"], strict=True)
               if "implausible area_mm2" in str(w)}
    assert flagged == {specimens[2].id, specimens[5].id}
    w2 = table.loc[table["specimen"] == specimens[2].id, "warnings"].iloc[0]
    new_median = float(np.median([s.area_mm2 for s in specimens if not s.excluded]))
    assert f"1/{new_median / specimens[2].area_mm2:.3g} of" in w2
    assert new_median == pytest.approx(median, rel=0.1)  # two outliers barely move it


def test_manual_regions_and_points_off_the_curve_say_where_it_is():
    from ligfit.core.errors import LigfitError

    x, F = sample(8001)
    # the closed-form curve's zero (1 % of 850 N) lies in the toe; failure 10.42 mm from it
    a = analyze_curve(x, F, L0, AREA, linear_range_mm=(-2.0, 5.0))
    assert any("-2 to 5 mm reaches beyond the loading curve" in w and "fitted from 0 to 5 mm" in w
               for w in a.warnings)
    with pytest.raises(LigfitError, match="lies past the failure elongation"):
        analyze_curve(x, F, L0, AREA, linear_range_mm=(20.0, 30.0))
    # x = 3.5 mm on the recorded axis is in the slack (offset 5 mm, slack 1 mm): force 0
    with pytest.raises(LigfitError, match="carries no load there; fix failure_mm"):
        analyze_curve(x, F, L0, AREA, failure_mm=3.5)


def test_a_spike_or_an_overflow_value_is_refused_not_taken_as_the_failure():
    from ligfit.core.errors import LigfitError

    x, F = sample(2001)
    spiked = F.copy()
    spiked[500] = 1e9  # one corrupt sample
    with pytest.raises(LigfitError, match=r"1e\+09 N is reached by 1 sample only \(sample 501"):
        analyze_curve(x, spiked, L0, AREA)
    saturated = F.copy()
    saturated[1500:1506] = 99999.0  # an overflow code repeated by the logger
    with pytest.raises(LigfitError, match=r"99999 N .* 6 samples only \(samples 1501-1506"):
        analyze_curve(x, saturated, L0, AREA)
    # a coarsely sampled real curve (few samples near its peak) is not a spike
    xc = np.linspace(-1.0, XP + 1.0, 40) + 5.0
    a = analyze_curve(xc, analytic(xc - 5.0), L0, AREA)
    assert a.failure_force_N > 0.9 * FP


def test_manual_zero_and_failure_point_say_what_they_changed():
    from ligfit.core.errors import LigfitError

    x, F = sample(8001)  # recorded axis: slack from 4 mm, loading from 5 mm, peak at 16 mm
    a = analyze_curve(x, F, L0, AREA, failure_mm=7.0)  # 2 mm into the toe: 50 N of 850 N
    note = next(w for w in a.warnings if w.startswith("implausible manual failure point"))
    assert f"{a.failure_force_N / FP:.0%} of the curve's peak 850 N" in note
    b = analyze_curve(x, F, L0, AREA, zero_mm=5.5, linear_range_mm=(3.0, 6.0))
    assert any("measured from the hand-set zero (5.5 mm" in w for w in b.warnings)
    with pytest.raises(LigfitError, match="off the recorded elongation range"):
        analyze_curve(x, F, L0, AREA, zero_mm=-5.0)
