"""Decoding and table discovery for delimited testing-machine exports.

Real exports put a metadata block, a name row and sometimes a unit row before the
numbers; they use ``,``, ``;``, TAB or spaces between fields, decimal points or
commas, and UTF-8, cp1252 or Shift-JIS.  :func:`decode` and :func:`find_table`
turn such a file into a :class:`Table` of floats plus the header and metadata,
without being told the layout.
"""

from __future__ import annotations

import csv
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import InputFileError
from .units import is_unit

_JAPANESE = re.compile(r"[\u3040-\u30ff\u4e00-\u9fff]")
_NUM_DOT = re.compile(r"^[+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?$")
_NUM_COMMA = re.compile(r"^[+-]?(?:\d+,?\d*|,\d+)(?:[eE][+-]?\d+)?$")
_THOUSANDS_DOT = re.compile(r"^[+-]?\d{1,3}(?:,\d{3})+(?:\.\d*)?$")
_THOUSANDS_COMMA = re.compile(r"^[+-]?\d{1,3}(?:\.\d{3})+(?:,\d*)?$")
_MISSING = {"", "nan", "na", "n/a", "-nan", "--"}

DELIMITERS = ("\t", ";", ",", " ")


def decode(raw: bytes, path: Path | str, encoding: str | None = None) -> str:
    """Decode an export's bytes: BOM, then UTF-8, then Shift-JIS (if Japanese), then cp1252.

    Raises
    ------
    InputFileError
        For an empty file, a binary file, or an encoding that does not fit.
    """
    if not raw.strip():
        raise InputFileError(path, "the file is empty", "export the test data again")
    if encoding:
        try:
            return raw.decode(encoding)
        except (UnicodeDecodeError, LookupError) as exc:
            raise InputFileError(
                path, f"cannot be decoded as {encoding} ({exc.__class__.__name__})",
                "set the right 'encoding' in the manifest or remove it to detect it",
            ) from None
    if raw.startswith(b"\xef\xbb\xbf"):
        text = raw[3:].decode("utf-8", errors="replace")
    elif raw.startswith((b"\xff\xfe", b"\xfe\xff")):
        text = raw.decode("utf-16", errors="replace")
    else:
        if b"\x00" in raw[:65536]:
            raise InputFileError(path, "is a binary file, not a text export",
                                 "export the curve as CSV or text from the testing software")
        try:
            text = raw.decode("utf-8")
        except UnicodeDecodeError:
            try:
                sj = raw.decode("shift_jis")
                text = sj if _JAPANESE.search(sj) else raw.decode("cp1252")
            except UnicodeDecodeError:
                try:
                    text = raw.decode("cp1252")
                except UnicodeDecodeError:
                    text = raw.decode("latin-1")
    sample = text[:65536]
    controls = sum(1 for c in sample if ord(c) < 32 and c not in "\t\r\n\f\v")
    if controls > 0.01 * len(sample):
        raise InputFileError(path, "is a binary file, not a text export",
                             "export the curve as CSV or text from the testing software")
    return text


def _split(lines: list[str], delim: str) -> list[list[str]]:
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


def _trim(row: list[str]) -> list[str]:
    end = len(row)
    while end > 0 and row[end - 1] == "":
        end -= 1
    return row[:end]


def to_float(cell: str, decimal: str) -> float | None:
    """Parse one cell; ``None`` if it is not a number, ``nan`` for a missing value."""
    c = cell.strip().strip('"').replace("\u00a0", "").replace(" ", "")
    if c.casefold() in _MISSING:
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


def _is_num_any(c: str) -> bool:
    c = c.strip().strip('"').replace(" ", "")
    return bool(c) and bool(_NUM_DOT.match(c) or _NUM_COMMA.match(c)
                            or _THOUSANDS_DOT.match(c))


@dataclass
class Table:
    """A numeric data block with its header, as found in a text export."""

    names: list[str]
    units: list[str]
    data: np.ndarray
    metadata: dict[str, str] = field(default_factory=dict)
    delimiter: str = ","
    decimal: str = "."
    first_data_line: int = 0
    n_blocks: int = 1


def _mostly_numeric(row: list[str]) -> bool:
    cells = [c for c in row if c != ""]
    if len(cells) < 2:
        return False
    n = sum(_is_num_any(c) or c.casefold() in _MISSING for c in cells)
    return n * 2 >= len(cells) and n >= 2 and _is_num_any(cells[0]) or n == len(cells)


def find_table(text: str, path: Path | str, block: int | None = None,
               delimiter: str | None = None, decimal: str | None = None) -> Table:
    """Find the numeric data block of an export and its header rows.

    Parameters
    ----------
    text : str
        Decoded file contents.
    path : path-like
        For error messages only.
    block : int, optional
        1-based index of the data block to use when the file holds several;
        default the longest.
    delimiter, decimal : str, optional
        Override detection.
    """
    lines = text.splitlines()
    cands = (delimiter,) if delimiter else DELIMITERS
    best: tuple[int, str, list[list[str]]] | None = None
    for d in cands:
        rows = [_trim(r) for r in _split(lines, d)]
        score = sum(1 for r in rows if len(r) >= 2 and all(_is_num_any(c) for c in r))
        if best is None or score > best[0]:
            best = (score, d, rows)
    assert best is not None
    score, delim, rows = best
    if score == 0:
        raise InputFileError(path, "no block of numeric data with two or more columns was found",
                             "check that this is a force-elongation export (CSV or text)")
    # blocks: runs of mostly-numeric rows of equal width
    blocks: list[tuple[int, int]] = []
    i = 0
    while i < len(rows):
        if _mostly_numeric(rows[i]):
            j = i + 1
            width = len(rows[i])
            while j < len(rows) and _mostly_numeric(rows[j]) and len(rows[j]) == width:
                j += 1
            blocks.append((i, j))
            i = j
        else:
            i += 1
    blocks = [b for b in blocks if b[1] - b[0] >= 2] or blocks
    if block is not None:
        if not 1 <= block <= len(blocks):
            raise InputFileError(path, f"data block {block} was asked for but the file has "
                                 f"{len(blocks)}", f"set 'block' between 1 and {len(blocks)}")
        start, stop = blocks[block - 1]
    else:
        start, stop = max(blocks, key=lambda b: b[1] - b[0])
    width = len(rows[start])
    body = rows[start:stop]
    if decimal is None:
        ncomma = sum(bool(re.match(r"^[+-]?\d*,\d+", c)) for r in body[:200] for c in r)
        ndot = sum(bool(re.match(r"^[+-]?\d*\.\d+", c)) for r in body[:200] for c in r)
        decimal = "," if delim != "," and ncomma > ndot else "."
    data = np.empty((len(body), width))
    for r, row in enumerate(body):
        for c in range(width):
            v = to_float(row[c], decimal) if c < len(row) else float("nan")
            if v is None:
                raise InputFileError(
                    path, f"cell '{row[c]}' is not a number",
                    "fix or delete that row in the export", where=f"line {start + r + 1}, "
                    f"column {c + 1}")
            data[r, c] = v
    # header: a name row, optionally followed by a unit row
    k = start - 1
    while k >= 0 and not rows[k]:
        k -= 1
    names = [""] * width
    units = [""] * width
    header_top = start
    if k >= 0 and not _mostly_numeric(rows[k]):
        cand = rows[k] + [""] * (width - len(rows[k]))
        nonempty = [c for c in cand[:width] if c]
        if nonempty and all(is_unit(c) or re.fullmatch(r"[\(\[].*[\)\]]", c) for c in nonempty):
            units = [c for c in cand[:width]]
            k2 = k - 1
            while k2 >= 0 and not rows[k2]:
                k2 -= 1
            if k2 >= 0:
                names = (rows[k2] + [""] * width)[:width]
                header_top = k2
            else:
                header_top = k
        else:
            names = cand[:width]
            header_top = k
    metadata: dict[str, str] = {}
    for row in rows[:header_top]:
        cells = [c for c in row if c != ""]
        if not cells:
            continue
        key = cells[0]
        if " : " in key:  # Bluehill: 'Text Inputs : Specimen label'
            key = key.split(" : ", 1)[1]
        elif ":" in key and len(cells) == 1:
            key, _, rest = key.partition(":")
            cells = [key, rest.strip()]
        metadata[key.strip().rstrip(":")] = cells[1] if len(cells) > 1 else ""
    return Table(names=[n.strip() for n in names], units=[u.strip() for u in units], data=data,
                 metadata=metadata, delimiter=delim, decimal=decimal,
                 first_data_line=start + 1, n_blocks=len(blocks))
