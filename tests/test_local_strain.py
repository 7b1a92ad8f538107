"""Issue 43: a local strain channel (extensometer, video, DIC) beside the crosshead.

Every record here is SYNTHETIC, written in Instron Bluehill's RawData layout (metadata lines,
a name row, a unit row) from a closed form: L0 = 20 mm, A = 4 mm², crosshead elongation
x = 0 ... 3.5 mm in 0.01 mm steps, force F = 100 x + 20 x² N, then a failure drop; the
local (extensometer) strain is 0.6 × x / L0 (the tissue strains less than the grips), written
in % with 6 decimals.  Expected values come from the file's own cells (read here with the
csv module), from numpy on those cells (``np.polyfit``, ``np.interp``), or by hand.
"""

from __future__ import annotations

import csv
import io
import math
from pathlib import Path

import numpy as np
import pytest

from ligfit.cli import main
from ligfit.core.settings import AnalysisSettings
from ligfit.io import load_study
from ligfit.io.curve import curve_from_raw
from ligfit.io.readers import read_curve
from ligfit.properties.table import analyze_specimen, properties_table

L0, AREA = 20.0, 4.0
RATIO = 0.6  # local strain / crosshead strain of the SYNTHETIC tissue


def _x_F() -> tuple[np.ndarray, np.ndarray]:
    x = np.round(np.arange(0, 351) * 0.01, 10)  # 0 ... 3.5 mm
    F = 100 * x + 20 * x**2
    x = np.concatenate([x, [3.51, 3.52, 3.53]])  # the failure drop
    F = np.concatenate([F, [30.0, 5.0, 1.0]])
    return x, F


def bluehill_text(local: np.ndarray | None = None, header: str = "",
                  local_name: str = "Tensile strain (Strain 1)") -> str:
    """A SYNTHETIC Bluehill RawData export; ``local``: the local strain (fraction; NaN = an
    empty cell), default 0.6 × x / L0."""
    x, F = _x_F()
    if local is None:
        local = RATIO * x / L0
    lines = ["Specimen properties : Length,\"20.00000\",mm",
             "Specimen properties : Width,\"4.00000\",mm",
             "Specimen properties : Thickness,\"1.00000\",mm", *header.splitlines(), "",
             f"Time,Extension,Load,{local_name},Tensile strain (Extension)",
             "(s),(mm),(N),(%),(mm/mm)"]
    for i, (xi, fi, li) in enumerate(zip(x, F, local, strict=True)):
        cell = "" if not np.isfinite(li) else f"{100 * li:.6f}"
        lines.append(f"{0.1 * i:.2f},{xi:.5f},{fi:.5f},{cell},{xi / L0:.7f}")
    return "\n".join(lines) + "\n"


def cells(text: str, column: str) -> np.ndarray:
    """A column of the SYNTHETIC export as written (its data rows, empty cells NaN)."""
    rows = list(csv.reader(io.StringIO(text)))
    top = next(i for i, r in enumerate(rows) if r and r[0] == "Time")
    k = rows[top].index(column)
    return np.array([float(r[k]) if r[k] else np.nan for r in rows[top + 2:] if r])


def _analysis(tmp_path: Path, text: str, settings: AnalysisSettings | None = None,
              name: str = "S1.csv"):
    p = tmp_path / name
    p.write_text(text)
    sheet = tmp_path / "specimens.csv"
    sheet.write_text("specimen,file,strain_rate_per_s,length_mm,area_mm2\n"
                     f"S1,{name},0.01,{L0},{AREA}\n")
    st = load_study(sheet)
    return st, analyze_specimen(st.specimens[0], settings)


def test_bluehill_strain_1_is_read_as_the_local_strain(tmp_path):
    text = bluehill_text()
    f = tmp_path / "S1.csv"
    f.write_text(text)
    raw = read_curve(f)
    roles = {c.name: c.role for c in raw.details["channels"]}
    assert roles["Tensile strain (Strain 1)"] == "local_strain"
    assert roles["Tensile strain (Extension)"] != "local_strain"  # from the crosshead
    curve = curve_from_raw(raw, L0, AREA)
    written = cells(text, "Tensile strain (Strain 1)") / 100  # % -> fraction
    assert curve.local_strain is not None
    np.testing.assert_allclose(curve.local_strain, written, rtol=0, atol=1e-15)
    assert curve.local_strain_column == "Tensile strain (Strain 1)"


def test_failure_strain_is_the_local_strain_at_the_failure_point(tmp_path):
    text = bluehill_text()
    st, a = _analysis(tmp_path, text)
    load = cells(text, "Load")
    local = cells(text, "Tensile strain (Strain 1)") / 100
    i_peak = int(np.argmax(load))  # the failure point: the peak before the drop
    assert a.strain_source == "local" and a.failure_strain_source == "local"
    assert abs(a.failure_strain - local[i_peak]) < 1e-6
    # by hand: 0.6 × 3.5 mm / 20 mm
    assert abs(a.failure_strain - 0.105) < 1e-6
    # the structural properties stay on the crosshead: F = 100 x + 20 x² at 3.5 mm = 595 N
    assert a.failure_force_N == pytest.approx(595.0, abs=1e-9)


def test_local_strain_at_0_6_of_the_crosshead_both_shown_material_from_local(tmp_path):
    text = bluehill_text()
    st, a = _analysis(tmp_path, text)
    df = properties_table(st, analyses=[a])
    assert df.loc[0, "strain_source"] == "local"
    # crosshead strain at failure from the load-bearing zero (1 % of 595 N = 5.95 N):
    # 100 x0 + 20 x0² = 5.95 (closed form; ligfit interpolates between 0.01 mm samples)
    x0 = (-100 + math.sqrt(100**2 + 4 * 20 * 5.95)) / (2 * 20)
    crosshead = (3.5 - x0) / L0
    assert a.local_failure_ratio == pytest.approx(0.105 / crosshead, rel=1e-4)
    assert "local and crosshead strain differ" in df.loc[0, "warnings"]
    # strain energy density from the local strain: ∫ σ dε, ε = 0.03 x (mm), σ = F/A,
    # from the zero to 3.5 mm: (0.03 / A) ∫ (100 x + 20 x²) dx (trapezoid error ~ h²)
    u = 0.03 / AREA * (50 * (3.5**2 - x0**2) + 20 / 3 * (3.5**3 - x0**3))
    assert a.strain_energy_density_mJ_per_mm3 == pytest.approx(u, rel=1e-4)
    # the QA figure draws the local curve beside the recorded one
    import matplotlib

    matplotlib.use("Agg")
    from ligfit.output.figures.specimen import plot_specimen

    ax = plot_specimen(st.specimens[0], a)
    assert "local_strain" in {ln.get_gid() for ln in ax.get_lines()}


def test_modulus_on_a_strain_window_equals_least_squares_on_the_same_samples(tmp_path):
    text = bluehill_text()
    window = (0.0005, 0.0025)
    s = AnalysisSettings(modulus_strain_window=window)
    _, a = _analysis(tmp_path, text, s)
    local = cells(text, "Tensile strain (Strain 1)") / 100
    stress = cells(text, "Load") / AREA
    i_peak = int(np.argmax(stress))
    sel = np.flatnonzero((local >= window[0]) & (local <= window[1]))
    sel = sel[sel <= i_peak]
    assert sel.size >= 3
    slope = np.polyfit(local[sel], stress[sel], 1)[0]
    assert abs(a.youngs_modulus_MPa - slope) <= 1e-9 * abs(slope)
    assert "strain window 0.0005-0.0025 (regression, local strain)" == a.modulus_method


def test_chord_modulus_between_the_window_ends(tmp_path):
    text = bluehill_text()
    window = (0.0005, 0.0025)
    s = AnalysisSettings(modulus_strain_window=window, modulus_window_method="chord")
    _, a = _analysis(tmp_path, text, s)
    local = cells(text, "Tensile strain (Strain 1)") / 100
    stress = cells(text, "Load") / AREA
    lo, hi = (np.interp(e, local[:351], stress[:351]) for e in window)  # increasing strain
    assert a.youngs_modulus_MPa == pytest.approx((hi - lo) / (window[1] - window[0]),
                                                 rel=1e-12)


def test_crosshead_strain_source_ignores_the_local_channel(tmp_path):
    text = bluehill_text()
    st, a = _analysis(tmp_path, text, AnalysisSettings(strain_source="crosshead"))
    assert a.strain_source == "crosshead"
    assert a.failure_strain == pytest.approx(a.failure_elongation_mm / L0, rel=1e-15)
    assert a.youngs_modulus_MPa == pytest.approx(a.stiffness_N_per_mm * L0 / AREA, rel=1e-15)


@pytest.mark.parametrize("how", ["frozen", "blank"])
def test_an_extensometer_removed_before_failure_falls_back_to_the_crosshead(tmp_path, how):
    x, _ = _x_F()
    local = RATIO * x / L0
    off = x > 2.5  # removed at 2.5 mm of 3.5
    local[off] = RATIO * 2.5 / L0 if how == "frozen" else np.nan
    st, a = _analysis(tmp_path, bluehill_text(local))
    x0 = (-100 + math.sqrt(100**2 + 4 * 20 * 5.95)) / (2 * 20)
    assert a.failure_strain_source == "crosshead"
    assert a.failure_strain == pytest.approx((3.5 - x0) / L0, abs=1e-5)
    words = "; ".join(a.warnings)
    assert "the local strain ends before failure" in words
    assert ("frozen" if how == "frozen" else "no values") in words
    assert "failure strain and strain energy density from the crosshead" in words
    # the modulus still comes from the local strain: the force band (20-80 % of 595 N)
    # ends at F = 476 N, x = 3.01 mm, after the extensometer stopped: only the part it
    # measured is used, which the method says
    assert a.strain_source == "local"
    assert "the local strain ends" in a.modulus_method


def test_named_in_the_manifest(tmp_path):
    text = bluehill_text(local_name="Channel B")  # no name ligfit would recognise
    (tmp_path / "S1.csv").write_text(text)
    (tmp_path / "specimens.csv").write_text(
        "specimen,file,strain_rate_per_s,length_mm,area_mm2\n"
        f"S1,S1.csv,0.01,{L0},{AREA}\n")
    (tmp_path / "study.toml").write_text(
        '[study]\nsheet = "specimens.csv"\n[import]\ncolumns = {local_strain = "Channel B"}\n')
    st = load_study(tmp_path / "study.toml")
    assert st.specimens[0].curve.local_strain_column == "Channel B"
    a = analyze_specimen(st.specimens[0])
    assert abs(a.failure_strain - 0.105) < 1e-6
    # without the mapping the column is not a local strain
    st2 = load_study(tmp_path / "specimens.csv")
    assert st2.specimens[0].curve.local_strain is None


def test_vendor_header_values_are_checked(tmp_path):
    # the header states Bluehill's own results: tensile strength 595 / 4 = 148.75 MPa and
    # the strain at tensile strength 10.5 % (rounded as Bluehill writes them), and a
    # maximum load 5 % off (600 N written for a 595 N peak -> the check must name it)
    header = ("Results : Tensile strength,\"148.750\",MPa\n"
              "Results : Tensile strain at Tensile strength,\"10.500\",%\n"
              "Results : Maximum Load,\"625.0\",N")
    st, a = _analysis(tmp_path, bluehill_text(header=header))
    df = properties_table(st, analyses=[a])
    assert df.loc[0, "vendor_failure_stress_MPa"] == pytest.approx(148.75, rel=1e-12)
    assert df.loc[0, "vendor_failure_strain"] == pytest.approx(0.105, rel=1e-12)
    # ligfit equals the header to its rounding (3 decimals of %: 5e-6 as a fraction)
    assert abs(a.failure_strain - 0.105) <= 5e-6
    assert abs(a.failure_stress_MPa - 148.75) <= 5e-4
    mism = [w for w in a.warnings if "disagree" in w]
    assert len(mism) == 1 and mism[0].startswith("failure_force_N")
    assert "-4.8%" in mism[0]  # 595 / 625 - 1


def _keep_going_study(tmp_path: Path) -> Path:
    for sid in ("S1", "S2", "S3"):
        (tmp_path / f"{sid}.csv").write_text(bluehill_text())
    (tmp_path / "S4.csv").write_text(  # a record of 4 points
        "time_s,elongation_mm,force_N\n0,0,0\n1,0.1,10\n2,0.2,20\n3,0.3,5\n")
    sheet = tmp_path / "specimens.csv"
    sheet.write_text("specimen,file,strain_rate_per_s,length_mm,area_mm2\n" + "".join(
        f"{s},{s}.csv,0.01,{L0},{AREA}\n" for s in ("S1", "S2", "S3", "S4")))
    return sheet


def test_properties_keep_going_excludes_a_4_point_record(tmp_path, capsys):
    sheet = _keep_going_study(tmp_path)
    out = tmp_path / "p.csv"
    assert main(["properties", str(sheet), "--out", str(out), "--quiet"]) == 2
    assert not out.exists()
    capsys.readouterr()
    assert main(["properties", str(sheet), "--out", str(out), "--quiet",
                 "--keep-going"]) == 0
    err = capsys.readouterr().err
    assert "kept going: 3 specimens analysed, 1 excluded" in err and "S4" in err
    import pandas as pd

    df = pd.read_csv(out)
    assert list(df["specimen"]) == ["S1", "S2", "S3", "S4"]
    assert list(df["excluded"]) == [False, False, False, True]
    assert "4 data points" in df.loc[3, "exclude_reason"]
    assert (df.loc[:2, "strain_source"] == "local").all()
