"""Issue 27: real exports' long tail read by construction (SYNTHETIC fixtures, see
tests/fixtures/write_long_tail_fixtures.py), each to the known fixture curve."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from ligfit.core.errors import InputFileError
from ligfit.io import curve_from_raw, read_curve
from ligfit.io.readers import split_name_unit
from ligfit.io.text import decode_detected, find_table

from .conftest import FIXTURES, fixture_curve

LT = FIXTURES / "long_tail"
SCALE = 10.0  # the long-tail fixtures' force scale (write_long_tail_fixtures.FORCE_SCALE)


def known() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    t, x, F = fixture_curve()
    return t, x, F * SCALE


def assert_known_curve(raw, area_mm2=None, length_mm=None):
    t, x, F = known()
    c = curve_from_raw(raw, length_mm, area_mm2)
    np.testing.assert_allclose(c.elongation_mm, x, rtol=1e-6, atol=1e-6)
    np.testing.assert_allclose(c.force_N, F, rtol=1e-6, atol=1e-4)
    if c.time_s is not None:
        np.testing.assert_allclose(c.time_s, t, atol=1e-9)
    return c


def test_bluehill_forces_with_thousands_separators_read_whole():
    raw = read_curve(LT / "bluehill_rawdata_thousands.csv")
    assert raw.reader == "bluehill" and raw.details["blocks"] == 1
    assert raw.details["rows"] == 60
    assert_known_curve(raw)
    # the header's tensile strength x width x thickness is the maximum load (Bluehill's own)
    s = float(raw.metadata["Tensile stress at Tensile strength"].split()[0].replace(",", ""))
    g = raw.geometry_from_metadata()
    assert raw.channels["force"].max() == pytest.approx(s * g["area_mm2"], rel=1e-6)
    assert g["length_mm"] == 26.0


def test_a_bad_row_in_a_quoted_thousands_table_is_named_by_its_own_line(tmp_path):
    lines = (LT / "bluehill_rawdata_thousands.csv").read_text().splitlines()
    k = 40  # 0-based: file line 41
    lines[k] = lines[k].replace(lines[k].split(",")[1], '"x.y"', 1)
    p = tmp_path / "bad.csv"
    p.write_text("\n".join(lines) + "\n")
    with pytest.raises(InputFileError, match=r"line 41\b"):
        read_curve(p)


def test_geometry_beside_the_data_is_metadata_not_channels():
    raw = read_curve(LT / "geometry_beside_data.csv")
    assert raw.columns == {"time": "Time", "elongation": "Extension", "force": "Load"}
    assert raw.geometry_from_metadata() == {"length_mm": 26.0,
                                            "area_mm2": pytest.approx(10.144 * 1.989)}
    assert any("beside the table" in n and "Width = 10.144 mm" in n for n in raw.notes)
    assert_known_curve(raw)


def test_nul_bytes_are_a_note_and_a_voltage_unit_row_is_not_the_name_row():
    raw = read_curve(LT / "nul_bytes_voltage_unit.txt")
    assert raw.columns == {"time": "Elapsed Time", "elongation": "Displacement",
                           "force": "Load"}
    assert raw.metadata["File Name"] == "specimen_07.TXT"
    assert any("3 NUL/control bytes removed" in n and "line 1" in n for n in raw.notes)
    assert_known_curve(raw)


def test_a_file_of_mostly_nul_bytes_is_still_binary():
    with pytest.raises(InputFileError, match="binary"):
        decode_detected(b"Time,Load\n" + b"\x00" * 500 + b"1,2\n", "x.bin")


def test_gb18030_chinese_names_are_detected_and_recognised():
    raw = read_curve(LT / "gb18030_chinese_names.csv")
    assert raw.details["encoding"].startswith("gb18030")
    assert raw.columns == {"time": "时间", "elongation": "位移", "force": "力"}
    assert raw.units_as_read["force"] == "(kN)"
    assert_known_curve(raw)


def test_a_unit_row_alone_assigns_roles_with_a_note():
    raw = read_curve(LT / "gb18030_unit_row_only.csv")
    assert raw.columns == {"time": "通道1", "elongation": "通道2", "force": "通道3"}
    assert sum("taken as" in n and "from its unit" in n for n in raw.notes) == 3
    assert_known_curve(raw)


def test_korean_names_are_recognised():
    raw = read_curve(LT / "korean_names.csv")
    assert raw.columns == {"time": "시간(s)", "elongation": "변위(mm)", "force": "하중(N)"}
    assert_known_curve(raw)


def test_mojibake_names_name_the_likely_encoding_and_the_import_key(tmp_path):
    # GB18030 bytes forced through cp1252: [Ê±¼ä, Î»ÒÆ, Á¦] and no unit row
    p = tmp_path / "gbk.csv"
    t, x, F = known()
    p.write_bytes(("时间,位移,力\n" + "".join(f"{a},{b},{c}\n" for a, b, c in zip(
        t, x, F, strict=True))).encode("gb18030"))
    with pytest.raises(InputFileError, match=r'gb18030.*\[import\] encoding = "gb18030"'):
        read_curve(p, encoding="cp1252")
    assert read_curve(p).columns["force"] == "力"  # detected unaided


@pytest.mark.parametrize("name, unit", [("strain_percent", "%"), ("strain_pct", "%"),
                                        ("Strain (%)", "%"), ("stress_MPa", "MPa"),
                                        ("force_kN", "kN"), ("elongation_mm", "mm"),
                                        ("stress_MPa_0.1pct_per_min", "MPa")])
def test_units_in_name_suffixes_and_rates_inside_names(name, unit):
    assert split_name_unit(name)[1] == unit


def test_several_stress_columns_are_refused_naming_them_and_one_is_read_by_column():
    p = LT / "wide_stress_per_rate.csv"
    with pytest.raises(InputFileError, match=r"3 columns hold stress.*"
                       r"stress_MPa_0\.1pct_per_min.*wide = \"stress\""):
        read_curve(p)
    _, x, F = known()
    for k, col in enumerate(["stress_MPa_0.1pct_per_min", "stress_MPa_1pct_per_min",
                             "stress_MPa_10pct_per_min"]):
        raw = read_curve(f"{p}#{col}", wide="stress")
        assert raw.columns["stress"] == col and raw.source.endswith("#" + col)
        np.testing.assert_allclose(raw.channels["stress"], F / 20.0 * (k + 1), rtol=1e-6)
        # strain_percent is a percentage: x / 26 mm as a fraction
        np.testing.assert_allclose(raw.channels["strain"], x / 26.0, rtol=1e-5, atol=1e-7)
        c = curve_from_raw(raw, 26.0, 20.0)
        np.testing.assert_allclose(c.force_N, F * (k + 1), rtol=1e-5, atol=1e-4)
    raw = read_curve(p, columns={"stress": "stress_MPa_1pct_per_min"})
    np.testing.assert_allclose(raw.channels["stress"], F / 20.0 * 2, rtol=1e-6)


# --- property: every disguise of a plain CSV reads to the same numbers --------------------

values = st.floats(-5e4, 5e4, allow_nan=False).map(lambda v: round(v, 4))


def _plain_and_disguised(cols, disguises):
    n = len(cols[0])
    names, units = ["Time", "Extension", "Load"], ["(s)", "(mm)", "(N)"]
    plain = ["Time (s),Extension (mm),Load (N)"]
    plain += [",".join(f"{c[i]:.4f}" for c in cols) for i in range(n)]
    delim = ";" if "decimal comma" in disguises else ","
    if "gb18030" in disguises:
        names = ["时间", "位移", "力"]
    extra = "unknown unit" in disguises
    lines = [delim.join(names + (["Aux"] if extra else [])),
             delim.join(units + (["V"] if extra else []))]
    for i in range(n):
        cells = []
        for c in cols:
            v = c[i]
            s = f"{v:,.4f}" if "thousands" in disguises else f"{v:.4f}"
            if "decimal comma" in disguises:
                s = s.replace(",", " ").replace(".", ",").replace(" ", ".")
            if "quoted" in disguises or ("thousands" in disguises and delim == ","):
                s = f'"{s}"'
            cells.append(s)
        aux = "0,5" if "decimal comma" in disguises else "0.5"
        lines.append(delim.join(cells + ([aux] if extra else [])))
    head = "Operator,X\x00\n" if "nul" in disguises else ""
    text = head + "\n".join(lines) + "\n"
    data = text.encode("gb18030" if "gb18030" in disguises else "utf-8")
    if "bom" in disguises and "gb18030" not in disguises:
        data = b"\xef\xbb\xbf" + data
    return "\n".join(plain) + "\n", data


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow,
                                                                  HealthCheck.function_scoped_fixture])
@given(n=st.integers(3, 30), data=st.data(),
       disguises=st.sets(st.sampled_from(["thousands", "quoted", "decimal comma", "bom", "nul",
                                          "unknown unit", "gb18030"]), min_size=1))
def test_disguised_curve_reads_to_the_same_numbers_as_its_plain_csv(tmp_path, n, data,
                                                                     disguises):
    cols = [data.draw(st.lists(values, min_size=n, max_size=n)) for _ in range(3)]
    plain, disguised = _plain_and_disguised(cols, disguises)
    a, b = tmp_path / "plain.csv", tmp_path / "disguised.csv"
    a.write_text(plain)
    b.write_bytes(disguised)
    ra, rb = read_curve(a), read_curve(b)
    for ch in ("time", "elongation", "force"):
        np.testing.assert_array_equal(rb.channels[ch], ra.channels[ch])
        np.testing.assert_allclose(ra.channels[ch], cols[("time", "elongation", "force")
                                                          .index(ch)], rtol=0, atol=5e-5)


def test_find_table_keeps_a_quoted_thousands_cell_as_one_field():
    t = find_table('Time,Load\n"1.0","1,004.80328"\n"2.0","2,000.5"\n"3.0","999.25"\n', "x")
    np.testing.assert_array_equal(t.data, [[1.0, 1004.80328], [2.0, 2000.5], [3.0, 999.25]])


def test_inspect_applies_the_manifests_import_settings(tmp_path, capsys):
    from ligfit.cli import main

    p = tmp_path / "wide.csv"
    p.write_bytes((LT / "wide_stress_per_rate.csv").read_bytes())
    (tmp_path / "s.csv").write_text("specimen,file,strain_rate_per_s,length_mm,area_mm2,"
                                    "rupture_site\n")
    (tmp_path / "study.toml").write_text('[study]\nsheet = "s.csv"\n[import]\n'
                                         'columns = {stress = "stress_MPa_1pct_per_min"}\n')
    assert main(["inspect", str(p)]) == 2  # refused: three stress columns
    assert "3 columns hold stress" in capsys.readouterr().err
    assert main(["inspect", str(p), "--manifest", str(tmp_path / "study.toml")]) == 0
    out = capsys.readouterr().out
    assert "stress_MPa_1pct_per_min    MPa   stress" in out
    # a command-line mapping overrides the manifest's
    assert main(["inspect", str(p), "--manifest", str(tmp_path / "study.toml"),
                 "--columns", "stress=stress_MPa_10pct_per_min"]) == 0
    assert "stress_MPa_10pct_per_min   MPa   stress" in capsys.readouterr().out


def test_inspect_encoding_and_units_options_change_what_is_read(capsys):
    from ligfit.cli import main

    f = str(LT / "gb18030_chinese_names.csv")
    assert main(["inspect", f, "--encoding", "cp1252"]) == 0
    out = capsys.readouterr().out
    assert 'probably gb18030' in out and '[import] encoding = "gb18030"' in out
    assert main(["inspect", f, "--units", "force=N"]) == 0  # the file says kN: 1000x smaller
    assert "force 0 .. 2.2 N" in capsys.readouterr().out


def test_sheet_rates_as_labs_write_them_are_converted_and_shown(tmp_path):
    from ligfit.io import load_study

    (tmp_path / "c.csv").write_bytes((LT / "geometry_beside_data.csv").read_bytes())
    (tmp_path / "a.csv").write_text("specimen,file,strain_rate_percent_per_min\nA,c.csv,60\n")
    s = load_study(tmp_path / "a.csv").specimens[0]
    assert s.strain_rate_per_s == pytest.approx(60 / 100 / 60)  # 60 %/min = 0.01 /s
    assert s.length_mm == 26.0 and s.area_mm2 == pytest.approx(10.144 * 1.989)  # side cells
    assert "strain_rate_percent_per_min 60" in s.geometry_source
    (tmp_path / "b.csv").write_text("specimen,file,crosshead_mm_per_min\nB,c.csv,15.6\n")
    s = load_study(tmp_path / "b.csv").specimens[0]
    assert s.crosshead_mm_per_s == pytest.approx(15.6 / 60)
    assert s.strain_rate_per_s == pytest.approx(15.6 / 60 / 26.0)  # v / L0
    assert "crosshead_mm_per_min 15.6" in s.geometry_source


def test_tdms_round_trip_reads_channels_by_name_and_unit_string(tmp_path):
    nptdms = pytest.importorskip("nptdms")
    t, x, F = known()
    path = tmp_path / "rig.tdms"
    with nptdms.TdmsWriter(str(path)) as w:
        w.write_segment([
            nptdms.RootObject(properties={"Specimen": "S7", "Gauge length": "26 mm"}),
            nptdms.GroupObject("Settings", properties={}),
            nptdms.ChannelObject("Settings", "Setpoint", np.array([1.0])),
            nptdms.ChannelObject("Data", "Time", t, properties={"unit_string": "s"}),
            nptdms.ChannelObject("Data", "Displacement", x / 1000,
                                 properties={"unit_string": "m"}),
            nptdms.ChannelObject("Data", "Load", F / 1000, properties={"unit_string": "kN"}),
        ])
    raw = read_curve(path)
    assert raw.columns == {"time": "Time", "elongation": "Displacement", "force": "Load"}
    assert raw.units_as_read == {"time": "s", "elongation": "m", "force": "kN"}
    assert raw.geometry_from_metadata() == {"length_mm": 26.0}
    assert_known_curve(raw)
    # channels named by group/channel: the group is chosen by the mapping
    raw = read_curve(path, columns={"force": "Data/Load", "elongation": "Data/Displacement"})
    assert raw.columns["force"] == "Load"
    assert_known_curve(raw)
    with pytest.raises(InputFileError, match="TDMS group 'Other'"):
        read_curve(path, columns={"force": "Other/Load"})


@pytest.mark.parametrize("codec, bom", [("utf-16-le", b""), ("utf-16-be", b""),
                                        ("utf-16-le", b"\xff\xfe")])
def test_utf16_with_or_without_a_byte_order_mark_reads_the_curve(tmp_path, codec, bom):
    src = (LT / "korean_names.csv").read_text(encoding="utf-8")
    p = tmp_path / "u16.csv"
    p.write_bytes(bom + src.encode(codec))
    raw = read_curve(p)
    assert raw.details["encoding"].startswith("utf-16")
    assert_known_curve(raw)


def test_a_long_cp1252_file_is_decoded_whole_after_choosing_on_its_head(tmp_path):
    # the choice is made on the first 256 kB; a byte of another encoding beyond it still reads
    body = "".join(f"{i * 0.5:.3f};{i * 0.05:.5f};{i * 1.0:.3f}\n" for i in range(30000))
    text = "Prüfer;Müller\nZeit;Weg;Kraft\ns;mm;N\n" + body + "Bemerkung;Länge ok\n"
    p = tmp_path / "long.txt"
    p.write_bytes(text.encode("cp1252"))
    raw = read_curve(p)
    assert raw.details["encoding"].startswith("cp1252")
    assert raw.metadata["Prüfer"] == "Müller" and raw.details["rows"] == 30000


def test_a_sheet_reads_one_curve_per_column_of_a_wide_table(tmp_path):
    from ligfit.io import load_study

    (tmp_path / "wide.csv").write_bytes((LT / "wide_stress_per_rate.csv").read_bytes())
    (tmp_path / "study.toml").write_text('[study]\nsheet = "s.csv"\n[import]\nwide = "stress"\n')
    cols = ["stress_MPa_0.1pct_per_min", "stress_MPa_1pct_per_min", "stress_MPa_10pct_per_min"]
    (tmp_path / "s.csv").write_text(
        "specimen,file,strain_rate_per_s,length_mm,area_mm2\n" + "".join(
            f"R{k},wide.csv#{c},{[1.67e-5, 1.67e-4, 1.67e-3][k]},26,20\n"
            for k, c in enumerate(cols)))
    st = load_study(tmp_path / "study.toml")
    _, x, F = known()
    assert [s.id for s in st.specimens] == ["R0", "R1", "R2"]
    for k, s in enumerate(st.specimens):
        np.testing.assert_allclose(s.curve.force_N, F * (k + 1), rtol=1e-5, atol=1e-4)
        np.testing.assert_allclose(s.curve.elongation_mm, x, rtol=1e-5, atol=1e-5)
    assert not any("read the same curve file" in n for n in st.notes)


@pytest.mark.parametrize("text, expected, decimal", [
    ('a;b\n1,5;2.000.000\n3,5;4\n', [[1.5, 2e6], [3.5, 4]], ","),  # '.' repeated: thousands
    ('a;b\n1,500,000;2\n3;4\n', [[1.5e6, 2], [3, 4]], "."),         # ',' repeated: thousands
    ('a,b\n"1,004.5","2"\n"3","4"\n', [[1004.5, 2], [3, 4]], "."),  # both marks: the last
    ('a;b\n"1.004,5";2\n3;4\n', [[1004.5, 2], [3, 4]], ","),
])
def test_decimal_and_thousands_marks_are_told_apart(text, expected, decimal):
    t = find_table(text, "x")
    assert t.decimal == decimal
    np.testing.assert_array_equal(t.data, expected)


def test_a_decimal_comma_in_a_comma_file_is_said_and_can_be_overridden(tmp_path):
    t = find_table('a,b\n"1,5","2,25"\n"3,5","4"\n', "x")
    np.testing.assert_array_equal(t.data, [[1.5, 2.25], [3.5, 4]])
    assert any("decimal comma" in n and '[import] decimal = "."' in n for n in t.notes)
    with pytest.raises(InputFileError, match="'1,5' is not a number"):
        find_table('a,b\n"1,5","2,25"\n"3,5","4"\n', "x", decimal=".")


@pytest.mark.parametrize("text, codec, expected", [
    ("Prüfzeit;Länge;Kraft", "cp1252", "cp1252"),
    ("Temp ± 0.5 K;23 °C", "cp1252", "cp1252"),  # lone symbols are not half-width katakana
    ("時間,試験力,ストローク", "shift_jis", "shift_jis"),
    ("ｽﾄﾛｰｸ,時間", "shift_jis", "shift_jis"),
    ("时间(s),位移(mm),力(N)", "gb18030", "gb18030"),
    ("时间,变形,负荷", "gbk", "gb18030"),
    ("시간,변위,하중", "cp949", "cp949"),
])
def test_legacy_encodings_are_told_apart_by_their_names(text, codec, expected):
    decoded, how = decode_detected((text + "\n1,2,3\n").encode(codec), "x.csv")
    assert decoded.startswith(text) and how.startswith(expected)


def test_a_unit_row_assigns_no_role_when_two_columns_share_a_unit(tmp_path):
    # two unknown length channels: which one is the elongation is not guessed
    p = tmp_path / "two.csv"
    t, x, F = known()
    p.write_text("A,B,C,D\n(s),(mm),(mm),(N)\n" + "".join(
        f"{a},{b},{b * 2},{c}\n" for a, b, c in zip(t, x, F, strict=True)))
    with pytest.raises(InputFileError, match="no elongation column was recognised"):
        read_curve(p)
    raw = read_curve(p, columns={"elongation": "C"})
    np.testing.assert_allclose(raw.channels["elongation"], 2 * x)
    assert raw.columns["force"] == "D" and raw.columns["time"] == "A"
