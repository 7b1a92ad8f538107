"""Issue 44: files that are structurally valid but semantically broken give exit 2 (one line
naming the file, the cell or row, and the fix) or a warning — never an internal error.

Every reader is fed such files: ``.xlsx`` curve workbooks and specimen sheets with one cell
of every type (number, shared string, inline string, boolean, error, date, a date-styled
number, formula text) holding garbage; manifests with values nested deep or wide in every
table and NaN / inf in every key; NaN and inf in every column of a curve CSV, a specimen
sheet (CSV and ``.xlsx``), an overrides file and a loading history, and in every number of a
FIT.json.  The command runs in this process (:func:`tests.conftest.run_cli`).

The curves are SYNTHETIC (a toe-linear curve written here); the FIT.json is the fixture
``tests/fixtures/fit-json/fit-0.1-tiny.json`` (a fit of SYNTHETIC data).
"""

from __future__ import annotations

import copy
import io
import json
import math
import re
import zipfile
from collections.abc import Iterator
from pathlib import Path

import openpyxl
import pytest

from ligfit.core.toml import MAX_NESTING
from ligfit.io.manifest import _MANIFEST_KEYS

from .conftest import FIXTURES, run_cli

#: a SYNTHETIC failure curve: 0.1 s steps, 0.05 mm steps, toe then linear, a drop at the end
ROWS = [(round(i * 0.1, 1), round(i * 0.05, 3),
         (0.0 if i < 5 else (i - 5) ** 2 * 3.0) if i < 60 else 10.0) for i in range(70)]
GOOD = "time_s,elongation_mm,force_N\n" + "".join(f"{t},{x},{f}\n" for t, x, f in ROWS)
HEADER = ("specimen", "file", "strain_rate_per_s", "length_mm", "area_mm2", "rupture_site")
#: the curve runs at 0.5 mm/s: 0.02 1/s of a 25 mm specimen
SHEET_ROW = ("S1", "c.csv", 0.02, 25, 50, "FI")
TINY_FIT = FIXTURES / "fit-json" / "fit-0.1-tiny.json"


def never_internal(code: int, err: str) -> None:
    """Exit 0 or 2, never 1 (an internal error) and never a traceback."""
    assert code in (0, 2), err
    assert "internal error" not in err and "Traceback" not in err, err


def refused(code: int, err: str, *names: str, fix: bool = True) -> str:
    """Exit 2 with one line on stderr that names ``names`` and says a fix (after ';'; a
    setting's message says what must hold instead: ``fix=False``)."""
    never_internal(code, err)
    lines = [ln for ln in err.strip().splitlines() if ln.strip()]
    assert code == 2 and len(lines) == 1, err
    for name in names:
        assert name in lines[0], (name, lines[0])
    assert ";" in lines[0] or not fix, lines[0]
    return lines[0]


def warned_or_refused(code: int, err: str) -> None:
    """Exit 2, or exit 0 with a warning or note on stderr saying what was done."""
    never_internal(code, err)
    assert code == 2 or re.search(r"warning|note|dropped|ignored", err), err


# ------------------------------------------------------------------ the four cases of #44

def sheet_for(tmp: Path, curve_file: str) -> Path:
    sheet = tmp / "sheet.csv"
    sheet.write_text(",".join(HEADER) + f"\nS1,{curve_file},0.02,25,50,FI\n")
    return sheet


def test_deep_toml_array_in_report_is_refused_naming_the_line(tmp_path: Path) -> None:
    (tmp_path / "c.csv").write_text(GOOD)
    sheet_for(tmp_path, "c.csv")
    m = tmp_path / "study.toml"
    m.write_text('[study]\nsheet = "sheet.csv"\n[report]\nfigures = ' + "[" * 600 + "]" * 600
                 + "\n")
    code, _, err = run_cli("properties", str(m), "--out", str(tmp_path / "p.csv"))
    refused(code, err, "study.toml", "line 4", f"more than {MAX_NESTING} levels")
    assert not (tmp_path / "p.csv").exists()


def _workbook(rows: list[tuple[object, ...]], date_style: bool = False) -> bytes:
    """An .xlsx (bytes) of ``rows`` from A1; with ``date_style`` an empty cell far below the
    data carries a date format, so that style 1 is a date style."""
    wb = openpyxl.Workbook()
    ws = wb.active
    for r in rows:
        ws.append(list(r))
    if date_style:
        ws.cell(row=len(rows) + 20, column=1).number_format = "yyyy-mm-dd"
    buf = io.BytesIO()
    wb.save(buf)
    return buf.getvalue()


def with_cell(xlsx: bytes, ref: str, cell_xml: str) -> bytes:
    """The workbook with the ``<c>`` element of cell ``ref`` replaced by ``cell_xml``."""
    out = io.BytesIO()
    with zipfile.ZipFile(io.BytesIO(xlsx)) as zi, zipfile.ZipFile(out, "w") as zo:
        for item in zi.infolist():
            data = zi.read(item.filename)
            if item.filename == "xl/worksheets/sheet1.xml":
                text, n = re.subn(rf'<c r="{ref}"[^>]*?(?:/>|>.*?</c>)', cell_xml,
                                  data.decode("utf-8"), count=1)
                assert n == 1, ref
                data = text.encode("utf-8")
            zo.writestr(item, data)
    return out.getvalue()


@pytest.fixture(scope="module")
def curve_xlsx() -> bytes:
    return _workbook([("time_s", "elongation_mm", "force_N"), *ROWS], date_style=True)


@pytest.fixture(scope="module")
def sheet_xlsx() -> bytes:
    return _workbook([HEADER, SHEET_ROW], date_style=True)


def test_xlsx_curve_number_cell_abc_names_the_cell(tmp_path: Path, curve_xlsx: bytes) -> None:
    (tmp_path / "c.xlsx").write_bytes(with_cell(curve_xlsx, "B31", '<c r="B31"><v>abc</v></c>'))
    sheet = sheet_for(tmp_path, "c.xlsx")
    code, _, err = run_cli("properties", str(sheet), "--out", str(tmp_path / "p.csv"))
    line = refused(code, err, "c.xlsx", "worksheet 'Sheet', cell B31", "'abc'")
    assert "not a number" in line
    assert not (tmp_path / "p.csv").exists()


def test_xlsx_sheet_area_cell_abc_names_the_cell(tmp_path: Path, sheet_xlsx: bytes) -> None:
    (tmp_path / "c.csv").write_text(GOOD)
    (tmp_path / "s.xlsx").write_bytes(with_cell(sheet_xlsx, "E2", '<c r="E2"><v>abc</v></c>'))
    code, _, err = run_cli("properties", str(tmp_path / "s.xlsx"), "--out",
                           str(tmp_path / "p.csv"))
    refused(code, err, "s.xlsx", "cell E2", "'abc'", "not a number")


def history(rows: list[tuple[str, str]]) -> str:
    return "time_s,elongation_mm\n" + "".join(f"{t},{x}\n" for t, x in rows)


HISTORY = [(f"{0.5 * i:g}", f"{0.15 * i:g}") for i in range(20)]


def test_history_with_one_nan_elongation_is_refused_naming_the_row(tmp_path: Path) -> None:
    rows = list(HISTORY)
    rows[4] = (rows[4][0], "nan")  # data row 5, at 2 s
    h = tmp_path / "h.csv"
    h.write_text(history(rows))
    out = tmp_path / "pred.csv"
    code, _, err = run_cli("predict", str(TINY_FIT), "--history", str(h), "--out", str(out),
                           "--quiet")
    refused(code, err, "h.csv", "data row 5 (time 2 s)", "elongation", "missing")
    assert not out.exists()


def test_a_valid_history_predicts_a_force_in_every_row(tmp_path: Path) -> None:
    """The refusal above is of the NaN, not of histories: the same history without it gives
    a force on every row, zero before the specimen is stretched and rising after."""
    h = tmp_path / "h.csv"
    h.write_text(history(HISTORY))
    code, out, err = run_cli("predict", str(TINY_FIT), "--history", str(h), "--quiet")
    never_internal(code, err)
    lines = out.strip().splitlines()
    col = lines[0].split(",").index("force_N")
    force = [float(ln.split(",")[col]) for ln in lines[1:]]
    assert len(force) == len(HISTORY) and all(math.isfinite(f) for f in force)
    assert force[0] == 0.0 and force[-1] > force[len(force) // 2] > 0


# -------------------------------------------------------------- xlsx cells of every type

#: (label, cell xml with {r} for the reference, whether openpyxl cannot convert it: then the
#: message names the cell)
CELLS = [
    ("number abc", '<c r="{r}" t="n"><v>abc</v></c>', True),
    ("number nan", '<c r="{r}"><v>nan</v></c>', True),
    ("number inf", '<c r="{r}"><v>inf</v></c>', True),
    ("number 1e999", '<c r="{r}"><v>1e999</v></c>', False),
    ("number -1e999", '<c r="{r}"><v>-1e999</v></c>', False),
    ("number hex", '<c r="{r}"><v>0x1F</v></c>', True),
    ("number decimal comma", '<c r="{r}"><v>1,5</v></c>', True),
    ("number empty", '<c r="{r}"><v></v></c>', False),
    ("shared string abc", '<c r="{r}" t="s"><v>abc</v></c>', True),
    ("shared string past the end", '<c r="{r}" t="s"><v>999999</v></c>', True),
    ("shared string 1.5", '<c r="{r}" t="s"><v>1.5</v></c>', True),
    ("inline string abc", '<c r="{r}" t="inlineStr"><is><t>abc</t></is></c>', False),
    ("inline string nan", '<c r="{r}" t="inlineStr"><is><t>nan</t></is></c>', False),
    ("inline string inf", '<c r="{r}" t="inlineStr"><is><t>inf</t></is></c>', False),
    ("inline string empty", '<c r="{r}" t="inlineStr"><is/></c>', False),
    ("boolean zz", '<c r="{r}" t="b"><v>zz</v></c>', True),
    ("boolean true", '<c r="{r}" t="b"><v>1</v></c>', False),
    ("error DIV/0", '<c r="{r}" t="e"><v>#DIV/0!</v></c>', False),
    ("error N/A", '<c r="{r}" t="e"><v>#N/A</v></c>', False),
    ("date yesterday", '<c r="{r}" t="d"><v>yesterday</v></c>', True),
    ("date valid", '<c r="{r}" t="d"><v>2020-01-01T00:00:00</v></c>', False),
    ("date-styled abc", '<c r="{r}" s="1"><v>abc</v></c>', True),
    ("date-styled 1e308", '<c r="{r}" s="1"><v>1e308</v></c>', False),
    ("date-styled 45000", '<c r="{r}" s="1"><v>45000</v></c>', False),
    ("formula text", '<c r="{r}" t="str"><f>A1</f><v>abc</v></c>', False),
    ("style not a number", '<c r="{r}" s="q"><v>1.5</v></c>', True),
]


#: columns of text (a specimen id, a site): any text is a value, taken without a warning
TEXT_CELLS = ("A2", "F2")


def _xlsx_outcome(code: int, err: str, ref: str, unconvertible: bool, name: str) -> None:
    if unconvertible:
        refused(code, err, name, f"cell {ref}", "worksheet 'Sheet'")
    elif ref in TEXT_CELLS:
        never_internal(code, err)
    elif ref == "B2":  # the curve file: empty, or a text that names no file
        line = refused(code, err)
        assert "does not exist" in line or f"{name}, row 2, column file" in line, line
    else:
        warned_or_refused(code, err)
        if code == 2:
            refused(code, err, name)


SLOW = pytest.mark.slow
#: every type in the elongation column (quick); in the other columns (time, force, a header
#: cell) the cells openpyxl cannot convert, and the numbers and texts it converts (slow)
CURVE_CASES = [pytest.param(ref, *cell, id=f"{ref}-{cell[0]}",
                            marks=() if ref == "B31" else SLOW)
               for ref in ("B31", "A31", "C31", "B1") for cell in CELLS
               if ref == "B31" or cell[2] or cell[0].startswith(("number", "inline"))]
#: every type in the area column (quick) and the rate column (slow); in the others the cells
#: openpyxl cannot convert and the inline texts (slow)
SHEET_CASES = [pytest.param(ref, *cell, id=f"{ref}-{cell[0]}", marks=() if ref == "E2" else SLOW)
               for ref in ("E2", "C2", "A2", "B2", "D2", "F2", "C1")
               for cell in CELLS if ref in ("E2", "C2") or cell[2] or
               cell[0].startswith("inline")]


@pytest.mark.parametrize("ref, label, xml, unconvertible", CURVE_CASES)
def test_xlsx_curve_cell_garbage(tmp_path: Path, curve_xlsx: bytes, ref: str, label: str,
                                 xml: str, unconvertible: bool) -> None:
    (tmp_path / "c.xlsx").write_bytes(with_cell(curve_xlsx, ref, xml.format(r=ref)))
    sheet = sheet_for(tmp_path, "c.xlsx")
    code, _, err = run_cli("properties", str(sheet), "--out", str(tmp_path / "p.csv"))
    _xlsx_outcome(code, err, ref, unconvertible, "c.xlsx")


@pytest.mark.parametrize("ref, label, xml, unconvertible", SHEET_CASES)
def test_xlsx_sheet_cell_garbage(tmp_path: Path, sheet_xlsx: bytes, ref: str, label: str,
                                 xml: str, unconvertible: bool) -> None:
    (tmp_path / "c.csv").write_text(GOOD)
    (tmp_path / "s.xlsx").write_bytes(with_cell(sheet_xlsx, ref, xml.format(r=ref)))
    code, _, err = run_cli("properties", str(tmp_path / "s.xlsx"), "--out",
                           str(tmp_path / "p.csv"))
    _xlsx_outcome(code, err, ref, unconvertible, "s.xlsx")
    if ref in ("C2", "D2", "E2") and code == 0:  # a numeric column of the sheet: never kept
        pytest.fail(f"{label} in {ref} was taken as a number: {err}")


def test_xlsx_broken_row_and_cell_references_are_named(tmp_path: Path,
                                                       curve_xlsx: bytes) -> None:
    (tmp_path / "c.xlsx").write_bytes(with_cell(curve_xlsx, "B31", '<c r="B!!"><v>1.5</v></c>'))
    sheet = sheet_for(tmp_path, "c.xlsx")
    code, _, err = run_cli("properties", str(sheet), "--out", str(tmp_path / "p.csv"))
    refused(code, err, "c.xlsx", "cell 'B!!'", "not a cell")
    data = with_cell(curve_xlsx, "B31", '<c r="B31"><v>1.45</v></c>')
    out = io.BytesIO()
    with zipfile.ZipFile(io.BytesIO(data)) as zi, zipfile.ZipFile(out, "w") as zo:
        for item in zi.infolist():
            part = zi.read(item.filename)
            if item.filename == "xl/worksheets/sheet1.xml":
                part = part.replace(b'<row r="31"', b'<row r="x31"', 1)
            zo.writestr(item, part)
    (tmp_path / "c.xlsx").write_bytes(out.getvalue())
    code, _, err = run_cli("properties", str(sheet), "--out", str(tmp_path / "p.csv"))
    refused(code, err, "c.xlsx", "row 'x31'", "not a whole number")


def test_xlsx_extent_the_file_states_is_not_trusted(tmp_path: Path, curve_xlsx: bytes) -> None:
    """A workbook whose ``<dimension>`` claims A1:XFD1048576 for its three columns is read
    as the three columns it has (it was refused as 16 384 columns wide), the same curve as
    the honest workbook: the same properties, byte for byte."""
    honest = tmp_path / "honest.xlsx"
    honest.write_bytes(curve_xlsx)
    out = io.BytesIO()
    with zipfile.ZipFile(io.BytesIO(curve_xlsx)) as zi, zipfile.ZipFile(out, "w") as zo:
        for item in zi.infolist():
            part = zi.read(item.filename)
            if item.filename == "xl/worksheets/sheet1.xml":
                part, n = re.subn(rb'<dimension ref="[^"]*"', b'<dimension ref="A1:XFD1048576"',
                                  part)
                assert n == 1
            zo.writestr(item, part)
    (tmp_path / "c.xlsx").write_bytes(out.getvalue())
    results = []
    for name in ("honest.xlsx", "c.xlsx"):
        sheet = sheet_for(tmp_path, name)
        code, _, err = run_cli("properties", str(sheet), "--out", str(tmp_path / "p.csv"))
        assert code == 0, err
        results.append((tmp_path / "p.csv").read_text().replace(name, "X"))
    assert results[0] == results[1]
    assert "failure_force_N" in results[0]


def test_xlsx_sheet_messages_name_the_spreadsheet_row(tmp_path: Path) -> None:
    """With blank rows above the header and between specimens, "row N" is the row the
    spreadsheet shows (here 6: header at 3, a blank row 5)."""
    (tmp_path / "c.csv").write_text(GOOD)
    wb = openpyxl.Workbook()
    ws = wb.active
    for r, values in ((3, HEADER), (4, SHEET_ROW), (6, ("S2", "c.csv", 0.003, 30, -5, "TI"))):
        for c, v in enumerate(values, start=1):
            ws.cell(row=r, column=c, value=v)
    wb.save(tmp_path / "s.xlsx")
    code, _, err = run_cli("properties", str(tmp_path / "s.xlsx"), "--out",
                           str(tmp_path / "p.csv"))
    refused(code, err, "s.xlsx", "row 6", "area_mm2", "positive")


# ------------------------------------------------------------------- manifests: deep, wide

def _manifest_text(section: str, key: str, value: str) -> str:
    if section == "study":
        return (f"[study]\nsheet = {value}\n" if key == "sheet"
                else f'[study]\nsheet = "sheet.csv"\n{key} = {value}\n')
    return f'[study]\nsheet = "sheet.csv"\n[{section}]\n{key} = {value}\n'


MANIFEST_KEYS = [(s, k) for s, keys in _MANIFEST_KEYS.items() for k in keys]
DEEP = "[" * (MAX_NESTING + 1) + "1" + "]" * (MAX_NESTING + 1)
DEEP_TABLE = "{a = " * (MAX_NESTING + 1) + "1" + "}" * (MAX_NESTING + 1)
WIDE_ARRAY = "[" + ", ".join(["1"] * 5000) + "]"
WIDE_TEXTS = "[" + ", ".join(['"png"'] * 5000) + "]"
WIDE_TABLE = "{" + ", ".join(f"k{i} = 1" for i in range(3000)) + "}"


@pytest.fixture
def study_dir(tmp_path: Path) -> Path:
    (tmp_path / "c.csv").write_text(GOOD)
    sheet_for(tmp_path, "c.csv")
    return tmp_path


ALL_VALUES = (DEEP, DEEP_TABLE, WIDE_ARRAY, WIDE_TEXTS, WIDE_TABLE, "nan", "inf", "-inf")


@pytest.mark.parametrize("values", [pytest.param(("nan", WIDE_TABLE), id="nan-wide"),
                                    pytest.param(ALL_VALUES, id="all", marks=SLOW)])
@pytest.mark.parametrize("section, key", MANIFEST_KEYS, ids=[f"{s}.{k}" for s, k in
                                                              MANIFEST_KEYS])
def test_manifest_key_deep_wide_nan_inf(study_dir: Path, section: str, key: str,
                                        values: tuple[str, ...]) -> None:
    """Every key of every table: nested one level too deep (arrays, inline tables), wide
    (5000 items, 3000 keys), NaN and ±inf (quick: NaN and a wide table).  Read as ``inspect
    --manifest`` reads it (the manifest whole, every section checked); deep values are
    refused naming the line, every message stays one line of readable length."""
    m = study_dir / "study.toml"
    for value in values:
        m.write_text(_manifest_text(section, key, value))
        code, _, err = run_cli("inspect", str(study_dir / "c.csv"), "--manifest", str(m))
        never_internal(code, err)
        if value in (DEEP, DEEP_TABLE):
            line = 3 if section == "study" and key != "sheet" else \
                2 if section == "study" else 4
            refused(code, err, "study.toml", f"line {line}", "levels deep")
        elif value in ("nan", "inf", "-inf") and key != "overrides":
            # no setting takes a non-finite number
            refused(code, err, "study.toml", key, fix=False)
        assert len(err) < 1000, err  # a value of 5000 items is shown clipped


@pytest.mark.parametrize("section", list(_MANIFEST_KEYS))
def test_manifest_table_very_deep_dotted_and_wide(study_dir: Path, section: str) -> None:
    """600 levels (Python's TOML parser recursed out at ~500: issue 44), 3000 dotted-key
    levels (tables without brackets), 3000 unknown keys, and a manifest over 1 MB."""
    key = next(k for k in _MANIFEST_KEYS[section] if k != "sheet")
    m = study_dir / "study.toml"
    cases = {
        "600 deep": _manifest_text(section, key, "[" * 600 + "]" * 600),
        "600 deep tables": _manifest_text(section, key, "{a = " * 600 + "1" + "}" * 600),
        "dotted": _manifest_text(section, key + "." + ".".join(["a"] * 3000), "1"),
        "wide keys": '[study]\nsheet = "sheet.csv"\n' + (f"[{section}]\n" if section != "study"
                                                        else "")
        + "".join(f"k{i} = 1\n" for i in range(3000)),
        "large": _manifest_text(section, key, '"' + "x" * 1_100_000 + '"'),
    }
    for name, text in cases.items():
        m.write_text(text)
        code, _, err = run_cli("properties", str(m), "--out", str(study_dir / "p.csv"))
        line = refused(code, err, "study.toml", fix=False)
        assert len(line) < 1000, (name, line)
        if name == "dotted":
            assert f"[{section}] {key}" in line and "levels deep" in line, line
    assert not (study_dir / "p.csv").exists()


# ------------------------------------------------- NaN and inf in every column of every file

BAD_NUMBERS = ["nan", "NaN", "inf", "-inf", "1e999", ""]


@pytest.mark.parametrize("layout", ["canonical", "vendor"])
@pytest.mark.parametrize("column", [0, 1, 2])
def test_curve_csv_nan_inf_in_every_column(study_dir: Path, layout: str, column: int) -> None:
    head = "time_s,elongation_mm,force_N" if layout == "canonical" else \
        "Time (s),Extension (mm),Load (N)"
    for bad in BAD_NUMBERS:
        rows = [list(map(str, r)) for r in ROWS]
        rows[30][column] = bad
        (study_dir / "c.csv").write_text(head + "\n" + "".join(",".join(r) + "\n"
                                                               for r in rows))
        code, _, err = run_cli("properties", str(study_dir / "sheet.csv"), "--out",
                               str(study_dir / "p.csv"))
        warned_or_refused(code, err)
        if code == 2:
            refused(code, err, "c.csv")


SHEET_NUMERIC = ["strain_rate_per_s", "length_mm", "area_mm2", "crosshead_mm_per_s",
                 "linear_start_mm", "linear_end_mm", "strain_rate_percent_per_min",
                 "crosshead_mm_per_min"]
SHEET_TEXT = ["specimen", "file", "rupture_site", "group", "format", "exclude", "protocol",
              "subject"]


def _sheet(columns: dict[str, str]) -> str:
    return ",".join(columns) + "\n" + ",".join(columns.values()) + "\n"


BASE_SHEET = dict(zip(HEADER, map(str, SHEET_ROW), strict=True))


@pytest.mark.parametrize("column", SHEET_NUMERIC + SHEET_TEXT)
def test_sheet_csv_nan_inf_in_every_column(study_dir: Path, column: str) -> None:
    for bad in ("nan", "inf", "1e999"):
        cols = dict(BASE_SHEET)
        if column in ("strain_rate_percent_per_min", "crosshead_mm_per_min"):
            del cols["strain_rate_per_s"]
        if column == "linear_end_mm":
            cols["linear_start_mm"] = "0.5"
        if column == "linear_start_mm":
            cols["linear_end_mm"] = "2.5"
        cols[column] = bad
        (study_dir / "sheet.csv").write_text(_sheet(cols))
        code, _, err = run_cli("properties", str(study_dir / "sheet.csv"), "--out",
                               str(study_dir / "p.csv"))
        never_internal(code, err)
        if column in SHEET_NUMERIC:  # never taken as a number
            refused(code, err, "sheet.csv", "row 2", column)


@pytest.mark.parametrize("column", ["strain_rate_per_s", "length_mm", "area_mm2", "specimen",
                                    "file", "rupture_site"])
def test_sheet_xlsx_nan_inf_as_text_and_numbers(tmp_path: Path, column: str) -> None:
    (tmp_path / "c.csv").write_text(GOOD)
    i = HEADER.index(column)
    for bad in ("nan", "inf", math.nan, math.inf, -math.inf):
        row = list(SHEET_ROW)
        row[i] = bad
        (tmp_path / "s.xlsx").write_bytes(_workbook([HEADER, tuple(row)]))
        code, _, err = run_cli("properties", str(tmp_path / "s.xlsx"), "--out",
                               str(tmp_path / "p.csv"))
        never_internal(code, err)
        if column in SHEET_NUMERIC:
            refused(code, err, "s.xlsx", column)


@pytest.mark.parametrize("column", ["linear_start_mm", "linear_end_mm", "zero_mm",
                                    "failure_mm", "exclude", "specimen"])
def test_overrides_nan_inf_in_every_column(study_dir: Path, column: str) -> None:
    base = {"specimen": "S1", "linear_start_mm": "0.5", "linear_end_mm": "2.5",
            "zero_mm": "0.2", "failure_mm": "2.9", "exclude": ""}
    for bad in ("nan", "inf", "-inf", "1e999"):
        ov = dict(base, **{column: bad})
        (study_dir / "ov.csv").write_text(_sheet(ov))
        code, _, err = run_cli("properties", str(study_dir / "sheet.csv"), "--overrides",
                               str(study_dir / "ov.csv"), "--out", str(study_dir / "p.csv"))
        never_internal(code, err)
        if column.endswith("_mm"):
            refused(code, err, "ov.csv", "row 2", column)


@pytest.mark.parametrize("column", ["time_s", "elongation_mm", "force_N"])
def test_history_nan_inf_in_every_column(tmp_path: Path, column: str) -> None:
    """Time or elongation not finite: refused naming the data row.  A force column is not
    read from a history: its NaN changes nothing, and every row keeps its force."""
    h = tmp_path / "h.csv"
    for bad in BAD_NUMBERS:
        rows = [[t, x, "1.0"] for t, x in HISTORY]
        rows[7][["time_s", "elongation_mm", "force_N"].index(column)] = bad
        h.write_text("time_s,elongation_mm,force_N\n" + "".join(",".join(r) + "\n"
                                                                for r in rows))
        code, out, err = run_cli("predict", str(TINY_FIT), "--history", str(h), "--quiet")
        never_internal(code, err)
        if column == "force_N":
            assert code == 0, err
            lines = out.strip().splitlines()
            col = lines[0].split(",").index("force_N")
            assert all(ln.split(",")[col] != "" for ln in lines[1:]), out
            assert len(lines) == len(HISTORY) + 1
        else:
            refused(code, err, "h.csv")


def _numeric_leaves(x: object, path: tuple[object, ...] = ()) -> Iterator[tuple[object, ...]]:
    if isinstance(x, dict):
        for k, v in x.items():
            yield from _numeric_leaves(v, (*path, k))
    elif isinstance(x, list):
        for i, v in enumerate(x):
            yield from _numeric_leaves(v, (*path, i))
    elif isinstance(x, int | float) and not isinstance(x, bool):
        yield path


def _fit_json_cases(fit: Path, every: bool) -> Iterator[tuple[tuple[object, ...], str]]:
    """(path of a number, the JSON of the file with that number NaN / ±Infinity / 1e999):
    every bad value at every number, or (``every`` False) one per number, in turn."""
    base = json.loads(fit.read_text())
    bad_values = ["NaN", "Infinity", "-Infinity", "1e999"]
    for n, path in enumerate(_numeric_leaves(base)):
        for bad in bad_values if every else [bad_values[n % len(bad_values)]]:
            d = copy.deepcopy(base)
            node = d
            for k in path[:-1]:
                node = node[k]  # type: ignore[index]
            node[path[-1]] = "@@BAD@@"  # type: ignore[index]
            yield path, json.dumps(d).replace('"@@BAD@@"', bad)


def _check_fit_case(tmp: Path, path: tuple[object, ...], text: str) -> None:
    f = tmp / "fit.json"
    f.write_text(text)
    code, out, err = run_cli("predict", str(f), "--strain-rate", "0.01", "--quiet")
    never_internal(code, err)
    if code == 0:  # a number the prediction does not use: still a force on every row
        lines = out.strip().splitlines()
        col = lines[0].split(",").index("force_N")
        assert all(ln.split(",")[col] not in ("", "nan") for ln in lines[1:]), (path, out)
    else:
        refused(code, err, "fit.json")


def test_fit_json_every_number_nan_or_inf(tmp_path: Path) -> None:
    for path, text in _fit_json_cases(TINY_FIT, every=False):
        _check_fit_case(tmp_path, path, text)


@pytest.mark.slow
@pytest.mark.parametrize("fit, every", [
    (TINY_FIT, True), (FIXTURES / "fit_json" / "demo_fit_v0.json", True),
    (FIXTURES / "fit_json" / "demo_population_fit_v0.json", False)],
    ids=["tiny", "demo", "demo-population"])
def test_fit_json_every_number_every_bad_value(tmp_path: Path, fit: Path, every: bool) -> None:
    """Every number of the three FIT.json fixtures (of the population fit: one bad value per
    number, in turn: 408 numbers)."""
    for path, text in _fit_json_cases(fit, every=every):
        _check_fit_case(tmp_path, path, text)
