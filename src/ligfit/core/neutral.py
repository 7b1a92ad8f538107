"""User text made harmless on the way out: to a terminal, a CSV file, a spreadsheet cell and
a figure.  Light (standard library only): the command line imports it at start-up.

The rules (docs/guide/outputs.md, ligfit/docs/file-formats.md):

* **Terminal.** Every line ligfit prints shows control characters escaped: C0 controls but
  the line feed and the tab, DEL and the C1 controls appear as ``\\x1b``, ``\\x07``, ``\\x9b``;
  so a cell or id holding ESC or BEL cannot set the terminal's title or clear its screen.
* **CSV.** A text cell (or column name) that begins with ``=``, ``+``, ``-``, ``@``, a tab, a
  carriage return or an apostrophe, and is not a number, is written with one apostrophe
  before it (``=HYPERLINK(...)`` -> ``'=HYPERLINK(...)``), so that a spreadsheet opening the
  CSV shows it as text and never runs it as a formula (OWASP "CSV injection").  ``-5``,
  ``+1.5`` and ``-1e-3`` are numbers and stay as they are.  Reading back, a text cell that
  begins with an apostrophe followed by one of those characters loses the apostrophe
  (:func:`csv_unprefixed`), which gives the text as it was.
* **Spreadsheet (results.xlsx).** Text is written as a string cell (never a formula); the
  characters a worksheet cannot hold (C0 controls but tab, line feed and carriage return) are
  written escaped (``\\x0b``).
* **Figures.** User text is drawn as written: mathtext is off (``$...$`` is not maths).
"""

from __future__ import annotations

import re
import sys
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any, TextIO

#: The control characters shown escaped in terminal lines: C0 but LF and TAB, DEL, C1.
_TERMINAL_CONTROL = re.compile(r"[\x00-\x08\x0b-\x1f\x7f-\x9f]")
#: The characters a worksheet cell cannot hold (as openpyxl's ``ILLEGAL_CHARACTERS_RE``).
_XLSX_ILLEGAL = re.compile(r"[\x00-\x08\x0b\x0c\x0e-\x1f]")
#: First characters that make a spreadsheet read a CSV cell as a formula (and the apostrophe
#: itself, so that the prefix can be undone without doubt).
CSV_FORMULA_START = ("=", "+", "-", "@", "\t", "\r", "'")


def _hex(m: re.Match[str]) -> str:
    return f"\\x{ord(m.group()):02x}"


def terminal_text(text: object) -> str:
    """``text`` with its control characters escaped for a terminal (line feeds and tabs kept).

    >>> terminal_text("S1\\x1b]0;pwned\\x07")
    'S1\\\\x1b]0;pwned\\\\x07'
    """
    return _TERMINAL_CONTROL.sub(_hex, str(text))


def terminal_line(text: object) -> str:
    """:func:`terminal_text` on one line: a line feed inside ``text`` shows as ``\\x0a``
    too, so that a value cannot make an error message look like two."""
    return terminal_text(text).replace("\n", "\\x0a")


class EscapingStream:
    """A text stream that writes :func:`terminal_text` of what it is given.

    A write that begins with a carriage return keeps that one (a progress bar redrawing its
    line, as tqdm does); any other carriage return is escaped.  :meth:`write_data` writes a
    data file's text (a CSV on standard output): escaped on a terminal, as it is elsewhere
    (``ligfit properties STUDY > p.csv`` gives the bytes of ``--out p.csv``).
    """

    def __init__(self, stream: TextIO) -> None:
        self._stream = stream

    def write(self, text: str) -> int:
        if not isinstance(text, str):
            return self._stream.write(text)
        head = "\r" if text[:1] == "\r" else ""
        self._stream.write(head + terminal_text(text[len(head):]))
        return len(text)  # as a text stream does: the characters given

    def write_data(self, text: str) -> int:
        try:
            tty = bool(self._stream.isatty())
        except (AttributeError, ValueError):
            tty = False
        return self.write(text) if tty else self._stream.write(text)

    def writelines(self, lines: Any) -> None:
        for line in lines:
            self.write(line)

    def __getattr__(self, name: str) -> Any:  # flush, isatty, fileno, encoding, buffer...
        return getattr(self._stream, name)


def write_data(text: str) -> None:
    """Write a data file's text to standard output (see :meth:`EscapingStream.write_data`)."""
    out = sys.stdout
    if isinstance(out, EscapingStream):
        out.write_data(text)
    else:
        out.write(text)


@contextmanager
def escaped_terminal() -> Iterator[None]:
    """Within: ``sys.stdout`` and ``sys.stderr`` show control characters escaped
    (:class:`EscapingStream`); the streams are put back afterwards."""
    out, err = sys.stdout, sys.stderr
    if out is not None and not isinstance(out, EscapingStream):
        sys.stdout = EscapingStream(out)  # type: ignore[assignment]
    if err is not None and not isinstance(err, EscapingStream):
        sys.stderr = EscapingStream(err)  # type: ignore[assignment]
    try:
        yield
    finally:
        sys.stdout, sys.stderr = out, err


def is_number(text: str) -> bool:
    """True when ``text`` reads as a number (``-5``, ``+1.5``, ``-1e-3``, ``-inf``)."""
    try:
        float(text)
    except ValueError:
        return False
    return True


def csv_text_cell(text: str) -> str:
    """A text cell for a CSV file: with an apostrophe before it where it would start a
    formula (see the module notes); numbers and other text unchanged."""
    if text[:1] in CSV_FORMULA_START and not is_number(text):
        return "'" + text
    return text


def csv_unprefixed(text: str) -> str:
    """The inverse of :func:`csv_text_cell`: a text cell as read back from a ligfit CSV (an
    apostrophe followed by one of :data:`CSV_FORMULA_START` loses the apostrophe)."""
    return text[1:] if text[:1] == "'" and text[1:2] in CSV_FORMULA_START else text


def _text_columns(df: Any) -> Iterator[tuple[int, Any, Any]]:
    """Each text column of ``df``: position, the column, and its cells' text (``NaN`` where a
    cell is not a string), computed column-wise (no Python call per cell)."""
    from pandas.api.types import is_string_dtype

    for j in range(df.shape[1]):
        col = df.iloc[:, j]
        if not (col.dtype == object or is_string_dtype(col.dtype)):
            continue
        if col.dtype == object:
            strs = col.map(type).eq(str) if len(col) else col.astype(bool)
            text = col.where(strs)
            if not bool(strs.any()):
                continue
            text = text.astype("string")
        else:
            text = col.astype("string")
        yield j, col, text


def csv_unprefixed_frame(df: Any) -> Any:
    """``df`` read from a CSV with :func:`csv_unprefixed` applied to every text cell and
    column name (the same object when no cell carries the prefix)."""
    out = df
    for j, col, text in _text_columns(df):
        hit = (text.str[:1].eq("'") & text.str[1:2].isin(CSV_FORMULA_START)).fillna(False)
        hit = hit.astype(bool)
        if bool(hit.any()):
            if out is df:
                out = df.copy()
            out.isetitem(j, col.mask(hit, text[hit].str[1:].astype(object)))
    cols = [csv_unprefixed(c) if isinstance(c, str) else c for c in df.columns]
    if cols != list(df.columns):
        if out is df:
            out = df.copy()
        out.columns = cols
    return out


def csv_safe_frame(df: Any) -> Any:
    """``df`` (a pandas DataFrame) with :func:`csv_text_cell` applied to every text cell and
    column name; the same object when nothing needs it (numeric columns are never touched).
    """
    cols = [str(c) for c in df.columns]
    new_cols = [csv_text_cell(c) for c in cols]
    out = df
    for j, col, text in _text_columns(df):
        hit = text.str[:1].isin(CSV_FORMULA_START).fillna(False).astype(bool)
        if not bool(hit.any()):
            continue
        # the few candidates only; a boolean mask combined, not assigned into (pandas 2.2
        # warns on setting values of another dtype into a bool column)
        numeric = text[hit].map(is_number).astype(bool)
        hit = hit & ~numeric.reindex(hit.index, fill_value=False).astype(bool)
        if not bool(hit.any()):
            continue
        if out is df:
            out = df.copy()
        out.isetitem(j, col.mask(hit, ("'" + text[hit]).astype(object)))
    if new_cols != cols:
        if out is df:
            out = df.copy()
        out.columns = new_cols
    return out


def has_carriage_return(df: Any) -> bool:
    """True when a text cell or column name of ``df`` holds a carriage return: Python's CSV
    writer, ending lines with ``\\n``, does not quote such a cell, and a reader would see a
    new row there."""
    if any("\r" in str(c) for c in df.columns):
        return True
    return any(bool(text.str.contains("\r", regex=False).fillna(False).any())
               for _, _, text in _text_columns(df))


def xlsx_text(text: str) -> str:
    """Text a worksheet cell can hold: its illegal control characters escaped (``\\x0b``)."""
    return _XLSX_ILLEGAL.sub(_hex, text)


#: matplotlib settings under which user text is drawn as written (no mathtext, no LaTeX).
PLAIN_FIGURE_TEXT = {"text.parse_math": False, "text.usetex": False}
