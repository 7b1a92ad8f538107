"""``results.xlsx``: the result tables as worksheets, for pasting into a paper's tables or
opening beside SPSS/GraphPad.

Each sheet holds one table exactly as its CSV: row 1 the column names (as in the CSV), row 2
their units, data from row 3; the two header rows are frozen. Floats are rounded as in the
CSVs (:data:`ligfit.io.write.CSV_FLOAT_FORMAT`), so reading a sheet with
``pandas.read_excel(path, sheet, skiprows=[1])`` gives the CSV's values. The file is
byte-reproducible: fixed document dates and fixed ZIP entry times.

User text is written as text: a cell ``=HYPERLINK(...)`` is a string cell, never a formula,
and the control characters a worksheet cannot hold are written escaped (``\\x0b``; see
:mod:`ligfit.core.neutral`).
"""

from __future__ import annotations

import datetime as dt
import io
import math
import re
import zipfile
from collections.abc import Mapping
from typing import TYPE_CHECKING, Any

import openpyxl
import pandas as pd
from openpyxl.styles import Font

from ..core.neutral import CSV_FORMULA_START, is_number, xlsx_text
from ..io.write import CSV_FLOAT_FORMAT

if TYPE_CHECKING:  # pragma: no cover
    from ..fitting import FitResult

#: Document date written into results.xlsx (a fixed value keeps the file reproducible).
FIXED_DATE = dt.datetime(2000, 1, 1)

_SUFFIX_UNITS = [("_mJ_per_mm3", "mJ/mm³"), ("_N_per_mm", "N/mm"), ("_mm_per_s", "mm/s"),
                 ("_per_s", "1/s"),
                 ("_Nmm", "N·mm"), ("_MPa_s", "MPa·s"), ("_MPa", "MPa"), ("_mm2", "mm²"),
                 ("_mm", "mm"), ("_N", "N"), ("_s", "s")]
_PLAIN = {"failure_strain": "– (fraction)", "n": "count", "H": "–", "df": "count",
          "p": "–", "U": "–", "r2": "–", "nrmse": "–", "train_r2": "–"}
_PER_PROPERTY = {"mean", "sem", "median", "min", "max"}


def unit_of(column: str) -> str:
    """The unit a column name carries (``failure_force_N`` -> ``N``), or ``''``."""
    if column in _PLAIN:
        return _PLAIN[column]
    if column in _PER_PROPERTY:
        return "unit of the property"
    for suffix, unit in _SUFFIX_UNITS:
        if column.endswith(suffix):
            return unit
    if re.search(r"(^|_)p(_|$)", column):
        return "–"
    return ""


def _cell(v: Any) -> Any:
    if isinstance(v, str):
        return xlsx_text(v)
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return None
    if isinstance(v, bool):
        return v
    if hasattr(v, "item"):  # numpy scalar
        v = v.item()
    if isinstance(v, float):
        return float(CSV_FLOAT_FORMAT % v)
    return v


def _as_text(cell: Any) -> None:
    """A string cell stays text: never a formula (``=...``) or an error value (``#N/A``); one
    that a spreadsheet would read as a formula when edited (``=``, ``+``, ``-``, ``@``, tab,
    CR) is marked quote-prefixed, as Excel marks text typed after an apostrophe."""
    cell.data_type = "s"
    if cell.value[:1] in CSV_FORMULA_START and not is_number(cell.value):
        cell.quotePrefix = True


def _append(ws: Any, values: list[Any]) -> None:
    """Append one row, its text cells written as text (:func:`_as_text`)."""
    ws.append(values)
    r = ws.max_row
    for j, v in enumerate(values, start=1):
        if isinstance(v, str):
            _as_text(ws.cell(r, j))


def _sheet(wb: Any, name: str, df: pd.DataFrame, units: Mapping[str, str] | None = None) -> None:
    ws = wb.create_sheet(name)
    cols = [str(c) for c in df.columns]
    _append(ws, [xlsx_text(c) for c in cols])
    ws.append([(units or {}).get(c, unit_of(c)) for c in cols])
    for c in ws[1]:
        c.font = Font(bold=True)
    for c in ws[2]:
        c.font = Font(italic=True)
    for row in df.itertuples(index=False):
        _append(ws, [_cell(v) for v in row])
    ws.freeze_panes = "A3"
    for i, c in enumerate(cols, start=1):
        ws.column_dimensions[openpyxl.utils.get_column_letter(i)].width = max(9, len(c) + 2)


def fit_table(res: FitResult) -> pd.DataFrame:
    """Fitted parameters with standard errors and 95 % intervals, one row per parameter."""
    rows = []
    for name, p in res.parameters.items():
        ci = p.get("ci95") or [None, None]
        white = p.get("white_ci95") or [None, None]
        boot = p.get("bootstrap_ci95") or [None, None]
        rows.append({"parameter": name, "value": p["value"], "stderr": p.get("stderr"),
                     "ci95_low": ci[0], "ci95_high": ci[1],
                     "ci_method": p.get("ci_method", ""), "white_ci95_low": white[0],
                     "white_ci95_high": white[1], "bootstrap_ci95_low": boot[0],
                     "bootstrap_ci95_high": boot[1], "unit": p.get("unit", ""),
                     "fixed": bool(p.get("fixed", False))})
    return pd.DataFrame(rows).astype({"value": float, "stderr": float, "ci95_low": float,
                                      "ci95_high": float, "white_ci95_low": float,
                                      "white_ci95_high": float, "bootstrap_ci95_low": float,
                                      "bootstrap_ci95_high": float})


def workbook_bytes(sheets: Mapping[str, pd.DataFrame]) -> bytes:
    """An .xlsx file (bytes) with one sheet per table, in the given order."""
    wb = openpyxl.Workbook()
    wb.remove(wb.active)
    for name, df in sheets.items():
        units = None
        if name == "fit":
            units = {"value": "unit column", "stderr": "unit column", "ci95_low": "unit column",
                     "ci95_high": "unit column", "white_ci95_low": "unit column",
                     "white_ci95_high": "unit column", "bootstrap_ci95_low": "unit column",
                     "bootstrap_ci95_high": "unit column"}
        elif name == "rupture_sites":
            units = {str(c): "count" for c in list(df.columns)[1:]}
        _sheet(wb, name, df, units)
    wb.properties.creator = "ligfit"
    wb.properties.created = FIXED_DATE
    wb.properties.modified = FIXED_DATE
    buf = io.BytesIO()
    wb.save(buf)
    return _fixed_zip_times(buf.getvalue())


def _fixed_zip_times(data: bytes) -> bytes:
    """The same ZIP with every entry dated 1980-01-01 and the document's modified date fixed.

    openpyxl stamps the current time on both when it saves.
    """
    out = io.BytesIO()
    with zipfile.ZipFile(io.BytesIO(data)) as src, \
            zipfile.ZipFile(out, "w", zipfile.ZIP_DEFLATED) as dst:
        for info in src.infolist():
            z = zipfile.ZipInfo(info.filename, date_time=(1980, 1, 1, 0, 0, 0))
            z.compress_type = zipfile.ZIP_DEFLATED
            z.external_attr = 0o644 << 16
            body = src.read(info.filename)
            if info.filename == "docProps/core.xml":
                body = re.sub(rb"(<dcterms:modified[^>]*>)[^<]*(</dcterms:modified>)",
                              rb"\g<1>" + FIXED_DATE.strftime("%Y-%m-%dT%H:%M:%SZ").encode()
                              + rb"\g<2>", body)
            dst.writestr(z, body)
    return out.getvalue()
