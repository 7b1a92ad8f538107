"""Specimen sheets as labs write them (';' + decimal commas, .xlsx) and geometry from exports."""

from __future__ import annotations

import math
import shutil

import pandas as pd
import pytest

import ligfit
from ligfit.core.errors import InputFileError, LigfitError

from .conftest import FIXTURES, fixture_curve


def _curves(tmp_path):
    t, x, F = fixture_curve()
    pd.DataFrame({"time_s": t, "elongation_mm": x, "force_N": F}).to_csv(tmp_path / "a.csv",
                                                                         index=False)


def test_semicolon_sheet_with_decimal_commas_reads_like_the_comma_sheet(tmp_path):
    _curves(tmp_path)
    (tmp_path / "de.csv").write_text("specimen;file;strain_rate_per_s;length_mm;area_mm2;Alter\n"
                                     "A1;a.csv;0,003;30,5;50,25;64,5\n", encoding="utf-8")
    (tmp_path / "en.csv").write_text("specimen,file,strain_rate_per_s,length_mm,area_mm2\n"
                                     "A1,a.csv,0.003,30.5,50.25\n")
    de = ligfit.load_study(tmp_path / "de.csv").specimens[0]
    en = ligfit.load_study(tmp_path / "en.csv").specimens[0]
    assert (de.length_mm, de.area_mm2, de.strain_rate_per_s) == (30.5, 50.25, 0.003)
    assert (de.length_mm, de.area_mm2) == (en.length_mm, en.area_mm2)
    assert de.metadata["Alter"] == "64,5"  # other columns kept as written


def test_xlsx_sheet_first_sheet_or_named_one(tmp_path):
    import openpyxl

    _curves(tmp_path)
    wb = openpyxl.Workbook()
    ws = wb.active
    ws.title = "notes"
    ws.append(["this sheet is not the specimens"])
    ws2 = wb.create_sheet("specimens")
    ws2.append(["specimen", "file", "strain_rate_per_s", "length_mm", "area_mm2"])
    ws2.append(["A1", "a.csv", 0.003, 30, 50.5])
    wb.save(tmp_path / "s.xlsx")
    (tmp_path / "m.toml").write_text('[study]\nsheet = "s.xlsx"\nsheet_name = "specimens"\n')
    sp = ligfit.load_study(tmp_path / "m.toml").specimens[0]
    assert (sp.id, sp.length_mm, sp.area_mm2, sp.strain_rate_per_s) == ("A1", 30, 50.5, 0.003)
    with pytest.raises(LigfitError, match=r"specimen, file.*missing \(found columns: this "):
        ligfit.load_study(tmp_path / "s.xlsx")  # first sheet: not a specimen sheet
    (tmp_path / "bad.toml").write_text('[study]\nsheet = "s.xlsx"\nsheet_name = "nope"\n')
    with pytest.raises(LigfitError, match="no worksheet 'nope' .*notes, specimens"):
        ligfit.load_study(tmp_path / "bad.toml")


def test_missing_required_column_error_names_the_found_columns(tmp_path):
    (tmp_path / "s.csv").write_text("Probe,Datei,Länge\nA,a.csv,3\n")
    with pytest.raises(LigfitError, match=r"specimen, file missing \(found columns: Probe, "
                                          r"Datei, Länge\)"):
        ligfit.load_study(tmp_path / "s.csv")


def test_geometry_and_rate_from_the_export_metadata_with_their_source(tmp_path):
    shutil.copy(FIXTURES / "bluehill_specimen_properties.csv", tmp_path / "b.csv")
    shutil.copy(FIXTURES / "mts_793_mpt_german.txt", tmp_path / "m.txt")
    (tmp_path / "s.csv").write_text(
        "specimen,file,strain_rate_per_s,length_mm,area_mm2\n"
        "B,b.csv,,,\n"          # everything from the export
        "M,m.txt,0.004,25.1,\n"  # length and rate from the sheet, area from the diameter
        "X,m.txt,0.004,30,60\n")  # both: length and area disagree by > 1 %
    st = ligfit.load_study(tmp_path / "s.csv")
    b, m, x = st.specimens
    assert b.length_mm == 18.5
    assert b.area_mm2 == pytest.approx(math.pi * 0.354**2 / 4)
    assert b.crosshead_mm_per_s == pytest.approx(5 / 60)  # 5 mm/min
    assert b.strain_rate_per_s == pytest.approx(5 / 60 / 18.5)  # v / L0
    assert b.geometry_source == ("length_mm: export 'Length'; area_mm2: export 'Diameter' "
                                 "(pi d^2/4); strain_rate_per_s: export 'Rate 1' / L0")
    assert m.area_mm2 == pytest.approx(math.pi * 16)  # Durchmesser 8,0 mm
    assert m.geometry_source.startswith("length_mm: sheet; area_mm2: export 'Durchmesser'")
    assert not any("disagree" in n for n in m.curve.notes)  # 25.1 vs 25.0: within 1 %
    notes = "; ".join(x.curve.notes)
    assert "length_mm 30 in the sheet and 25 from the export ('Länge') disagree by 16.7%" in notes
    assert "area_mm2 60 in the sheet and 50.27" in notes
    df = ligfit.properties_table(st)
    assert list(df["geometry_source"])[0] == b.geometry_source
    assert "disagree" in df["warnings"][2]


def test_empty_geometry_without_export_metadata_names_row_and_fix(tmp_path):
    _curves(tmp_path)
    (tmp_path / "s.csv").write_text("specimen,file,strain_rate_per_s,length_mm,area_mm2\n"
                                    "A,a.csv,0.003,30,\n")
    with pytest.raises(LigfitError, match=r"row 2: area_mm2 is missing and the export states "
                                          r"no area.*; fill in area_mm2"):
        ligfit.load_study(tmp_path / "s.csv")


def test_area_from_width_times_thickness_when_no_area_or_diameter(tmp_path):
    t, x, F = fixture_curve()
    (tmp_path / "w.csv").write_text(
        "Specimen Width (mm),6\nSpecimen Thickness (mm),3\nGauge length,25 mm\n"
        "Test speed,6 mm/min\n\ntime_s,elongation_mm,force_N,\n" + "".join(
            f"{a},{b},{c},\n" for a, b, c in zip(t, x, F, strict=True)))
    (tmp_path / "s.csv").write_text("specimen,file,strain_rate_per_s,length_mm,area_mm2\n"
                                    "W,w.csv,,,\n")
    sp = ligfit.load_study(tmp_path / "s.csv").specimens[0]
    assert sp.area_mm2 == 18.0 and sp.length_mm == 25.0  # 6 mm x 3 mm
    assert sp.strain_rate_per_s == pytest.approx(0.1 / 25)  # 6 mm/min = 0.1 mm/s, / L0
    assert "area_mm2: export 'Specimen Width (mm)' x 'Specimen Thickness (mm)'" in \
        sp.geometry_source


def _grouped_sheet(tmp_path, last_group: str, last_exclude: str = "") -> None:
    """Four specimens in groups a and b and a fifth, X, with the given group cell."""
    _curves(tmp_path)
    rows = [("A1", "a"), ("A2", "a"), ("B1", "b"), ("B2", "b")]
    (tmp_path / "s.csv").write_text(
        "specimen,file,strain_rate_per_s,length_mm,area_mm2,group,exclude\n"
        + "".join(f"{sid},a.csv,0.003,30,50,{g},\n" for sid, g in rows)
        + f"X,a.csv,0.003,30,50,{last_group},{last_exclude}\n")


@pytest.mark.parametrize("cell", ["", "  ", "NaN"])
def test_blank_group_cell_is_refused_naming_sheet_row_and_specimen(tmp_path, cell):
    # X is the fifth specimen: line 6 of the file, after the header
    _grouped_sheet(tmp_path, cell)
    with pytest.raises(InputFileError) as err:
        ligfit.load_study(tmp_path / "s.csv")
    msg = str(err.value)
    assert isinstance(err.value, ValueError)
    assert msg.startswith(f"{tmp_path / 's.csv'}, row 6, column group: specimen 'X' has an "
                          "empty group cell")
    assert "give the specimen's group" in msg and "drop the group column to group by " \
        "strain rate" in msg


def test_blank_cell_of_the_manifests_group_by_column_is_refused(tmp_path):
    _curves(tmp_path)
    (tmp_path / "s.csv").write_text("specimen,file,strain_rate_per_s,length_mm,area_mm2,donor\n"
                                    "A1,a.csv,0.003,30,50,d1\nA2,a.csv,0.003,30,50,\n")
    (tmp_path / "m.toml").write_text('[study]\nsheet = "s.csv"\ngroup_by = "donor"\n')
    with pytest.raises(InputFileError, match=r"s\.csv, row 3, column donor: specimen 'A2' has "
                                             r"an empty donor cell.*set \[study\] group_by"):
        ligfit.load_study(tmp_path / "m.toml")


def test_excluded_specimen_may_leave_its_group_blank_but_cannot_be_re_included(tmp_path):
    # accepted: an excluded specimen is read and shown but is in no statistic, so its
    # missing group makes no nameless group; re-including it would, and is refused
    _grouped_sheet(tmp_path, "", "slipped in grip")
    st = ligfit.load_study(tmp_path / "s.csv")
    x = st.specimens[-1]
    assert (x.id, x.group, x.exclude_reason) == ("X", "", "slipped in grip")
    assert st.included().groups == ["a", "b"]
    with pytest.raises(LigfitError, match="specimen 'X' is included but has no group in the "
                                          "sheet .*; give its group in the sheet, or keep it "
                                          "excluded"):
        st.with_exclusions({"X": ""})
    (tmp_path / "ov.csv").write_text("specimen,exclude\nA1,\nX,no\n")
    with pytest.raises(InputFileError, match=r"ov\.csv, row 3: specimen 'X' is included"):
        st.with_overrides(tmp_path / "ov.csv")
    df = ligfit.properties_table(st)
    assert list(df["group"]) == ["a", "a", "b", "b", ""]  # as the sheet says


def test_tab_separated_sheet_and_trailing_blank_rows_read_like_the_comma_sheet(tmp_path):
    # Excel's "Text (Tab delimited)" and the ",,,,," rows it leaves after the last specimen
    _curves(tmp_path)
    (tmp_path / "tab.csv").write_text("specimen\tfile\tstrain_rate_per_s\tlength_mm\tarea_mm2\n"
                                      "A1\ta.csv\t0.003\t30.5\t50.25\n"
                                      "A2\ta2.csv\t0.03\t31\t48\n")
    shutil.copy(tmp_path / "a.csv", tmp_path / "a2.csv")
    (tmp_path / "trail.csv").write_text("specimen,file,strain_rate_per_s,length_mm,area_mm2\n"
                                        "A1,a.csv,0.003,30.5,50.25\n,,,,\n , ,,,\n")
    tab = ligfit.load_study(tmp_path / "tab.csv")
    assert [(s.id, s.length_mm, s.area_mm2) for s in tab.specimens] == [
        ("A1", 30.5, 50.25), ("A2", 31.0, 48.0)]
    assert [s.id for s in ligfit.load_study(tmp_path / "trail.csv").specimens] == ["A1"]
    # a blank row between specimens keeps the row numbers of the sheet in messages
    (tmp_path / "gap.csv").write_text("specimen,file,strain_rate_per_s,length_mm,area_mm2\n"
                                      "A1,a.csv,0.003,30.5,50.25\n,,,,\nA2,a.csv,-0.03,30,50\n")
    with pytest.raises(InputFileError, match=r"row 4, column strain_rate_per_s.*"
                                             r"units: 1/s"):
        ligfit.load_study(tmp_path / "gap.csv")


def test_two_rows_reading_one_curve_file_are_named(tmp_path):
    _curves(tmp_path)
    shutil.copy(tmp_path / "a.csv", tmp_path / "b.csv")
    (tmp_path / "s.csv").write_text("specimen,file,strain_rate_per_s,length_mm,area_mm2\n"
                                    "A1,a.csv,0.003,30,50\nA2,b.csv,0.003,30,50\n"
                                    "A3,./a.csv,0.003,30,50\n")
    notes = ligfit.load_study(tmp_path / "s.csv").notes
    same = [n for n in notes if "read the same curve file" in n]
    assert same == ["specimens A1, A3 read the same curve file (a.csv): each row counts as a "
                    "specimen in the statistics; a copy-paste slip in the sheet's file column?"]
