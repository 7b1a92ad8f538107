"""One worksheet of an ``.xlsx`` workbook as rows of text (curve exports and specimen sheets).

:func:`worksheet_rows` is the one place a workbook's cells enter ligfit: the workbook's
size is checked first (:func:`ligfit.io.guard.check_xlsx`), rows and columns are capped
(:func:`ligfit.io.guard.capped_rows`), rows are numbered as the spreadsheet numbers them,
and every cell becomes text (a float in full, ``repr``).  A cell openpyxl cannot convert
(a number cell holding ``abc``, a shared-string index past the end of the table, a boolean
``2x``, a date ``yesterday``, a broken cell reference) is refused naming the worksheet, the
cell and what it holds, instead of the library's own exception.
"""

from __future__ import annotations

import re
import warnings
from collections.abc import Iterator
from pathlib import Path
from typing import Any
from xml.etree.ElementTree import iterparse

from ..core.errors import InputFileError
from . import guard

#: what a cell of each type attribute (``t``) must hold, in words
_MUST_HOLD = {"n": "a number", "s": "an index into the workbook's shared strings",
              "b": "a boolean (0 or 1)", "d": "an ISO 8601 date"}
_KIND = {"n": "number", "s": "shared-string", "b": "boolean", "d": "date"}
_FIX = ("retype the cell in the spreadsheet program and save the workbook again (or save "
        "the sheet as CSV)")


def cell_text(v: object) -> str:
    """A worksheet value as ligfit reads it: ``""`` for an empty cell, a float in full
    (``repr``), anything else as ``str`` (text, an int, ``True``, a date)."""
    return "" if v is None else repr(v) if isinstance(v, float) else str(v)


def worksheet_rows(path: Path, what: str, sheet_name: str | None = None,
                   fix_sheet_name: str = "fix [study] sheet_name") -> list[tuple[int, list[str]]]:
    """The rows of a worksheet as text, with the row number the spreadsheet shows.

    Parameters
    ----------
    path : Path
        The workbook.
    what : str
        What it is, for messages (``"specimen sheet"``, ``"curve workbook"``).
    sheet_name : str, optional
        The worksheet; default the first.
    fix_sheet_name : str
        The fix when ``sheet_name`` is not in the workbook.

    Returns
    -------
    list of (int, list of str)
        Each row's number (1-based, as the spreadsheet shows it; rows the file leaves out
        are there, empty) and its cells from column A on, every row as wide as the widest
        (the extent the file states is not trusted).  openpyxl's own warnings (an
        unsupported extension, a date out of range: the cell then reads ``#VALUE!``, which
        the sheet or curve reader refuses as not a number) are not shown.

    Raises
    ------
    InputFileError
        For a workbook that cannot be opened, has no worksheet or no ``sheet_name``, is
        too large, and for a cell that cannot be converted (naming the worksheet and the
        cell, e.g. ``worksheet 'Sheet1', cell B31``).
    """
    guard.check_xlsx(path, what)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            import openpyxl

            wb = openpyxl.load_workbook(path, read_only=True, data_only=True)
        except Exception as exc:  # openpyxl raises many types for a broken file
            raise InputFileError(path, f"is not a readable .xlsx workbook "
                                 f"({exc.__class__.__name__})", "save it again as .xlsx, or "
                                 "as CSV") from None
        try:
            names = wb.sheetnames
            if sheet_name is not None and sheet_name not in names:
                raise InputFileError(path, f"has no worksheet '{sheet_name}' (it has "
                                     f"{', '.join(names) or 'none'})", fix_sheet_name)
            if not names:
                raise InputFileError(path, "has no worksheet", "save the data in a worksheet")
            ws = wb[sheet_name] if sheet_name is not None else wb.worksheets[0]
            if not hasattr(ws, "iter_rows"):  # a chart sheet: no cells
                raise InputFileError(path, f"worksheet '{sheet_name}' is a chart, not cells",
                                     fix_sheet_name)
            # the extent the file states (<dimension>) is not trusted: a workbook saying
            # A1:XFD1048576 for three columns would be read 16 384 cells wide
            ws.reset_dimensions()
            rows = _converted(ws.iter_rows(min_row=1, min_col=1, values_only=True), ws, path)
            out = [(number, [cell_text(v) for v in row]) for number, row in
                   enumerate(guard.capped_rows(rows, path, what), start=1)]
        finally:
            wb.close()
    width = max((len(cells) for _, cells in out), default=0)  # every row as wide as the
    return [(n, cells + [""] * (width - len(cells))) for n, cells in out]  # widest one


def _converted(rows: Iterator[tuple[Any, ...]], ws: Any, path: Path
               ) -> Iterator[tuple[Any, ...]]:
    """openpyxl's rows, its conversion errors turned into a message naming the cell."""
    done = 0
    while True:
        try:
            row = next(rows)
        except StopIteration:
            return
        except Exception as exc:  # openpyxl's own (ValueError, IndexError, ...) of one cell
            raise _unconvertible(ws, path, done, exc) from None
        done += 1
        yield row


def _unconvertible(ws: Any, path: Path, after: int, exc: Exception) -> InputFileError:
    """The error for a cell openpyxl could not convert: the cell named when the worksheet's
    XML shows which (:func:`_bad_cell`), else the row after the last one read."""
    title = getattr(ws, "title", "?")
    try:
        found = _bad_cell(ws)
    except Exception:  # the part cannot be read again: say what is known
        found = None
    if found is None:
        return InputFileError(path, f"a cell after row {after} cannot be read "
                              f"({exc.__class__.__name__}: {str(exc)[:120]})", _FIX,
                              f"worksheet '{title}'")
    where, problem = found
    return InputFileError(path, problem, _FIX, f"worksheet '{title}', {where}")


def _bad_cell(ws: Any) -> tuple[str, str] | None:
    """(where, what is wrong) of the first cell of the worksheet's XML that openpyxl
    cannot convert, read again with the standard library (None if none is found).

    The checks are openpyxl's conversions (openpyxl 3.1 ``WorkSheetParser.parse_cell``):
    a row or cell reference, a style index, and the value of a number (``int`` without
    ``.``/``e``, else ``float``), shared-string, boolean or date cell.
    """
    from openpyxl.utils.cell import coordinate_to_tuple, get_column_letter
    from openpyxl.utils.datetime import from_ISO8601

    archive, part = ws.parent._archive, ws._worksheet_path  # read-only worksheet internals
    n_shared = len(ws._shared_strings)
    row_no, col_no = 0, 0
    with archive.open(part) as src:
        for event, el in iterparse(src, events=("start", "end")):
            tag = el.tag.rsplit("}", 1)[-1]
            if tag == "row" and event == "end":
                el.clear()  # (a large sheet: keep one row in memory)
                continue
            if tag == "row":
                r = el.get("r")
                number = _whole(r) if r is not None else row_no + 1
                if number is None:
                    return f"row {r!r}", f"the row number {r!r} is not a whole number"
                row_no, col_no = number, 0
                continue
            if tag != "c" or event == "start":
                continue
            ref = el.get("r")
            if ref is not None:
                try:
                    _, col_no = coordinate_to_tuple(ref)
                except Exception:
                    return f"cell {ref!r}", f"the cell reference {ref!r} is not a cell (e.g. B7)"
            else:
                col_no += 1
                ref = f"{get_column_letter(col_no)}{row_no}"
            style = el.get("s")
            if style and not style.isdigit():
                return f"cell {ref}", f"the cell's style {style!r} is not a style number"
            problem = _bad_value(el, n_shared, from_ISO8601)
            if problem:
                return f"cell {ref}", problem
    return None


def _whole(text: str) -> int | None:
    """A row number as openpyxl reads it (``7`` or ``7.0``), None when it is none."""
    try:
        return int(text)
    except ValueError:
        try:
            v = float(text)
        except ValueError:
            return None
        return int(v) if v.is_integer() else None


def _bad_value(el: Any, n_shared: int, from_iso: Any) -> str | None:
    """What is wrong with the value of one ``<c>`` element, None when it converts."""
    kind = el.get("t", "n")
    if kind not in _MUST_HOLD:
        return None  # text, inline text, a formula's string, an error: taken as text
    v = next((child.text for child in el if child.tag.rsplit("}", 1)[-1] == "v"), None)
    if not v:
        return None
    try:
        if kind == "n":
            float(v) if re.search(r"[.eE]", v) else int(v)
        elif kind == "b":
            int(v)
        elif kind == "d":
            from_iso(v)
        elif not 0 <= int(v) < n_shared:
            return (f"the shared-string cell points to string {int(v)}, and the workbook has "
                    f"{n_shared}")
    except (ValueError, TypeError, OverflowError):
        return f"the {_KIND[kind]} cell holds {v[:40]!r}, which is not {_MUST_HOLD[kind]}"
    return None
