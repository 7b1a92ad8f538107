"""Every real vendor sample and every quirk fixture parses to the right columns and units."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from ligfit.core.errors import LigfitError
from ligfit.io import curve_from_raw, read_curve
from ligfit.io.decoding import decode
from ligfit.io.text import find_table
from ligfit.io.units import factor

from .conftest import FIXTURES, VENDOR, fixture_curve, run_cli


@pytest.mark.parametrize("name, reader, force_scale", [
    ("zwick_testxpert_cp1252.txt", "zwick", 1.0),
    ("shimadzu_trapezium_sjis.csv", "shimadzu", 1.0),
    ("mts_793_mpt.txt", "mts", 1.0),
    ("mts_testsuite.txt", "mts", 1.0),
    ("bluehill_universal_bom.csv", "bluehill-universal", 1.0),
    ("generic_negative.csv", "generic", 1.0),
])
def test_fixture_parses_to_known_curve_in_newtons_and_mm(name, reader, force_scale):
    t, x, F = fixture_curve()
    raw = read_curve(FIXTURES / name)
    assert raw.reader == reader
    c = curve_from_raw(raw)
    np.testing.assert_allclose(c.time_s, t, atol=1e-9)
    np.testing.assert_allclose(c.elongation_mm, x, rtol=1e-6, atol=1e-6)
    np.testing.assert_allclose(c.force_N, F * force_scale, rtol=1e-6, atol=1e-4)


def test_german_and_japanese_channel_names_are_recognised():
    z = read_curve(FIXTURES / "zwick_testxpert_cp1252.txt")
    assert z.columns == {"time": "Prüfzeit", "force": "Standardkraft", "elongation": "Standardweg"}
    assert z.metadata["Prüfer"] == "Müller"
    s = read_curve(FIXTURES / "shimadzu_trapezium_sjis.csv")
    assert s.columns == {"time": "時間", "force": "試験力", "elongation": "ストローク"}
    assert s.units_as_read["force"] == "kN"


def test_bluehill_universal_thousands_separator_in_quoted_metadata_is_kept():
    raw = read_curve(FIXTURES / "bluehill_universal_bom.csv")
    assert raw.metadata["Load cell capacity"] == "5,000 N"
    assert raw.units_as_read == {"time": "s", "elongation": "in", "force": "lbf"}


def test_stress_strain_export_with_percent_strain_converts_with_metadata_geometry():
    t, x, F = fixture_curve()
    raw = read_curve(FIXTURES / "tinius_olsen_horizon.csv")
    assert raw.reader == "tinius-olsen"
    assert raw.geometry_from_metadata() == {"length_mm": 25.0, "area_mm2": 40.0}
    c = curve_from_raw(raw)
    np.testing.assert_allclose(c.elongation_mm, x, atol=1e-5)
    np.testing.assert_allclose(c.force_N, F, rtol=1e-6, atol=1e-4)


def test_two_data_blocks_longest_by_default_first_by_option():
    t, x, F = fixture_curve()
    whole = curve_from_raw(read_curve(FIXTURES / "generic_two_blocks.csv"))
    assert len(whole) == len(t)
    np.testing.assert_allclose(whole.time_s, t, atol=1e-9)  # ms -> s
    np.testing.assert_allclose(whole.elongation_mm, x, atol=1e-9)  # m -> mm
    first = read_curve(FIXTURES / "generic_two_blocks.csv", block=1)
    assert len(first.channels["force"]) == 10


def _split_export(first: int) -> str:
    """The fixture curve as canonical CSV with its header repeated before row ``first``."""
    t, x, F = fixture_curve()
    rows = [f"{a},{b},{c}\n" for a, b, c in zip(t, x, F, strict=True)]
    head = "time_s,elongation_mm,force_N\n"
    return head + "".join(rows[:first]) + head + "".join(rows[first:])


def test_two_data_blocks_of_comparable_size_are_named_in_the_import_notes(tmp_path):
    # 60 rows split 25 + 35: header line 1, rows on lines 2-26, header 27, rows 28-62
    f = tmp_path / "split.csv"
    f.write_text(_split_export(25))
    raw = read_curve(f)
    assert len(raw.channels["force"]) == 35  # the longest block, as before
    assert raw.channels["elongation"][0] == pytest.approx(0.1 * 12.5)  # row 26: t = 12.5 s
    assert raw.notes == (
        "the file holds 2 data blocks of comparable size (block 1: lines 2–26, 25 rows; "
        "block 2: lines 28–62, 35 rows); read block 2 (the longest), ignored block 1: if the "
        "test is split over them, join them into one block (delete the repeated header lines) "
        "or split the file; [import] block = 1 in the manifest reads block 1 of every curve",)
    assert raw.metadata == {}  # block 1's rows and header are data, not key = value pairs
    asked = read_curve(f, block=1)  # the user chose: no note
    assert len(asked.channels["force"]) == 25 and asked.notes == ()


def test_comparable_blocks_note_reaches_properties_warnings_and_check_lines(tmp_path):
    (tmp_path / "split.csv").write_text(_split_export(25))
    sheet = tmp_path / "s.csv"
    sheet.write_text("specimen,file,strain_rate_per_s,length_mm,area_mm2\n"
                     "S1,split.csv,0.003,30,50\n")
    code, _, err = run_cli("properties", str(sheet), "--out", str(tmp_path / "p.csv"))
    assert code == 0, err
    warnings = pd.read_csv(tmp_path / "p.csv")["warnings"][0]
    assert "the file holds 2 data blocks of comparable size" in warnings
    # one line per kind of finding (issue 42): a note, naming the specimen
    assert "check: note: S1: the file holds 2 data blocks" in err
    assert "read block 2 (the longest), ignored block 1" in err


@pytest.mark.parametrize("small, large, noted", [
    (19, 100, False),  # 19 % of the rows but under 20 rows: a results table
    (25, 1000, False),  # 20+ rows but 2.5 %: a batch's results beside the curve
    (100, 1000, True),  # 10 %: a part of the record
    (20, 200, True),
])
def test_block_note_thresholds_twenty_rows_and_ten_percent(small, large, noted):
    text = ("name,Fmax\n" + "".join(f"{i},{i * 2}\n" for i in range(small))
            + "\ntime_s,elongation_mm,force_N\n"
            + "".join(f"{i / 10},{i / 100},{i}\n" for i in range(large)))
    table = find_table(text, "x.csv")
    assert table.data.shape == (large, 3)
    assert bool(table.notes) is noted
    assert table.metadata == {}  # the other block's header and rows are not key = value pairs


@pytest.mark.parametrize("path", sorted(
    p for p in [*FIXTURES.glob("*.csv"), *FIXTURES.glob("*.txt"), *VENDOR.rglob("*.csv")]
    if p.name not in {"qa_silicones_study.csv"}), ids=lambda p: p.name)
def test_fixtures_and_vendor_samples_get_no_block_note(path):
    """generic_two_blocks.csv (10 + 60 rows) and the real exports read as before."""
    table = find_table(decode(path.read_bytes(), path), path)
    assert table.notes == []


def test_negative_tension_export_is_flipped_and_noted():
    c = curve_from_raw(read_curve(FIXTURES / "generic_negative.csv"))
    assert c.force_N.max() > 0 and any("flipped" in n for n in c.notes)
    c2 = curve_from_raw(read_curve(FIXTURES / "generic_negative.csv"), sign="none")
    assert c2.force_N.max() <= 0


def test_real_bluehill2_cyclic_compression_export():
    """Instron Bluehill 2 RawData (CC0, bluer package): 18 011 rows at 50 Hz, values from SOURCE."""
    f = VENDOR / "bluer_bluehill2_cyclic_CC0" / "vero_clear.is_ccyclic_RawData" / \
        "Specimen_RawData_6.csv"
    raw = read_curve(f)
    assert raw.reader == "bluehill"
    assert raw.columns == {"time": "Time", "force": "Load", "elongation": "Extension"}
    assert raw.units_as_read == {"time": "(sec)", "force": "(N)", "elongation": "(mm)"}
    assert raw.metadata["Specimen label"] == "22L.3"
    assert len(raw.channels["time"]) == 18011
    assert raw.channels["time"][-1] == pytest.approx(360.0, abs=0.1)
    assert raw.channels["force"].min() == pytest.approx(-53, abs=0.5)
    assert raw.channels["elongation"].min() == pytest.approx(-12.0, abs=0.1)
    c = curve_from_raw(raw)  # compression exported negative -> flipped
    assert c.force_N.max() == pytest.approx(53, abs=0.5)


@pytest.mark.parametrize("name", ["Ecoflex 00-30.csv", "Dragon Skin 10 MEDIUM.csv",
                                  "Ecoflex 00-35 FAST.csv"])
def test_real_instron_silicone_exports_stress_strain_with_cm2_area(name):
    """Soft Robotics Materials Database (ODbL/DbCL): semicolon CSV, metadata, area in cm²."""
    raw = read_curve(VENDOR / "soro_materials_db_silicones_ODbL" / name)
    assert raw.columns["strain"] == "Engineering Strain"
    assert raw.columns["stress"] == "Engineering Stress (MPa)"
    assert raw.geometry_from_metadata() == {"length_mm": 33.0, "area_mm2": pytest.approx(18.0)}
    c = curve_from_raw(raw)
    # force = stress x 18 mm², elongation = strain x 33 mm
    np.testing.assert_allclose(c.force_N, raw.channels["stress"] * 18.0)
    np.testing.assert_allclose(c.elongation_mm, raw.channels["strain"] * 33.0)


def test_utf8_bom_and_encodings_decode():
    assert decode(b"\xef\xbb\xbftime_s", "x") == "time_s"
    assert decode("Prüfzeit".encode("cp1252"), "x") == "Prüfzeit"
    assert decode("試験力".encode("shift_jis"), "x") == "試験力"


@pytest.mark.parametrize("text, expected", [
    ("a,b\n1,2\n3,4\n", [[1, 2], [3, 4]]),
    ("a;b;\n1,5;2,25;\n-,5;1E3;\n", [[1.5, 2.25], [-0.5, 1000]]),
    ('"a","b"\n"1","2.5e-3"\n"-.015625","3"\n', [[1, 0.0025], [-0.015625, 3]]),
    ("a\tb\n1.0\t2\n3\t4\n", [[1, 2], [3, 4]]),
])
def test_delimiters_decimal_commas_quotes_and_enotation(text, expected):
    t = find_table(text, "x")
    np.testing.assert_allclose(t.data, expected)


@pytest.mark.parametrize("q, unit, f", [("force", "kN", 1000), ("force", "lbf", 4.4482216152605),
                                        ("length", "in", 25.4), ("length", "m", 1000),
                                        ("time", "min", 60), ("time", "ms", 1e-3),
                                        ("strain", "%", 0.01), ("area", "cm^2", 100)])
def test_unit_factors_are_the_standard_definitions(q, unit, f):
    assert factor(q, unit) == pytest.approx(f)


def test_text_with_many_control_characters_is_refused_as_binary_but_whitespace_is_not():
    # more than 1 % control characters other than \t \n \v \f \r (here \x01-\x08, \x1b,
    # \x1f, no NUL byte) is a binary file; any amount of that whitespace is text
    from ligfit.core.errors import InputFileError
    from ligfit.io.decoding import decode_detected

    body = "time;force\n" + "0,1;2,5\n" * 200
    ctrl = "".join(chr(c) for c in (1, 2, 3, 4, 5, 6, 7, 8, 0x1B, 0x1F))
    with pytest.raises(InputFileError, match="binary file"):
        decode_detected((body + ctrl * 20).encode(), "x.csv")
    text, enc = decode_detected((body + ctrl[:1]).encode(), "x.csv")  # < 1 %: text
    assert enc == "utf-8" and text.endswith("\x01")
    spaced = body.replace("\n", "\r\n") + "\t\f\v" * 500
    assert decode_detected(spaced.encode(), "x.csv")[0] == spaced


def test_force_against_percent_strain_is_read_with_the_sheets_length(tmp_path):
    # a machine that exports load and strain (%) but no extension: elongation = ε·L0
    t = np.arange(50) * 0.1
    strain_pct = t * 2.0  # 2 %/s
    load = 25.0 * strain_pct
    p = tmp_path / "load_strain.csv"
    p.write_text("Time (s),Strain (%),Load (N)\n"
                 + "".join(f"{a:.2f},{b:.3f},{c:.3f}\n" for a, b, c in zip(t, strain_pct, load,
                                                                           strict=True)))
    c = curve_from_raw(read_curve(p), length_mm=32.0, area_mm2=50.0)
    np.testing.assert_allclose(c.elongation_mm, strain_pct / 100 * 32.0, rtol=1e-12)
    np.testing.assert_allclose(c.force_N, load, rtol=1e-12)
    assert any("elongation computed from strain with L0 = 32 mm" in n for n in c.notes)
    with pytest.raises(LigfitError, match="no resting length"):
        curve_from_raw(read_curve(p))  # no length: refused, not guessed


def test_a_file_without_elongation_names_that_column_in_its_hint(tmp_path):
    p = tmp_path / "load_only.csv"
    p.write_text("Time (s),Load (N)\n" + "".join(f"{i * 0.1:.1f},{i:.1f}\n" for i in range(30)))
    with pytest.raises(LigfitError, match=r'elongation = "Extension".*strain column'):
        read_curve(p)


def test_rows_with_their_last_cells_empty_stay_in_the_curve(tmp_path):
    # a vendor export whose load and extension are blank for five samples ("12.00,,"): the
    # table finder took those rows as a block break and read only the longer half
    rows = ["Test report", "Specimen,S1", "", "Time (s),Extension (mm),Load (N)"]
    for i in range(300):
        t = i * 0.1
        rows.append(f"{t:.2f},,," if 120 <= i < 125 else f"{t:.2f},{t * 0.5:.3f},{t * 50:.2f},")
    p = tmp_path / "gap.csv"
    p.write_text("\n".join(rows) + "\n")
    raw = read_curve(p)
    assert raw.details["blocks"] == 1
    c = curve_from_raw(raw, 30.0, 50.0)
    assert len(c.force_N) == 295 and "5 rows with missing values were dropped" in c.notes
    kept = np.r_[0:120, 125:300] * 0.1
    np.testing.assert_allclose(c.elongation_mm, kept * 0.5, atol=5e-4)
    np.testing.assert_allclose(c.force_N, kept * 50, atol=5e-3)
