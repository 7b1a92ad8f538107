"""Issue-11 layouts (fixtures written from the issue's description, see fixtures/README.md):
each reads the right channels, units and metadata, and `inspect` says so."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest

import ligfit
from ligfit.core.errors import LigfitError
from ligfit.io import curve_from_raw, inspect, read_curve

from .conftest import FIXTURES, VENDOR, fixture_curve, run_cli

LAYOUTS = {
    # file: reader, {channel: column}, {channel: unit as read}
    "bluehill_specimen_properties.csv": (
        "bluehill", {"time": "Time", "force": "Load", "elongation": "Extension"},
        {"time": "(s)", "force": "(N)", "elongation": "(mm)"}),
    "shimadzu_halfwidth_katakana_sjis.csv": (
        "shimadzu", {"time": "時間", "force": "試験力", "elongation": "ｽﾄﾛｰｸ"},
        {"time": "sec", "force": "N", "elongation": "mm"}),
    "mts_793_mpt_german.txt": (
        "mts", {"time": "Laufzeit", "force": "Ch 1 Kraft", "elongation": "Ch 1 Weg"},
        {"time": "s", "force": "kN", "elongation": "mm"}),
    "instron_8800_hbm.txt": (
        "instron-hbm", {"time": "Zeit [s]", "force": "Kraft [kN]", "elongation": "Maschine [mm]"},
        {"time": "s", "force": "kN", "elongation": "mm"}),
}


@pytest.mark.parametrize("name", list(LAYOUTS))
def test_layout_reads_the_right_channels_and_units_to_the_known_curve(name):
    reader, cols, units = LAYOUTS[name]
    raw = read_curve(FIXTURES / name)
    assert raw.reader == reader
    assert {k: raw.columns[k] for k in cols} == cols
    assert {k: raw.units_as_read[k] for k in units} == units
    t, x, F = fixture_curve()
    c = curve_from_raw(raw)
    np.testing.assert_allclose(c.time_s, t, atol=1e-9)
    np.testing.assert_allclose(c.elongation_mm, x, atol=1e-6)
    np.testing.assert_allclose(c.force_N, F, rtol=1e-6, atol=1e-4)  # kN read as kN


def test_bluehill_specimen_properties_metadata_and_qualifier_in_name():
    raw = read_curve(FIXTURES / "bluehill_specimen_properties.csv")
    # the strain column keeps its qualifier '(Extension)'; its unit comes from the unit row
    assert raw.columns["strain"] == "Tensile strain (Extension)"
    assert raw.units_as_read["strain"] == "(mm/mm)"
    np.testing.assert_allclose(raw.channels["strain"], fixture_curve()[1] / 18.5, atol=1e-6)
    mv = raw.metadata_values()
    assert mv["length_mm"] == 18.5 and mv["diameter_mm"] == 0.354
    assert mv["crosshead_mm_per_s"] == pytest.approx(5.0 / 60)  # 5 mm/min
    assert raw.geometry_from_metadata()["area_mm2"] == pytest.approx(math.pi * 0.354**2 / 4)
    forced = read_curve(FIXTURES / "bluehill_specimen_properties.csv", "bluehill")
    assert forced.columns == raw.columns


def test_mts_german_setpoint_never_chosen_and_declared_decimal_honoured():
    raw = read_curve(FIXTURES / "mts_793_mpt_german.txt")
    assert raw.details["declared"]["decimal"] == ","
    assert raw.details["decimal"] == ","
    assert raw.columns["force"] == "Ch 1 Kraft"  # not 'Ch 1 Kraft Sollwert'
    why = {c.name: c for c in raw.details["channels"]}
    assert why["Ch 1 Kraft Sollwert"].role == "ignored"
    assert "set-point" in why["Ch 1 Kraft Sollwert"].why
    assert why["Datum"].unit == "d"  # the unit row is units, not names
    g = raw.geometry_from_metadata()
    assert g == {"length_mm": 25.0, "area_mm2": pytest.approx(math.pi * 8.0**2 / 4)}


@pytest.mark.parametrize("name", ["Kraft Sollwert", "Force setpoint", "Force Command",
                                  "Load demand", "目標荷重", "Target force"])
def test_command_channels_lose_to_measured_ones_whatever_their_position(tmp_path, name):
    p = tmp_path / "c.csv"
    t, x, F = fixture_curve()
    df = pd.DataFrame({"Time (s)": t, f"{name} (N)": 2 * F + 7, "Load (N)": F,
                       "Extension (mm)": x})
    df.to_csv(p, index=False)
    raw = read_curve(p)
    assert raw.columns["force"] == "Load (N)"
    np.testing.assert_allclose(raw.channels["force"], F)


def test_only_a_setpoint_channel_is_used_and_said_so(tmp_path):
    p = tmp_path / "c.csv"
    t, x, F = fixture_curve()
    pd.DataFrame({"Time (s)": t, "Force setpoint (N)": F, "Extension (mm)": x}).to_csv(
        p, index=False)
    raw = read_curve(p)
    info = {c.name: c for c in raw.details["channels"]}
    assert info["Force setpoint (N)"].role == "force"
    assert "no measured one" in info["Force setpoint (N)"].why
    assert any("set-point/command channel" in n for n in raw.notes)  # reaches the warnings


def test_hbm_machine_displacement_unless_manifest_names_the_clip_gauge(tmp_path):
    raw = read_curve(FIXTURES / "instron_8800_hbm.txt")
    assert raw.metadata == {"Maschine": "Instron 8800", "Messverstärker": "HBM", "Probe": "T7"}
    assert raw.metadata_values()["specimen_label"] == "T7"
    clip = read_curve(FIXTURES / "instron_8800_hbm.txt", columns={"elongation": "Clip-Gauge"})
    np.testing.assert_allclose(clip.channels["elongation"], 0.8 * fixture_curve()[1], atol=1e-6)


def test_per_channel_sign_for_a_load_cell_wired_in_compression(tmp_path):
    t, x, F = fixture_curve()
    p = tmp_path / "c.csv"
    pd.DataFrame({"time_s": t, "elongation_mm": x, "force_N": -F}).to_csv(p, index=False)
    raw = read_curve(p)
    auto = curve_from_raw(raw)  # auto decides per channel: only force flips
    np.testing.assert_allclose(auto.force_N, F)
    np.testing.assert_allclose(auto.elongation_mm, x)
    assert any("force sign flipped" in n for n in auto.notes)
    forced = curve_from_raw(raw, sign={"force": "flip"})
    np.testing.assert_allclose(forced.force_N, F)
    np.testing.assert_allclose(forced.elongation_mm, x)
    both = curve_from_raw(raw, sign="flip")  # the old all-or-nothing setting flips both
    np.testing.assert_allclose(both.elongation_mm, -x)
    with pytest.raises(LigfitError, match="sign of force"):
        curve_from_raw(raw, sign={"force": "flap"})
    with pytest.raises(LigfitError, match="channels force and elongation"):
        curve_from_raw(raw, sign={"time": "flip"})


def test_manifest_sign_table_per_channel(tmp_path):
    t, x, F = fixture_curve()
    pd.DataFrame({"time_s": t, "elongation_mm": -x, "force_N": -F}).to_csv(
        tmp_path / "c.csv", index=False)
    (tmp_path / "s.csv").write_text("specimen,file,strain_rate_per_s,length_mm,area_mm2\n"
                                    "A,c.csv,0.003,30,50\n")
    (tmp_path / "m.toml").write_text('[study]\nsheet = "s.csv"\n'
                                     '[import]\nsign = {force = "flip", elongation = "none"}\n')
    c = ligfit.load_study(tmp_path / "m.toml").specimens[0].curve
    np.testing.assert_allclose(c.force_N, F)
    np.testing.assert_allclose(c.elongation_mm, -x)


def test_export_saved_as_xlsx_reads_like_its_csv(tmp_path):
    import openpyxl

    t, x, F = fixture_curve()
    wb = openpyxl.Workbook()
    ws = wb.active
    ws.append(["Specimen label", "X1"])
    ws.append([])
    ws.append(["Time (s)", "Extension (mm)", "Load (kN)"])
    for row in zip(t, x, F / 1000, strict=True):
        ws.append([float(v) for v in row])
    wb.save(tmp_path / "e.xlsx")
    raw = read_curve(tmp_path / "e.xlsx")
    assert raw.metadata["Specimen label"] == "X1"
    np.testing.assert_allclose(raw.channels["force"], F, rtol=1e-12, atol=1e-9)
    np.testing.assert_allclose(raw.channels["elongation"], x)


def test_inspect_reports_reader_encoding_separators_channels_and_conversions():
    res = inspect(FIXTURES / "mts_793_mpt_german.txt")
    txt = res.text()
    assert "reader      mts" in txt and "marker 'MTS793'" in txt
    assert "encoding    utf-8" in txt
    assert "fields TAB, decimal ','" in txt and "declared in the first line" in txt
    assert "Durchmesser = 8,0 mm" in txt
    assert "area 50.2655 mm² = π d²/4 from diameter 8 mm" in txt  # π·8²/4 = 50.2655
    assert "force: kN x 1000 -> N" in txt
    assert "60 rows from line 9" in txt
    assert "protocol    failure" in txt  # issue 28: a ramp to failure is named failure
    line = next(ln for ln in txt.splitlines() if "Ch 1 Kraft Sollwert" in ln)
    assert "ignored" in line and "set-point" in line
    sj = inspect(FIXTURES / "shimadzu_halfwidth_katakana_sjis.csv").text()
    assert "shift_jis" in sj and "name matches 'ストローク'" in sj


def test_inspect_cli_writes_the_canonical_csv_with_the_asked_sign(tmp_path):
    out = tmp_path / "c.csv"
    code, stdout, err = run_cli("inspect", str(FIXTURES / "generic_negative.csv"), "--out",
                                str(out))
    assert code == 0, err
    assert "sign = auto would flip: force, elongation" in stdout
    d = pd.read_csv(out)
    assert list(d.columns) == ["time_s", "elongation_mm", "force_N"]
    t, x, F = fixture_curve()
    np.testing.assert_allclose(d["force_N"], -F, atol=1e-4)  # as read: negative
    code, _, err = run_cli("inspect", str(FIXTURES / "generic_negative.csv"), "--sign", "auto",
                           "--out", str(out))
    np.testing.assert_allclose(pd.read_csv(out)["force_N"], F, atol=1e-4)
    # the canonical file reads back to the same curve
    c = curve_from_raw(read_curve(out))
    np.testing.assert_allclose(c.elongation_mm, x, atol=1e-6)
    code, _, err = run_cli("inspect", str(tmp_path / "none.csv"))
    assert code == 2 and "does not exist" in err


def test_inspect_vendor_cyclic_sample_says_cyclic_and_flip():
    f = VENDOR / "bluer_bluehill2_cyclic_CC0" / "vero_clear.is_ccyclic_RawData" / \
        "Specimen_RawData_6.csv"
    res = inspect(f)
    assert res.protocol.kind == "cyclic"
    assert res.auto_sign == ("force", "elongation")
    assert res.curve is not None and res.curve.force_N.min() == pytest.approx(-53, abs=0.5)


def test_an_extensometer_alone_is_used_and_said_so(tmp_path):
    t, x, F = fixture_curve()
    p = tmp_path / "c.txt"
    p.write_text("Zeit [s]\tKraft [N]\tClip-Gauge [mm]\n" + "".join(
        f"{a}\t{b}\t{c}\n" for a, b, c in zip(t, F, x, strict=True)))
    raw = read_curve(p)
    assert raw.columns["elongation"] == "Clip-Gauge [mm]"
    info = {c.name: c for c in raw.details["channels"]}
    assert "no machine displacement channel" in info["Clip-Gauge [mm]"].why


def test_a_rate_without_unit_is_not_guessed(tmp_path):
    t, x, F = fixture_curve()
    p = tmp_path / "c.csv"
    p.write_text("Rate,0.5\nSpeed,30 mm/min\n\ntime_s,elongation_mm,force_N,\n" + "".join(
        f"{a},{b},{c},\n" for a, b, c in zip(t, x, F, strict=True)))
    mv = read_curve(p).metadata_values()
    assert mv["crosshead_mm_per_s"] == pytest.approx(0.5)  # 30 mm/min; bare 'Rate' skipped
    assert mv["crosshead_mm_per_s_key"] == "Speed"
