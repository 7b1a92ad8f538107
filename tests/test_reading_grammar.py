"""Reading what real exports write (issue 35, part B): one unit grammar, Cyrillic code
pages, side-cell geometry, stretch columns and strain cut-offs above 100 %.

Every record here is SYNTHETIC (a straight line F = 10 N/mm × ΔL), written in the
layout a vendor uses, so the expected numbers are known by construction.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import ligfit
from ligfit.core.constants import MAX_STRAIN_LIMIT, check_max_strain
from ligfit.core.errors import InputFileError
from ligfit.core.settings import FitSettings
from ligfit.fitting.curves import raise_to
from ligfit.io import units
from ligfit.io.curve import curve_from_raw
from ligfit.io.readers import read_curve

X = np.linspace(0.0, 5.0, 60)  # mm
F = 10.0 * X  # N


@pytest.mark.parametrize(("unit", "quantity", "factor"), [
    ("mN", "force", 1e-3), ("kN", "force", 1e3), ("N", "force", 1.0), ("daN", "force", 10.0),
    ("µN", "force", 1e-6), ("kPa", "stress", 1e-3), ("MPa", "stress", 1.0),
    ("GPa", "stress", 1e3), ("Pa", "stress", 1e-6), ("µm", "length", 1e-3),
    ("um", "length", 1e-3), ("mm", "length", 1.0), ("m", "length", 1e3), ("cm", "length", 10.0),
    ("nm", "length", 1e-6), ("ms", "time", 1e-3), ("mm2", "area", 1.0),
    ("cm2", "area", 100.0), ("m^2", "area", 1e6)])
def test_one_grammar_reads_prefix_times_unit(unit, quantity, factor):
    # factor from the definition: 10^prefix (squared for an area) x the base unit in
    # ligfit's units (N, mm, MPa, s, mm²)
    assert units.factor(quantity, unit) == pytest.approx(factor, rel=1e-12)


@pytest.mark.parametrize("name", ["force_mN", "Force (mN)", "Force [mN]", "Kraft in mN"])
def test_a_millinewton_column_is_read_as_mN_wherever_its_unit_is_written(tmp_path, name):
    sep = ";" if "," in name else ","
    lines = [f"time_s{sep}elongation_mm{sep}{name}"]
    lines += [f"{i * 0.1:.2f}{sep}{x:.4f}{sep}{1000 * f:.3f}" for i, (x, f) in
              enumerate(zip(X, F, strict=True))]
    (tmp_path / "r.csv").write_text("\n".join(lines) + "\n")
    c = curve_from_raw(read_curve(tmp_path / "r.csv"))
    assert c.force_N.max() == pytest.approx(F.max(), rel=1e-6)  # 50 N, not 50 000


def _russian(tmp_path, encoding: str):
    text = "Испытание;Образец 1\nВремя, с;Сила, кН;Удлинение, мм\n" + "\n".join(
        f"{i * 0.1:.2f};{f / 1000:.5f};{x:.4f}".replace(".", ",")
        for i, (x, f) in enumerate(zip(X, F, strict=True))) + "\n"
    p = tmp_path / f"{encoding}.csv"
    p.write_bytes(text.encode(encoding))
    return p


@pytest.mark.parametrize("encoding", ["cp1251", "koi8_r", "cp866"])
def test_a_cyrillic_export_is_decoded_in_its_code_page(tmp_path, encoding):
    raw = read_curve(_russian(tmp_path, encoding))
    assert raw.details["encoding"].startswith(encoding)
    assert raw.columns == {"time": "Время, с", "force": "Сила, кН", "elongation": "Удлинение, мм"}
    c = curve_from_raw(raw)
    assert c.force_N.max() == pytest.approx(F.max(), rel=1e-6)
    assert c.elongation_mm.max() == pytest.approx(X.max(), rel=1e-6)


def test_side_cell_geometry_is_the_specimen_geometry_when_the_sheet_gives_none(tmp_path):
    rows = ["Time (s),Force (N),Extension (mm),,Original Length (mm),Original Diameter (mm)"]
    rows += [f"{i * 0.1:.2f},{f:.4f},{x:.4f}" + (",,25.4,3.2" if i == 0 else "")
             for i, (x, f) in enumerate(zip(X, F, strict=True))]
    (tmp_path / "r.csv").write_text("\n".join(rows) + "\n")
    (tmp_path / "s.csv").write_text("specimen,file,strain_rate_per_s\nA,r.csv,0.01\n")
    st = ligfit.load_study(tmp_path / "s.csv")
    sp = st.specimens[0]
    assert sp.length_mm == pytest.approx(25.4)
    assert sp.area_mm2 == pytest.approx(math.pi * 3.2 ** 2 / 4)  # from the definition
    assert "export 'Original Length (mm)'" in sp.geometry_source
    assert "Original Diameter (mm)" in sp.geometry_source
    row = ligfit.properties_table(st).iloc[0]
    assert "export 'Original Length (mm)'" in row["geometry_source"]


def _stretch_file(tmp_path, name: str, start: float = 1.0) -> object:
    strain = X / 20.0
    (tmp_path / "r.csv").write_text(f"time_s,force_N,{name}\n" + "\n".join(
        f"{i * 0.1:.2f},{f:.4f},{start + e:.6f}"
        for i, (f, e) in enumerate(zip(F, strain, strict=True))) + "\n")
    return tmp_path / "r.csv"


def test_a_stretch_column_is_converted_to_strain_with_a_note(tmp_path):
    raw = read_curve(_stretch_file(tmp_path, "stretch"))
    c = curve_from_raw(raw, length_mm=20.0)
    assert c.elongation_mm.max() == pytest.approx(X.max(), rel=1e-5)  # (λ - 1) L0
    assert any("stretch L/L0: converted to strain" in n for n in c.notes)


def test_a_strain_column_starting_near_one_is_refused_with_a_fix_that_works(tmp_path):
    path = _stretch_file(tmp_path, "strain", start=0.95)
    with pytest.raises(InputFileError, match=r'strain = \\?"stretch\\?"'):
        read_curve(path)
    raw = read_curve(path, units={"strain": "stretch"})  # the fix the message names
    c = curve_from_raw(raw, length_mm=20.0)
    assert c.elongation_mm[0] == pytest.approx(-0.05 * 20.0, rel=1e-6)
    assert c.elongation_mm.max() - c.elongation_mm.min() == pytest.approx(X.max(), rel=1e-5)


def test_max_strain_above_one_is_accepted_and_every_suggestion_is_accepted():
    assert FitSettings(max_strain=1.5).max_strain == 1.5
    assert check_max_strain(3.0) == 3.0
    with pytest.raises(ligfit.LigfitError, match="give 0.3 for 30 %"):
        check_max_strain(30)
    for reach in (0.2, 0.9, 1.6, 4.0, 9.9, 25.0):
        words = raise_to(reach)
        suggested = float(words.split("max_strain = ")[1].split(" ")[0])
        assert suggested >= min(reach, MAX_STRAIN_LIMIT)
        assert check_max_strain(suggested) == suggested  # accepted by the settings
