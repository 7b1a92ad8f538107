"""The tokeniser of delimited exports: rows to cells, cells to numbers.

One CSV-aware tokenizer (:func:`split_rows`: quotes, so a thousands separator inside a
quoted cell is not a field separator) splits rows; the other functions judge cells
(:func:`is_number`, :func:`to_float`, :func:`is_unit_row`), find a block's decimal mark
(:func:`detect_decimal`) and parse a block of rows into floats (:func:`parse_block`,
pandas' C reader, naming the first bad cell exactly).  Where the table is in a file is
:mod:`ligfit.io.text`'s job.
"""

from __future__ import annotations

import csv
import io
import re
from pathlib import Path

import numpy as np
import pandas as pd

from ..core.errors import InputFileError
from .units import is_unit

_NUM_DOT = re.compile(r"^[+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?$")
_NUM_COMMA = re.compile(r"^[+-]?(?:\d+,?\d*|,\d+)(?:[eE][+-]?\d+)?$")
_THOUSANDS_DOT = re.compile(r"^[+-]?\d{1,3}(?:,\d{3})+(?:\.\d*)?$")
_THOUSANDS_COMMA = re.compile(r"^[+-]?\d{1,3}(?:\.\d{3})+(?:,\d*)?$")
MISSING = {"", "nan", "na", "n/a", "-nan", "--"}


def split_rows(lines: list[str], delim: str) -> list[list[str]]:
    """Cells of each line: white-space runs for ``" "``, else CSV with ``"`` quotes (stripped).

    A line the CSV reader cannot split is one cell.
    """
    if delim == " ":
        return [ln.split() for ln in lines]
    rows = []
    for ln in lines:
        try:
            row = next(csv.reader([ln], delimiter=delim, quotechar='"'))
        except (csv.Error, StopIteration):
            row = [ln]
        rows.append([c.strip() for c in row])
    return rows


def trim(row: list[str]) -> list[str]:
    """``row`` without its trailing empty cells."""
    end = len(row)
    while end > 0 and row[end - 1] == "":
        end -= 1
    return row[:end]


def to_float(cell: str, decimal: str) -> float | None:
    """Parse one cell; ``None`` if it is not a number, ``nan`` for a missing value."""
    c = cell.strip().strip('"').replace("\u00a0", "").replace(" ", "")
    if c.casefold() in MISSING:
        return float("nan")
    if decimal == ",":
        if _THOUSANDS_COMMA.match(c):
            c = c.replace(".", "")
        if _NUM_COMMA.match(c):
            return float(c.replace(",", "."))
        return None
    if _THOUSANDS_DOT.match(c):
        c = c.replace(",", "")
    if _NUM_DOT.match(c):
        return float(c)
    if c.casefold() in {"inf", "+inf", "-inf", "infinity", "-infinity"}:
        return float(c)
    return None


def is_number(c: str) -> bool:
    """Whether a cell is a number with a decimal point or comma, thousands groups allowed."""
    c = c.strip().strip('"').replace(" ", "")
    return bool(c) and bool(_NUM_DOT.match(c) or _NUM_COMMA.match(c)
                            or _THOUSANDS_DOT.match(c) or _THOUSANDS_COMMA.match(c))


def mostly_numeric(row: list[str]) -> bool:
    """Whether a row of cells is a data row: every non-empty cell a number or a missing
    value, or at least two and half of them so with a number first."""
    cells = [c for c in row if c != ""]
    if len(cells) < 2:
        return False
    n = sum(is_number(c) or c.casefold() in MISSING for c in cells)
    return n * 2 >= len(cells) and n >= 2 and is_number(cells[0]) or n == len(cells)


_UNQUOTED_NUM = r"[+-]?(?:\d+[.,]?\d*|[.,]\d+)(?:[eE][+-]?\d+)?"
#: a quoted number may carry thousands separators (Bluehill: ``"1,004.80328"``)
_QUOTED_NUM = r'"\s*[+-]?(?:\d[\d.,\u00a0\' ]*|[.,]\d+)(?:[eE][+-]?\d+)?\s*"'
_NUM_CELL = rf"\s*(?:{_UNQUOTED_NUM}|{_QUOTED_NUM})\s*"
_QUOTED = re.compile(r'"[^"]*"')
THOUSANDS_FULL = {".": re.compile(r"^[+-]?\d{1,3}(?:,\d{3})+(?:\.\d*)?(?:[eE][+-]?\d+)?$"),
                  ",": re.compile(r"^[+-]?\d{1,3}(?:\.\d{3})+(?:,\d*)?(?:[eE][+-]?\d+)?$")}


def row_regex(delim: str) -> re.Pattern[str]:
    """A pattern that matches a clean numeric row (two or more number cells) at C speed."""
    if delim == " ":
        return re.compile(rf"^\s*{_NUM_CELL}(?:\s+{_NUM_CELL})+$")
    d = re.escape(delim)
    return re.compile(rf"^{_NUM_CELL}(?:{d}{_NUM_CELL})+(?:{d}\s*)*$")


def count_fields(line: str, delim: str) -> int:
    """Fields of a row that the fast pattern matched; a quoted cell counts once (its
    thousands separator is not a field separator)."""
    if delim == " ":
        return len(line.split())
    s = _QUOTED.sub("0", line) if '"' in line else line
    return len(s.rstrip().rstrip(delim).split(delim))


def detect_decimal(cells: list[str], delim: str) -> str:
    """The decimal character of a block's cells (after tokenising): ``'.'`` or ``','``.

    A cell with both marks has its decimal mark last (``1,004.8``, ``1.004,8``); a comma
    in a ``,``-separated file is inside quotes and is a thousands separator when every such
    cell groups digits by three and some cell has a point; otherwise commas outnumbering
    points mean a decimal comma.
    """
    comma = [c for c in cells if "," in c]
    dot = [c for c in cells if "." in c]
    by_marks = _decimal_by_marks(comma, dot)
    if by_marks is not None:
        return by_marks
    if delim == ",":
        return "," if not dot else "."
    ncomma = sum(bool(re.match(r"^[+-]?\d*,\d+", c.strip('" '))) for c in comma)
    ndot = sum(bool(re.match(r"^[+-]?\d*\.\d+", c.strip('" '))) for c in dot)
    return "," if ncomma > ndot else "."


def _decimal_by_marks(comma: list[str], dot: list[str]) -> str | None:
    """The decimal mark the cells' structure shows (``comma``: the cells with a comma,
    ``dot``: with a point), or None when only counting can tell.

    A mark repeated in one cell is a thousands separator; in a cell with both, the last is
    the decimal mark (the majority of such cells decides); no comma means a point; commas
    that all group digits by three beside a point are thousands separators.
    """
    if any(c.count(",") > 1 for c in comma):  # '1,004,800': only thousands repeat
        return "."
    if any(c.count(".") > 1 for c in dot):
        return ","
    both = [c for c in comma if "." in c]
    if both:
        last_dot = sum(c.rfind(".") > c.rfind(",") for c in both)
        return "." if last_dot * 2 >= len(both) else ","
    if not comma:
        return "."
    if dot and all(THOUSANDS_FULL["."].match(c.strip('" ')) for c in comma):
        return "."
    return None


def _numeric_column(col: pd.Series, decimal: str) -> np.ndarray:
    """One column of cells (pandas Series of str/NaN) to floats; ValueError if a cell is not
    a number.  The thousands separator is removed only from cells that group digits by three.
    """
    if decimal == ".":  # plain cells (the C reader removed quotes): no string operations
        try:
            return pd.to_numeric(col, errors="raise").to_numpy(float)
        except (ValueError, TypeError):
            pass
    s = col.str.strip().str.strip('"').str.replace("\u00a0", "", regex=False)
    thousands = "," if decimal == "." else "."
    has = s.str.contains(thousands, regex=False, na=False)
    if has.any():
        if not s[has].str.fullmatch(THOUSANDS_FULL[decimal].pattern[1:-1]).all():
            raise ValueError("a separator that is not a thousands group")
        s = s.str.replace(thousands, "", regex=False)
    if decimal == ",":
        s = s.str.replace(",", ".", regex=False)
    return pd.to_numeric(s, errors="raise").to_numpy(float)


def parse_block(body: list[str], delim: str, decimal: str, width: int, path: Path | str,
                start: int) -> np.ndarray:
    """Parse a data block with pandas' C reader; report the first bad cell exactly.

    Parameters
    ----------
    body : list of str
        The block's lines.
    delim, decimal : str
        Field separator and decimal mark.
    width : int
        Columns to read (the block's field count); missing trailing cells are NaN.
    path : path-like
        For error messages only.
    start : int
        0-based line of ``body[0]`` in the file (for the message's line number).

    Returns
    -------
    ndarray
        ``(len(body), width)`` floats, in the file's units.
    """
    try:
        df = pd.read_csv(io.StringIO("\n".join(body)), sep=r"\s+" if delim == " " else delim,
                         header=None, quotechar='"', skipinitialspace=True,
                         na_values=list(MISSING), keep_default_na=True,
                         engine="c" if delim != " " else "python", dtype=str)
    except (pd.errors.ParserError, ValueError):
        df = None
    if df is not None and df.shape == (len(body), df.shape[1]) and df.shape[1] >= width:
        try:
            vals = np.column_stack([_numeric_column(df.iloc[:, k], decimal)
                                    for k in range(width)])
            if vals.shape == (len(body), width):
                return vals
        except (ValueError, TypeError, AttributeError):
            pass
    # slow path, to name the offending cell
    out = np.empty((len(body), width))
    for r, row in enumerate(split_rows(body, delim)):
        row = trim(row)
        for c in range(width):
            v = to_float(row[c], decimal) if c < len(row) else float("nan")
            if v is None:
                raise InputFileError(path, f"cell '{row[c]}' is not a number",
                                     "fix or delete that row in the export",
                                     where=f"line {start + r + 1}, column {c + 1}")
            out[r, c] = v
    return out


def _bracketed(c: str) -> bool:
    return bool(re.fullmatch(r"[\(\[].*[\)\]]", c))


def _unit_like(c: str) -> bool:
    """A known unit, a bracketed cell, or a short symbol such as ``V`` or ``degC``."""
    return is_unit(c) or _bracketed(c) or bool(
        re.fullmatch(r"[^\W\d_]{1,4}(?:/[^\W\d_]{1,4})?|%|°[CF]?|[^\W\d_]{1,3}[²³23]", c))


def is_unit_row(cells: list[str]) -> bool:
    """Whether a header row just above the data is a unit row, not the name row.

    Every non-empty cell looks like a unit (:func:`_unit_like`: known, bracketed, or a short
    symbol such as ``V``) and at least half are known units or bracketed.
    """
    nonempty = [c for c in cells if c]
    if not nonempty or not all(_unit_like(c) for c in nonempty):
        return False
    return 2 * sum(is_unit(c) or _bracketed(c) for c in nonempty) >= len(nonempty)
