"""The specimen sheet and the overrides file: one row per specimen, read as text.

:func:`read_sheet` reads a CSV (``,``, ``;`` or TAB; decimal commas in a ``;`` sheet)
or ``.xlsx`` sheet as strings; the column vocabulary (:data:`KNOWN_COLUMNS`), specimen
ids (:func:`id_key`), numbers of a row (:func:`sheet_number`), the ``exclude`` column and
the overrides file ``ligfit review`` writes (:func:`read_overrides`) are here.  Turning a
row into a specimen is :mod:`ligfit.io.specimen`'s job.
"""

from __future__ import annotations

import io
import unicodedata
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from ..core.constants import MAX_LENGTH_MM
from ..core.errors import InputFileError
from ..core.fields import Field, check_value, object_schema
from . import guard
from .xlsx import worksheet_rows

REQUIRED = ("specimen", "file")
#: May be left empty (or left out) where the export's metadata states them.
FROM_EXPORT = ("length_mm", "area_mm2", "strain_rate_per_s")
NUMERIC = FROM_EXPORT + ("crosshead_mm_per_s", "linear_start_mm", "linear_end_mm")
KNOWN_COLUMNS = REQUIRED + FROM_EXPORT + ("crosshead_mm_per_s", "rupture_site", "group",
                                          "format", "linear_start_mm", "linear_end_mm",
                                          "exclude", "strain_rate_percent_per_min",
                                          "crosshead_mm_per_min")
#: rates as labs write them in a sheet: (column, ligfit column, factor to ligfit's unit)
SHEET_RATE_UNITS = (("strain_rate_percent_per_min", "strain_rate_per_s", 1 / 6000),
                    ("crosshead_mm_per_min", "crosshead_mm_per_s", 1 / 60))
#: values of the sheet's ``exclude`` column (case-insensitive) that mean "keep the specimen"
KEEP_VALUES = frozenset({"", "no", "n", "false", "0", "keep"})
#: the columns of an overrides file, declared once (ligfit/docs/file-formats.md,
#: "overrides.csv"): the review page writes these columns (``output/review.py`` passes them
#: to its template), :func:`read_overrides` checks each cell against its declaration, and
#: ``ligfit docs --schema overrides`` prints a JSON Schema of one row
OVERRIDE_FIELDS: tuple[Field, ...] = (
    Field("specimen", "text", "the specimen's id, as in the sheet", required=True),
    Field("linear_start_mm", "number", "start of the linear region, from the load-bearing "
          "zero (give both ends or neither)", unit="mm", low=-MAX_LENGTH_MM, high=MAX_LENGTH_MM),
    Field("linear_end_mm", "number", "end of the linear region, from the load-bearing zero",
          unit="mm", low=-MAX_LENGTH_MM, high=MAX_LENGTH_MM),
    Field("zero_mm", "number", "the load-bearing zero on the export's own elongation axis",
          unit="mm", low=-MAX_LENGTH_MM, high=MAX_LENGTH_MM),
    Field("failure_mm", "number", "the failure point on the export's own elongation axis",
          unit="mm", low=-MAX_LENGTH_MM, high=MAX_LENGTH_MM),
    Field("exclude", "text", "'no' = include; any other text: the reason for excluding"),
)
#: columns of an overrides file (``ligfit review`` writes it), from :data:`OVERRIDE_FIELDS`
OVERRIDE_COLUMNS = tuple(f.name for f in OVERRIDE_FIELDS)


def overrides_schema() -> dict[str, Any]:
    """A JSON Schema (draft 2020-12) of one row of an overrides file, from
    :data:`OVERRIDE_FIELDS` (an empty cell: no override, absent in the row)."""
    row = object_schema(OVERRIDE_FIELDS, "one row of overrides.csv (a CSV file: header "
                        + ",".join(OVERRIDE_COLUMNS) + "); an empty cell is no override")
    return {"$schema": "https://json-schema.org/draft/2020-12/schema",
            "$id": "https://ligfit.invalid/schema/overrides-row.json",
            "title": "ligfit overrides.csv row", **row, "additionalProperties": False}


def missing_group(value: object) -> bool:
    """Whether a grouping cell is empty: blank, or ``nan`` as pandas and R write a missing
    value (a nameless group would enter the statistics as a group of its own)."""
    text = str(value if value is not None else "").strip()
    return not text or text.lower() == "nan"


def exclusion_reason(value: object) -> str:
    """The reason of an ``exclude`` cell: ``""`` when the specimen is kept.

    Empty, ``no``, ``n``, ``false``, ``0`` and ``keep`` keep the specimen; any other text is
    the reason (``yes`` or ``x`` become "excluded in the sheet (no reason given)").
    """
    text = str(value if value is not None else "").strip()
    if text.lower() in KEEP_VALUES or text.lower() == "nan":
        return ""
    if text.lower() in {"yes", "y", "true", "1", "x"}:
        return "excluded (no reason given)"
    return text


#: Units of the sheet's numeric columns, as messages write them.
COLUMN_UNITS = {"strain_rate_per_s": "1/s", "crosshead_mm_per_s": "mm/s", "area_mm2": "mm²",
                "length_mm": "mm", "linear_start_mm": "mm", "linear_end_mm": "mm"}


def sheet_number(path: Path, row: int, col: str, value: Any, positive: bool = True) -> float:
    """The number in one cell of a sheet (in the column's unit, :data:`COLUMN_UNITS`).

    Raises
    ------
    InputFileError
        Naming the row and column, for text, a missing value, an infinite number, or
        (``positive``) a value that is not above zero.
    """
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise InputFileError(path, f"'{value}' is not a number", f"give {col} as a number",
                             f"row {row}, column {col}") from None
    if np.isnan(v):
        raise InputFileError(path, f"{col} is missing", f"fill in {col}", f"row {row}")
    if not np.isfinite(v):  # 'inf', '1e309': a number, but not a finite one
        raise InputFileError(path, f"{col} = '{str(value).strip()}' is not a finite number",
                             f"give {col} as a finite number", f"row {row}, column {col}")
    if positive and v <= 0:
        unit = COLUMN_UNITS.get(col, col.rsplit("_", 1)[-1])
        raise InputFileError(path, f"{col} must be positive; found {v:g}",
                             f"correct {col} (units: {unit})", f"row {row}, column {col}")
    return v


def id_key(value: object) -> str:
    """A specimen id as ids are compared: NFKC-normalised, leading and trailing white space
    stripped (``'X1 '``, ``' X1'`` and the full-width ``'Ｘ1'`` are all ``'X1'``)."""
    return unicodedata.normalize("NFKC", str(value)).strip()


def refuse_duplicate_ids(ids: pd.Series, sheet: Path | str) -> None:
    """Refuse two rows whose ids are the same after :func:`id_key`, naming both rows
    (row numbers as a spreadsheet shows them: the header is row 1)."""
    seen: dict[str, tuple[int, str]] = {}
    for idx, value in ids.items():
        key, row = id_key(value), int(idx) + 2  # type: ignore[call-overload]
        if key and key in seen:
            first_row, first = seen[key]
            same = "" if first == str(value) else (
                f" (as {first!r} and {str(value)!r}: the same after white space is stripped "
                "and Unicode is normalised, NFKC)")
            raise InputFileError(sheet, f"specimen id '{key}' appears more than once{same}",
                                 "give every specimen a unique id",
                                 f"row {first_row} and row {row}")
        seen.setdefault(key, (row, str(value)))


def _xlsx_sheet(sheet: Path, sheet_name: str | None) -> pd.DataFrame:
    """The first worksheet of a workbook (or ``sheet_name``) as strings, blank rows dropped
    (row numbers kept), the header cut after its last named column."""
    rows = [(n, cells) for n, cells in worksheet_rows(sheet, "specimen sheet", sheet_name)
            if any(c.strip() for c in cells)]
    if not rows:
        raise InputFileError(sheet, "has no rows", "add a header row and one row per "
                             "specimen")
    header = [c.strip() for c in rows[0][1]]
    width = len(header)
    while width and not header[width - 1]:
        width -= 1
    # the index is the worksheet's row number - 2, so that messages' "row N" (index + 2,
    # as for a CSV sheet) is the row the spreadsheet shows, blank rows and all
    df = pd.DataFrame([(r + [""] * width)[:width] for _, r in rows[1:]],
                      columns=header[:width], dtype=str, index=[n - 2 for n, _ in rows[1:]])
    df.columns = [c.strip() for c in df.columns]
    return df


def _csv_sheet(sheet: Path) -> pd.DataFrame:
    """A CSV sheet as strings; blank rows dropped (the index, hence row numbers, kept) and
    decimal commas of a ``;``-separated sheet's numeric columns read as points."""
    try:
        raw = guard.read_bytes(sheet, "specimen sheet", text=True)
        guard.check_columns(raw, sheet)
        guard.check_rows(raw.count(b"\n"), sheet, "specimen sheet")
        head = raw[:4096].decode("utf-8-sig", errors="replace").splitlines()
        first = head[0] if head else ""
        # the separator the header line uses most: "," ";" or TAB (Excel's "Text (Tab
        # delimited)"); a header of one column (no separator) is read as ","
        sep = max((",", ";", "\t"), key=lambda c: (first.count(c), c == ","))
        df = pd.read_csv(io.BytesIO(raw), dtype=str, keep_default_na=False,
                         skipinitialspace=True, encoding="utf-8-sig", sep=sep)
    except (pd.errors.ParserError, pd.errors.EmptyDataError, UnicodeDecodeError) as exc:
        raise InputFileError(sheet, f"is not a readable CSV sheet ({exc.__class__.__name__})",
                             "save the specimen sheet as UTF-8 CSV with a header row") from None
    df.columns = [c.strip() for c in df.columns]
    # rows with every cell blank (",,,,," at the end of an Excel export) are no specimens;
    # the index (hence the row numbers in messages) is kept
    df = df[df.apply(lambda r: any(str(v).strip() for v in r), axis=1)] if len(df) else df
    if sep == ";":
        for c in NUMERIC:
            if c in df.columns:
                df[c] = df[c].str.replace(r"^\s*([+-]?\d*),(\d+)\s*$", r"\1.\2", regex=True)
    return df


def read_sheet(sheet: Path, sheet_name: str | None = None) -> pd.DataFrame:
    """Read a specimen sheet as strings: ``.xlsx`` or ``,``/``;`` CSV (decimal commas).

    A ``;``-separated CSV (German and French Excel) may write numbers with decimal
    commas; they are read as decimal points in the numeric columns.  ``.xlsx``:
    the first worksheet, or ``sheet_name``.
    """
    if sheet.suffix.lower() in {".xlsx", ".xlsm"}:
        return _xlsx_sheet(sheet, sheet_name)
    return _csv_sheet(sheet)


def read_overrides(path: Path | str) -> dict[str, tuple[int, dict[str, Any]]]:
    """Read an overrides file: specimen id -> (sheet row, {column: value}).

    Columns (all but ``specimen`` optional, empty cells = no override):
    ``linear_start_mm``, ``linear_end_mm`` (from the load-bearing zero, mm; both or neither),
    ``zero_mm``, ``failure_mm`` (on the export's own elongation axis, mm) and ``exclude``
    (``no`` = include, any other text = the reason for excluding).
    """
    p = Path(path)
    raw = guard.read_bytes(p, "overrides file", text=True)
    guard.check_columns(raw, p)
    try:
        df = pd.read_csv(io.BytesIO(raw), dtype=str, keep_default_na=False, skipinitialspace=True,
                         encoding="utf-8-sig")
    except (pd.errors.ParserError, pd.errors.EmptyDataError, UnicodeDecodeError) as exc:
        raise InputFileError(p, f"is not a readable CSV ({exc.__class__.__name__})",
                             "save it as UTF-8 CSV with the header "
                             + ",".join(OVERRIDE_COLUMNS)) from None
    df.columns = [c.strip() for c in df.columns]
    bad = [c for c in df.columns if c not in OVERRIDE_COLUMNS]
    if "specimen" not in df.columns or bad:
        raise InputFileError(p, f"unexpected header ({', '.join(bad) or 'no specimen column'})",
                             "use the columns " + ", ".join(OVERRIDE_COLUMNS))
    out: dict[str, tuple[int, dict[str, Any]]] = {}
    for idx, r in df.iterrows():
        row = int(idx) + 2  # type: ignore[call-overload]
        sid = id_key(r["specimen"])
        if not sid:
            raise InputFileError(p, "the specimen id is empty", "give the id", f"row {row}")
        if sid in out:
            raise InputFileError(p, f"specimen '{sid}' appears more than once",
                                 "keep one row per specimen", f"row {row}")
        vals: dict[str, Any] = {}
        for f in OVERRIDE_FIELDS:
            if f.kind == "number" and r.get(f.name, "").strip() != "":
                vals[f.name] = v = sheet_number(p, row, f.name, r[f.name], positive=False)
                check_value(f, v, f.name, _cell_failure(p, row, f.unit))
        if ("linear_start_mm" in vals) != ("linear_end_mm" in vals):
            raise InputFileError(p, "only one end of the linear region is given",
                                 "give both linear_start_mm and linear_end_mm", f"row {row}")
        if "linear_start_mm" in vals and not vals["linear_end_mm"] > vals["linear_start_mm"]:
            raise InputFileError(p, "linear_end_mm must exceed linear_start_mm",
                                 "correct the linear region", f"row {row}")
        if r.get("exclude", "").strip() != "":
            vals["exclude"] = exclusion_reason(r["exclude"])
        out[sid] = (row, vals)
    return out


def _cell_failure(path: Path, row: int, unit: str) -> Any:
    """``fail(where, problem)`` of :func:`~.fitschema.check_value` for a cell of ``row``."""
    def fail(where: str, problem: str) -> InputFileError:
        return InputFileError(path, f"{where} {problem} {unit}", f"correct {where} (in {unit})",
                              f"row {row}, column {where}")
    return fail


def parse_exclude_option(text: str | None) -> dict[str, str]:
    """``--exclude ID[,ID]`` -> {id: reason}."""
    ids = [id_key(t) for t in (text or "").split(",") if id_key(t)]
    return {i: "excluded on the command line (--exclude)" for i in ids}
