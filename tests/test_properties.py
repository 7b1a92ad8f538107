"""Property extraction on analytic curves with closed-form answers, and the SPEC §2 relations."""

from __future__ import annotations

import warnings

import numpy as np
import pandas as pd
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ligfit.properties import AnalysisSettings, NoFailureDropWarning, analyze_curve

from .conftest import PUBLISHED

# toe (quadratic to x_t) - linear (slope k to x_y) - yield (slope falls linearly to 0 at x_p)
K, XT, XY, D = 100.0, 2.0, 8.0, 3.0
XP = XY + D
FY = K * (XY - XT / 2)
FP = FY + K * D / 2  # closed-form peak: 850 N
L0, AREA = 30.0, 60.0


def analytic(x: np.ndarray) -> np.ndarray:
    toe = K * x**2 / (2 * XT)
    lin = K * (x - XT / 2)
    u = x - XY
    yld = FY + K * u - K * u**2 / (2 * D)
    F = np.where(x < 0, 0.0, np.where(x < XT, toe, np.where(x < XY, lin, yld)))
    return np.where(x > XP, 0.1 * FP, F)  # failure: drop to 10 %


def closed_form_energy(x0: float) -> float:
    """Area under F from x0 (in the toe) to the peak."""
    toe = K * (XT**3 - x0**3) / (6 * XT)
    lin = K / 2 * ((XY - XT / 2) ** 2 - (XT / 2) ** 2)
    yld = FY * D + K * D**2 / 2 - K * D**2 / 6
    return toe + lin + yld


def sample(n: int, slack: float = 1.0, extra: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    x = np.linspace(-slack, XP + extra, n)
    x = np.union1d(x, [XP])  # a sample exactly at the peak
    return x + 5.0, analytic(x)  # arbitrary offset of the machine's elongation zero


def test_peak_slope_area_and_zero_match_closed_form():
    x, F = sample(40001)
    a = analyze_curve(x, F, L0, AREA)
    thr = 0.01 * FP
    x0 = np.sqrt(2 * XT * thr / K)  # where the toe crosses 1 % of the peak
    assert a.failure_force_N == pytest.approx(FP, rel=1e-12)
    assert a.failure_elongation_mm == pytest.approx(XP - x0, rel=1e-9)
    assert a.zero_offset_mm == pytest.approx(5.0 + x0, abs=1e-7)
    assert a.stiffness_N_per_mm == pytest.approx(K, rel=1e-9)
    assert a.linear_r2 == pytest.approx(1.0, abs=1e-12)
    assert a.energy_to_failure_Nmm == pytest.approx(closed_form_energy(x0), rel=1e-6)
    # force band 20-80 % of the peak lies in the linear region: ends at F = 0.2 / 0.8 FP
    assert a.linear_start_mm == pytest.approx(0.2 * FP / K + XT / 2 - x0, abs=1e-3)
    assert a.linear_end_mm == pytest.approx(0.8 * FP / K + XT / 2 - x0, abs=1e-3)
    # yield: 5 % below the line; 100 u²/6 = 0.05 (700 + 100 u) -> u = (0.3 + sqrt(8.49)) / 2
    u = (0.3 + np.sqrt(0.3**2 + 4 * 2.1)) / 2
    assert a.yield_elongation_mm == pytest.approx(XY + u - x0, abs=1e-3)
    assert a.has_failure_drop


def test_material_properties_follow_the_definitions_exactly():
    x, F = sample(20001)
    a = analyze_curve(x, F, L0, AREA)
    assert a.failure_stress_MPa == a.failure_force_N / AREA
    assert a.failure_strain == a.failure_elongation_mm / L0
    assert a.youngs_modulus_MPa == a.stiffness_N_per_mm * L0 / AREA
    assert a.strain_energy_density_mJ_per_mm3 == a.energy_to_failure_Nmm / (AREA * L0)


def test_max_slope_method_finds_the_linear_slope():
    x, F = sample(20001)
    a = analyze_curve(x, F, L0, AREA, AnalysisSettings(linear_method="max-slope"))
    assert a.stiffness_N_per_mm == pytest.approx(K, rel=1e-9)
    assert XT - 0.2 <= a.linear_start_mm and a.linear_end_mm <= XY + 1e-6


def test_manual_linear_range_is_used():
    x, F = sample(20001)
    a = analyze_curve(x, F, L0, AREA, linear_range_mm=(0.2, 1.0))  # inside the toe
    assert a.linear_method == "manual"
    assert a.stiffness_N_per_mm < K


def test_curve_without_a_failure_drop_takes_the_maximum_and_warns():
    x = np.linspace(0, XP, 5000)
    F = analytic(x)
    with pytest.warns(NoFailureDropWarning):
        a = analyze_curve(x, F, L0, AREA)
    assert not a.has_failure_drop
    assert a.failure_force_N == pytest.approx(FP, rel=1e-6)


def test_smoothing_never_moves_the_peak():
    x, F = sample(20001)
    noisy = F + np.random.default_rng(0).normal(0, 0.5, len(F))
    a = analyze_curve(x, noisy, L0, AREA, AnalysisSettings(smoothing_points=51))
    assert a.failure_force_N == noisy[: np.argmax(x > XP + 5.0)].max()


@settings(max_examples=25, deadline=None)
@given(n=st.integers(min_value=1500, max_value=60000))
def test_properties_are_invariant_to_sampling_rate(n):
    x, F = sample(n)
    a = analyze_curve(x, F, L0, AREA)
    x0 = np.sqrt(2 * XT * 0.01 * FP / K)
    assert a.failure_force_N == pytest.approx(FP, rel=1e-9)
    assert a.failure_elongation_mm == pytest.approx(XP - x0, rel=2e-3)
    assert a.stiffness_N_per_mm == pytest.approx(K, rel=1e-6)
    assert a.energy_to_failure_Nmm == pytest.approx(closed_form_energy(x0), rel=2e-3)


@settings(max_examples=60, deadline=None)
@given(st.lists(st.floats(allow_nan=True, allow_infinity=True, width=32), min_size=0,
                max_size=80))
def test_arbitrary_arrays_raise_only_ligfit_errors(values):
    from ligfit.core.errors import LigfitError

    F = np.array(values, dtype=float)
    x = np.arange(len(F), dtype=float)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            analyze_curve(x, F, L0, AREA)
        except LigfitError:
            pass


def test_published_tables_obey_the_relations_with_inferred_geometry():
    """Marieswaran 2021 Tables S2/S3: sigma = F/A, eps = dL/L0, u = W/(A L0) to print rounding."""
    d = pd.read_csv(PUBLISHED / "marieswaran2021_specimens.csv")
    A, L = d["area_mm2_inferred"], d["resting_length_mm_inferred"]
    # strain and u are printed truncated to 2 decimals: 0 <= exact - printed < 0.01
    de = d["failure_elongation_mm"] / L - d["failure_strain"]
    du = d["energy_to_failure_Nmm"] / (A * L) - d["strain_energy_density_mJ_per_mm3"]
    assert de.between(-1e-9, 0.01 - 1e-9).all()
    assert du.between(-1e-9, 0.01 - 1e-9).all()
    # stress: 2 decimals, some rounded, some truncated, A inferred to 0.1 mm²
    assert (d["failure_force_N"] / A - d["failure_stress_MPa"]).abs().max() <= 0.0101
    ratio = d["youngs_modulus_MPa"] / (d["stiffness_N_per_mm"] * L / A)
    assert ratio.between(0.91, 1.08).all()  # SPEC §2: E was fitted separately by the authors
