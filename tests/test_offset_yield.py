"""Offset yield (``[analysis] yield_method = "offset"``, issue 31): the intersection of the
curve with the linear fit shifted by ``yield_offset`` × L0, on a SYNTHETIC bilinear curve
whose intersection is computed by hand."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from ligfit.cli import main
from ligfit.core.settings import AnalysisSettings
from ligfit.properties import analyze_curve

L0, AREA = 30.0, 50.0
K1, K2, KNEE = 100.0, 20.0, 8.0  # N/mm, N/mm, mm: slope before and after the knee


def bilinear() -> tuple[np.ndarray, np.ndarray]:
    """SYNTHETIC: F = 100 x up to 8 mm, then 800 + 20 (x − 8) to 12 mm (880 N), then a drop."""
    x = np.round(np.arange(0.0, 12.5 + 1e-9, 0.01), 10)
    F = np.where(x <= KNEE, K1 * x, K1 * KNEE + K2 * (x - KNEE))
    F = np.where(x > 12.0, 20.0, F)
    return x, F


# By hand.  Failure force 880 N; the load-bearing zero is where F = 1 % of it, 8.8 N, at
# x0 = 0.088 mm.  The force band 176-704 N lies before the knee: k = 100 N/mm.  The offset
# line is F = 100 (x − 0.06) (0.002 × 30 mm = 0.06 mm); it meets 800 + 20 (x − 8) at
# x = 8 + 100 · 0.06 / (100 − 20) = 8.075 mm, F = 801.5 N; from the zero: 7.987 mm.
HAND_YIELD_MM = 8.075 - 0.088
HAND_YIELD_N = 801.5


def test_offset_yield_is_the_hand_computed_intersection_to_0_1_percent():
    x, F = bilinear()
    a = analyze_curve(x, F, L0, AREA, AnalysisSettings(yield_method="offset",
                                                       yield_offset=0.002))
    assert a.stiffness_N_per_mm == pytest.approx(K1, rel=1e-9)
    assert a.yield_elongation_mm == pytest.approx(HAND_YIELD_MM, rel=1e-3)
    assert a.yield_force_N == pytest.approx(HAND_YIELD_N, rel=1e-3)
    assert a.yield_method == "offset 0.002"
    assert a.yield_offset_mm == pytest.approx(0.06)


def test_default_yield_stays_the_first_point_5_percent_below_the_line():
    """By hand: 800 + 20 (x − 8) < 0.95 · 100 x from x > 8.5333 mm: the sample at 8.54 mm."""
    x, F = bilinear()
    a = analyze_curve(x, F, L0, AREA)
    assert a.yield_elongation_mm == pytest.approx(8.54 - 0.088, abs=1e-9)
    assert a.yield_method == "tolerance 5%"


def test_an_offset_line_the_curve_never_meets_gives_the_failure_point_with_a_note():
    x = np.round(np.arange(0.0, 10.5, 0.01), 10)
    F = np.where(x <= 10.0, 100.0 * x, 10.0)  # linear to failure: no yield
    a = analyze_curve(x, F, L0, AREA, AnalysisSettings(yield_method="offset"))
    assert a.yield_elongation_mm == a.failure_elongation_mm
    assert any("never meets" in w for w in a.warnings)


def _study(tmp_path, analysis: str):
    x, F = bilinear()
    (tmp_path / "curves").mkdir()
    pd.DataFrame({"time_s": x / 0.9, "elongation_mm": x, "force_N": F}).to_csv(
        tmp_path / "curves" / "B1.csv", index=False)
    (tmp_path / "specimens.csv").write_text(
        "specimen,file,strain_rate_per_s,length_mm,area_mm2,data\n"
        f"B1,curves/B1.csv,0.03,{L0},{AREA},SYNTHETIC\n")
    (tmp_path / "study.toml").write_text(f'[study]\nsheet = "specimens.csv"\n\n[analysis]\n'
                                         f'{analysis}\n')
    return tmp_path / "study.toml"


def test_properties_csv_reports_the_offset_yield_from_the_manifest(tmp_path):
    manifest = _study(tmp_path, 'yield_method = "offset"\nyield_offset = 0.002')
    out = tmp_path / "p.csv"
    assert main(["properties", str(manifest), "--out", str(out), "--quiet"]) == 0
    row = pd.read_csv(out).iloc[0]
    assert row["yield_method"] == "offset 0.002"
    assert row["yield_elongation_mm"] == pytest.approx(HAND_YIELD_MM, rel=1e-3)
    assert row["yield_force_N"] == pytest.approx(HAND_YIELD_N, rel=1e-3)


def test_unknown_yield_method_is_refused_with_exit_2(tmp_path, capsys):
    manifest = _study(tmp_path, 'yield_method = "0.2%"')
    assert main(["properties", str(manifest), "--quiet"]) == 2
    # the settings layer names the file, the key, the value and what must hold
    assert "[analysis]: yield_method = '0.2%': must be one of 'tolerance', 'offset'" in \
        capsys.readouterr().err


def test_qa_figure_draws_the_offset_line_through_the_yield_point(tmp_path):
    import matplotlib.pyplot as plt

    import ligfit
    from ligfit.output.figures import plot_specimen
    from ligfit.properties import analyze_specimen

    st = ligfit.load_study(_study(tmp_path, 'yield_method = "offset"'))
    sp = st.specimens[0]
    a = analyze_specimen(sp, AnalysisSettings(yield_method="offset"))
    ax = plot_specimen(sp, a)
    fig = ax.figure if hasattr(ax, "figure") else ax
    line = next(ln for a_ in fig.axes for ln in a_.get_lines() if ln.get_gid() == "offset_line")
    xs, ys = np.asarray(line.get_xdata(), float), np.asarray(line.get_ydata(), float)
    slope = (ys[1] - ys[0]) / (xs[1] - xs[0])
    assert slope == pytest.approx(K1, rel=1e-9)
    # the line at the yield point (recorded axis: zero + yield elongation) is the yield force
    xy = a.zero_offset_mm + a.yield_elongation_mm
    assert ys[0] + slope * (xy - xs[0]) == pytest.approx(HAND_YIELD_N, rel=1e-3)
    plt.close("all")
