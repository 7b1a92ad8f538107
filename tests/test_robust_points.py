"""Per-curve points that survive real signals (issue 35, part A): SYNTHETIC curves of known
closed-form truth with white noise, a one-sample spike, a long toe; SYNTHETIC QLV ramp-hold
records.  Each truth is computed here from the definitions, not by ligfit."""

from __future__ import annotations

import re
import warnings

import numpy as np
import pytest

from ligfit.core.settings import AnalysisSettings
from ligfit.fitting.curves import _thin_history
from ligfit.properties import analyze_curve
from ligfit.properties.points import ForceSpikeWarning
from ligfit.properties.protocols import prony_fit, relaxation_properties

L0, AREA = 30.0, 60.0


def piecewise(K: float = 100.0, XT: float = 2.0, XY: float = 8.0, D: float = 4.0,
              E: float = 0.35):
    """SYNTHETIC: a quadratic toe to XT (tangent to the line), linear slope K to XY, a
    yield region of length D whose slope falls linearly from K to E·K, then a drop to 10 %.
    Returns the force function, the peak force and its elongation (from load onset)."""
    FY = K * (XY - XT / 2)
    FP = FY + K * D * (1 + E) / 2
    XP = XY + D

    def f(x: np.ndarray) -> np.ndarray:
        u = x - XY
        F = np.where(x < 0, 0.0, np.where(
            x < XT, K * x**2 / (2 * XT), np.where(
                x < XY, K * (x - XT / 2), FY + K * u - (1 - E) * K * u**2 / (2 * D))))
        return np.where(x > XP, 0.1 * FP, F)
    return f, FP, XP


def sampled(f, XP: float, per_mm: float, noise: float, seed: int, extra: float = 1.0):
    x = np.linspace(-1.0, XP + extra, int((XP + extra + 1.0) * per_mm) + 1)
    x = np.union1d(x, [XP])  # a sample at the peak
    return x, f(x) + np.random.default_rng(seed).normal(0.0, noise, x.size)


def toe_zero(FP: float, K: float = 100.0, XT: float = 2.0) -> float:
    """Where the quadratic toe crosses the default zero threshold, 1 % of the peak."""
    return float(np.sqrt(2 * XT * 0.01 * FP / K))


def energy(f, a: float, b: float) -> float:
    """Area under f from a to b by a fine trapezoid (1e6 intervals)."""
    x = np.linspace(a, b, 1_000_001)
    y = f(x)
    return float(np.sum(0.5 * (y[1:] + y[:-1]) * np.diff(x)))


@pytest.mark.parametrize("glitch_N, at_mm", [(300.0, 8.0), (500.0, 10.0)])
def test_one_sample_spike_above_the_peak_is_warned_and_not_the_failure(glitch_N, at_mm):
    f, FP, XP = piecewise()  # peak 970 N at 12 mm
    x0 = toe_zero(FP)
    x, F = sampled(f, XP, 100, 0.5, seed=3)
    i = int(np.argmin(np.abs(x - (x0 + at_mm))))
    F[i] += glitch_N  # 1 000-1 400 N: above the true peak
    assert F[i] > FP
    with pytest.warns(ForceSpikeWarning, match="spike"):
        a = analyze_curve(x, F, L0, AREA)
    assert a.failure_force_N == pytest.approx(FP, rel=0.01)
    assert a.failure_elongation_mm == pytest.approx(XP - x0, rel=0.01)
    assert a.energy_to_failure_Nmm == pytest.approx(energy(f, x0, XP), rel=0.01)
    assert any("spike" in w for w in a.warnings)


def test_a_noisy_curve_without_a_spike_names_none():
    f, FP, XP = piecewise()
    x, F = sampled(f, XP, 100, 0.5, seed=4)
    with warnings.catch_warnings():
        warnings.simplefilter("error", ForceSpikeWarning)
        a = analyze_curve(x, F, L0, AREA)
    assert a.failure_force_N == pytest.approx(FP, rel=0.005)


@pytest.mark.parametrize("per_mm, noise_N", [(100, 2.0), (100, 3.0), (1000, 2.0),
                                             (1000, 3.0)])
def test_offset_yield_of_a_noisy_curve_is_within_one_percent(per_mm, noise_N):
    # a yield region of 2 mm after a linear part to 80 % of the peak (835 N): the offset
    # line lies k·0.002·L0 = 6 N below the fit, 2-3 noise SDs
    f, FP, XP = piecewise(D=2.0)
    shift = 0.002 * L0
    u = np.sqrt(2 * 2.0 * shift / (1 - 0.35))  # closed form: (1-E)K u²/(2D) = K·shift
    Fy = 700.0 + 100.0 * u - 100.0 * shift
    s = AnalysisSettings(yield_method="offset")
    for seed in range(4):
        x, F = sampled(f, XP, per_mm, noise_N, seed, extra=0.5)
        a = analyze_curve(x, F, L0, AREA, s)
        assert a.yield_force_N == pytest.approx(Fy, rel=0.01), seed
        assert any("a tenth" in w and "smoothed" in w for w in a.warnings)


def test_offset_yield_of_a_clean_curve_has_no_noise_note():
    f, FP, XP = piecewise(D=2.0)
    x, F = sampled(f, XP, 100, 0.0, 0, extra=0.5)
    a = analyze_curve(x, F, L0, AREA, AnalysisSettings(yield_method="offset"))
    u = np.sqrt(2 * 2.0 * 0.06 / 0.65)
    assert a.yield_force_N == pytest.approx(700 + 100 * u - 6, rel=1e-3)
    assert not any("a tenth" in w for w in a.warnings)


def exp_toe(noise: float, seed: int, per_mm: float = 100):
    """SYNTHETIC long toe: F = 100(e^{0.2x} − 1) to x_t = ln 5 / 0.2 (400 N, slope 100 N/mm,
    44 % of the 900 N peak), then linear at 100 N/mm for 5 mm, then a drop to 10 %."""
    xt = np.log(5.0) / 0.2
    XP = xt + 5.0

    def f(x):
        F = np.where(x < 0, 0.0, np.where(x < xt, 100.0 * (np.exp(0.2 * x) - 1),
                                          400.0 + 100.0 * (x - xt)))
        return np.where(x > XP, 90.0, F)
    x, F = sampled(f, XP, per_mm, noise, seed)
    zero = np.log(1 + 0.01 * 900.0 / 100.0) / 0.2  # 1 % of the peak
    return x, F, xt - zero


@pytest.mark.parametrize("noise_N", [0.0, 0.5])
def test_long_toe_in_the_force_band_is_named_and_toe_end_is_where_the_toe_ends(noise_N):
    x, F, toe_end = exp_toe(noise_N, seed=1)
    a = analyze_curve(x, F, L0, AREA)
    assert a.stiffness_N_per_mm < 93  # the band (20-80 %) reaches 24 % into the toe
    note = [w for w in a.warnings if w.startswith("curved linear region")]
    assert len(note) == 1 and "toe reaches into it" in note[0] and "max-slope" in note[0]
    # no astronomical count of standard errors on a noise-free record (was 761 547 here)
    assert max(float(v) for v in re.findall(r"\d+(?:\.\d+)?(?:e[+-]?\d+)?", note[0])) < 1e4
    named = float(note[0].split(") gives ")[1].split(" N/mm")[0])
    assert named == pytest.approx(100.0, rel=0.01)  # the stiffest window's, as named
    assert a.toe_end_mm == pytest.approx(toe_end, rel=0.015)
    assert a.linear_start_mm < 0.7 * toe_end  # the band's start is not the toe end


def test_toe_end_of_a_quadratic_toe_is_the_tangent_point():
    f, FP, XP = piecewise(D=2.0)
    x, F = sampled(f, XP, 100, 0.0, 0)
    a = analyze_curve(x, F, L0, AREA)
    assert a.toe_end_mm == pytest.approx(2.0 - toe_zero(FP), rel=1e-3)
    assert not any(w.startswith("curved") for w in a.warnings)


def test_load_bearing_zero_under_noise_is_unbiased():
    f, FP, XP = piecewise()
    x0 = toe_zero(FP)
    err_zero, err_fail = [], []
    for seed in range(5):
        x, F = sampled(f, XP, 1200, 1.0, seed)
        a = analyze_curve(x, F, L0, AREA)
        err_zero.append(a.zero_offset_mm - x0)
        err_fail.append(a.failure_elongation_mm / (XP - x0) - 1)
    # the last noisy crossing was 0.03-0.08 mm late (about 3σ / slope)
    assert abs(float(np.mean(err_zero))) < 0.01
    assert max(abs(e) for e in err_zero) < 0.02
    assert max(abs(e) for e in err_fail) < 0.01


def ramp_hold(hz: float, t_ramp: float, hold: float, noise: float, seed: int,
              k: float = 500.0, g=(0.3, 0.2), tau=(1.0, 50.0)):
    """SYNTHETIC ramp-hold of a QLV material with a linear elastic force k·x (to 1 mm) and
    G(t) = g∞ + Σ gᵢ e^{−t/τᵢ}: F(t) = k·v ∫₀^{min(t, t_r)} G(t − s) ds in closed form."""
    ginf = 1 - sum(g)
    t = np.arange(0.0, t_ramp + hold + 0.5 / hz, 1.0 / hz)
    v = 1.0 / t_ramp
    x = np.minimum(v * t, 1.0)

    def force(tt):
        tr = np.minimum(tt, t_ramp)
        out = ginf * tr
        for gi, ti in zip(g, tau, strict=True):
            out = out + gi * ti * (np.exp(-(tt - tr) / ti) - np.exp(-tt / ti))
        return k * v * out
    F = force(t)
    return t, x, F + np.random.default_rng(seed).normal(0.0, noise, t.size), F, \
        float(force(np.array([t_ramp]))[0])


def test_relaxation_peak_from_a_local_fit_is_unbiased_under_noise():
    errs, rel = [], []
    for seed in range(12):
        t, x, F, F0, Fp = ramp_hold(100.0, 10.0, 60.0, 2.0, seed)
        v, _ = relaxation_properties(t, x, F)
        errs.append(v["peak_force_N"] - Fp)
        rel.append(v["relaxation_percent"] - 100.0 * (Fp - F0[-1]) / Fp)
    # the largest sample is ~1.5 noise SDs (3 N) high; the fit's mean error over 12
    # records has SD ~0.1 N
    assert abs(float(np.mean(errs))) < 0.5
    assert abs(float(np.mean(rel))) < 0.05


def test_relaxation_peak_of_a_clean_record_is_its_closed_form():
    t, x, F, _, Fp = ramp_hold(100.0, 1.0, 30.0, 0.0, 0)
    v, _ = relaxation_properties(t, x, F)
    assert v["peak_force_N"] == pytest.approx(Fp, rel=1e-4)
    assert v["force_end_of_hold_N"] == pytest.approx(F[-1], rel=1e-6)


@pytest.mark.slow
def test_prony_fit_of_a_long_hold_keeps_tau2_information():
    """30 001 hold samples: tau2's replicate SD from relaxation_properties (bins) within
    1.5x that of a fit to every sample (the old 2 000-sample thinning gave 3.5x)."""
    ours, full = [], []
    for seed in range(6):
        t, x, F, _, Fp = ramp_hold(100.0, 1.0, 300.0, 2.0, seed)
        v, _ = relaxation_properties(t, x, F)
        ours.append(v["tau2_s"])
        k = int(np.argmin(np.abs(t - 1.0)))
        full.append(prony_fit(t[k:] - t[k], F[k:] / Fp)["tau"][1])
    assert np.std(ours, ddof=1) <= 1.5 * np.std(full, ddof=1)
    assert np.mean(ours) == pytest.approx(50.0, rel=0.01)


@pytest.mark.parametrize("noise_N", [0.5, 2.0])
def test_history_thinning_keeps_the_ramp_and_does_not_pick_noise(noise_N):
    t, x, F, F0, _ = ramp_hold(100.0, 0.2, 300.0, noise_N, seed=1)
    k = _thin_history(t, x, F, 1000)
    ramp = np.flatnonzero(t <= 0.2 + 1e-9)
    assert np.isin(ramp, k).all()  # all 21 ramp samples
    assert 900 <= k.size <= 1100
    # the kept samples' noise is the record's: no preference for outliers (was +18 %)
    assert np.std(F[k] - F0[k]) / noise_N == pytest.approx(1.0, abs=0.08)
