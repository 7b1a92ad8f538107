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

_JAPANESE = re.compile(r"[\u3040-\u30ff\u4e00-\u9fff\uff66-\uff9f]")
#: Control characters other than tab, line feed, vertical tab, form feed and carriage return.
_CONTROL = re.compile(r"[\x00-\x08\x0e-\x1f]")
_NUM_DOT = re.compile(r"^[+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?$")
_NUM_COMMA = re.compile(r"^[+-]?(?:\d+,?\d*|,\d+)(?:[eE][+-]?\d+)?$")
_THOUSANDS_DOT = re.compile(r"^[+-]?\d{1,3}(?:,\d{3})+(?:\.\d*)?$")
_THOUSANDS_COMMA = re.compile(r"^[+-]?\d{1,3}(?:\.\d{3})+(?:,\d*)?$")
_MISSING = {"", "nan", "na", "n/a", "-nan", "--"}

DELIMITERS = ("\t", ";", ",", " ")

#: Another data block counts as "of comparable size" (the import says which block it read
#: and which it ignored) when it has at least this fraction of the longest block's rows ...
COMPARABLE_BLOCK_FRACTION = 0.1
#: ... and at least this many rows.  A results or summary table beside the data block has a
#: row per specimen or per computed value, a handful to a few dozen rows against the curve's
#: thousands of samples (tests/fixtures/generic_two_blocks.csv: 10 rows beside 60; the real
#: vendor samples hold one block), so it stays unnamed; a curve cut in two by a repeated
#: header, a preconditioning record or a second test in the same file has hundreds of rows.
COMPARABLE_BLOCK_ROWS = 20


def decode(raw: bytes, path: Path | str, encoding: str | None = None) -> str:
    """Decode an export's bytes: BOM, then UTF-8, then Shift-JIS (if Japanese), then cp1252.

    Raises
    ------
    InputFileError
        For an empty file, a binary file, or an encoding that does not fit.
    """
    return decode_detected(raw, path, encoding)[0]


def decode_detected(raw: bytes, path: Path | str, encoding: str | None = None
                    ) -> tuple[str, str]:
    """:func:`decode`, also returning the encoding used (and how it was chosen)."""
    if not raw.strip():
        raise InputFileError(path, "the file is empty", "export the test data again")
    if encoding:
        try:
            return raw.decode(encoding), f"{encoding} (as asked)"
        except (UnicodeDecodeError, LookupError) as exc:
            raise InputFileError(
                path, f"cannot be decoded as {encoding} ({exc.__class__.__name__})",
                "set the right 'encoding' in the manifest or remove it to detect it",
            ) from None
    if raw.startswith(b"\xef\xbb\xbf"):
        text, enc = raw[3:].decode("utf-8", errors="replace"), "utf-8 (byte-order mark)"
    elif raw.startswith((b"\xff\xfe", b"\xfe\xff")):
        text, enc = raw.decode("utf-16", errors="replace"), "utf-16 (byte-order mark)"
    else:
        if b"\x00" in raw[:65536]:
            raise InputFileError(path, "is a binary file, not a text export",
                                 "export the curve as CSV or text from the testing software")
        try:
            text, enc = raw.decode("utf-8"), "utf-8"
        except UnicodeDecodeError:
            try:
                sj = raw.decode("shift_jis")
                if _JAPANESE.search(sj):
                    text, enc = sj, "shift_jis (not UTF-8; Japanese text decodes)"
                else:
                    text, enc = raw.decode("cp1252"), "cp1252 (not UTF-8)"
            except UnicodeDecodeError:
                try:
                    text, enc = raw.decode("cp1252"), "cp1252 (not UTF-8)"
                except UnicodeDecodeError:
                    text, enc = raw.decode("latin-1"), "latin-1 (not UTF-8 or cp1252)"
    sample = text[:65536]
    controls = len(_CONTROL.findall(sample))
    if controls > 0.01 * len(sample):
        raise InputFileError(path, "is a binary file, not a text export",
                             "export the curve as CSV or text from the testing software")
    return text, enc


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
    #: (first, stop) 0-based line ranges of every numeric block in the file, in file order
    blocks: list[tuple[int, int]] = field(default_factory=list)
    #: import notes, in words (e.g. another data block of comparable size was ignored)
    notes: list[str] = field(default_factory=list)


def _mostly_numeric(row: list[str]) -> bool:
    cells = [c for c in row if c != ""]
    if len(cells) < 2:
        return False
    n = sum(_is_num_any(c) or c.casefold() in _MISSING for c in cells)
    return n * 2 >= len(cells) and n >= 2 and _is_num_any(cells[0]) or n == len(cells)


_NUM_CELL = r'\s*"?[+-]?(?:\d+[.,]?\d*|[.,]\d+)(?:[eE][+-]?\d+)?"?\s*'


def _row_regex(delim: str) -> re.Pattern[str]:
    if delim == " ":
        return re.compile(rf"^\s*{_NUM_CELL}(?:\s+{_NUM_CELL})+$")
    d = re.escape(delim)
    return re.compile(rf"^{_NUM_CELL}(?:{d}{_NUM_CELL})+(?:{d}\s*)*$")


def _count_fields(line: str, delim: str) -> int:
    if delim == " ":
        return len(line.split())
    return len(line.rstrip().rstrip(delim).split(delim))


def _parse_block(body: list[str], delim: str, decimal: str, width: int, path: Path | str,
                 start: int) -> np.ndarray:
    """Parse the data block with pandas' C reader; report the first bad cell exactly."""
    import io

    import pandas as pd

    thousands = "," if decimal == "." and delim != "," else ("." if decimal == "," else None)
    try:
        df = pd.read_csv(io.StringIO("\n".join(body)), sep=r"\s+" if delim == " " else delim,
                         header=None, decimal=decimal, thousands=thousands, quotechar='"',
                         skipinitialspace=True, na_values=list(_MISSING), keep_default_na=True,
                         engine="c" if delim != " " else "python", dtype=str)
    except (pd.errors.ParserError, ValueError):
        df = None
    if df is not None:
        df = df.iloc[:, :width]
        try:
            vals = df.apply(lambda col: pd.to_numeric(
                col.str.replace(thousands or "\x00", "", regex=False).str.replace(
                    decimal, ".", regex=False) if decimal == "," or thousands else col,
                errors="raise")).to_numpy(float)
            if vals.shape == (len(body), width):
                return vals
        except (ValueError, TypeError):
            pass
    # slow path, to name the offending cell
    out = np.empty((len(body), width))
    for r, row in enumerate(_split(body, delim)):
        row = _trim(row)
        for c in range(width):
            v = to_float(row[c], decimal) if c < len(row) else float("nan")
            if v is None:
                raise InputFileError(path, f"cell '{row[c]}' is not a number",
                                     "fix or delete that row in the export",
                                     where=f"line {start + r + 1}, column {c + 1}")
            out[r, c] = v
    return out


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
        default the longest.  When no block is given and another block is of comparable
        size (:data:`COMPARABLE_BLOCK_FRACTION`, :data:`COMPARABLE_BLOCK_ROWS`), the
        table's ``notes`` say which block was read and which were ignored.
    delimiter, decimal : str, optional
        Override detection.
    """
    lines = text.splitlines()
    cands = (delimiter,) if delimiter else DELIMITERS
    # sniff the delimiter on a sample of lines (head plus an even spread)
    step = max(1, len(lines) // 300)
    sample_idx = sorted(set(range(min(len(lines), 200))) | set(range(0, len(lines), step)))
    sample = [lines[i] for i in sample_idx]
    best: tuple[int, str] | None = None
    for d in cands:
        rows_s = [_trim(r) for r in _split(sample, d)]
        score = sum(1 for r in rows_s if len(r) >= 2 and all(_is_num_any(c) for c in r))
        if best is None or score > best[0]:
            best = (score, d)
    assert best is not None
    score, delim = best
    if score == 0:
        raise InputFileError(path, "no block of numeric data with two or more columns was found",
                             "check that this is a force-elongation export (CSV or text)")
    fast = _row_regex(delim)
    # classify rows: a C-speed regex for clean numeric rows, cell checks for the rest
    is_num = np.zeros(len(lines), bool)
    width_of = np.zeros(len(lines), int)
    # a data row whose last cells are empty ("50.01,,": a channel missing for a moment) has
    # as many separators as the rows around it: it stays in their block (its empty cells
    # are missing values, dropped later with a note) instead of splitting the curve in two
    partial_width = np.zeros(len(lines), int)
    rows: dict[int, list[str]] = {}
    for i, ln in enumerate(lines):
        if fast.match(ln):
            is_num[i] = True
            width_of[i] = _count_fields(ln, delim)
        elif ln.strip():
            full = _split([ln], delim)[0]
            r = _trim(full)
            rows[i] = r
            if _mostly_numeric(r):
                is_num[i] = True
                width_of[i] = len(r)
            elif delim != " " and len(full) >= 2 and r and _is_num_any(r[0]) and all(
                    _is_num_any(c) or c.casefold() in _MISSING for c in r):
                partial_width[i] = len(full)
    def row_at(k: int) -> list[str]:
        if k not in rows:
            rows[k] = _trim(_split([lines[k]], delim)[0])
        return rows[k]

    blocks: list[tuple[int, int]] = []
    i = 0
    n_lines = len(lines)
    while i < n_lines:
        if is_num[i]:
            j = i + 1
            while j < n_lines and ((is_num[j] and width_of[j] == width_of[i])
                                   or partial_width[j] >= width_of[i] > 1):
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
    notes = [] if block is not None else _comparable_blocks_note(blocks, (start, stop))
    for k, nxt in ((start - 1, start - 2), (stop, stop + 1)):
        # a stray row between two numeric runs is a bad data row, not a header
        if 0 <= k < n_lines and 0 <= nxt < n_lines and is_num[nxt] and lines[k].strip():
            cells = row_at(k)
            if any(_is_num_any(c) for c in cells):
                bad = next((c for c in cells if not _is_num_any(c) and c.casefold()
                            not in _MISSING), cells[0])
                raise InputFileError(path, f"cell '{bad}' is not a number (or the row has "
                                     f"{len(cells)} fields where its neighbours have "
                                     f"{int(width_of[nxt])})", "fix or delete that row in "
                                     "the export", where=f"line {k + 1}")
    width = int(width_of[start])
    body_lines = lines[start:stop]
    if decimal is None:
        head = [c for r in _split(body_lines[:200], delim) for c in r]
        ncomma = sum(bool(re.match(r"^[+-]?\d*,\d+", c)) for c in head)
        ndot = sum(bool(re.match(r"^[+-]?\d*\.\d+", c)) for c in head)
        decimal = "," if delim != "," and ncomma > ndot else "."
    data = _parse_block(body_lines, delim, decimal, width, path, start)

    # header: a name row, optionally followed by a unit row
    def header_of(first: int, width: int) -> tuple[int, list[str], list[str]]:
        """The first line of a block's header, its names and units."""
        k = first - 1
        while k >= 0 and not row_at(k):
            k -= 1
        names = [""] * width
        units = [""] * width
        if k < 0 or is_num[k]:
            return first, names, units
        cand = row_at(k) + [""] * (width - len(row_at(k)))
        nonempty = [c for c in cand[:width] if c]
        if nonempty and all(is_unit(c) or re.fullmatch(r"[\(\[].*[\)\]]", c) for c in nonempty):
            units = [c for c in cand[:width]]
            k2 = k - 1
            while k2 >= 0 and not row_at(k2):
                k2 -= 1
            if k2 < 0:
                return k, names, units
            return k2, (row_at(k2) + [""] * width)[:width], units
        return k, cand[:width], units

    header_top, names, units = header_of(start, width)
    # metadata: the lines above the header, but not another data block or its header (a
    # curve split by a repeated header is data, not key = value pairs)
    other = np.zeros(header_top, bool)
    for b0, b1 in blocks:
        if b0 < header_top and (b0, b1) != (start, stop):
            other[header_of(b0, int(width_of[b0]))[0]:min(b1, header_top)] = True
    metadata: dict[str, str] = {}
    for kk in range(header_top):
        if other[kk]:
            continue
        row = row_at(kk)
        cells = [c for c in row if c != ""]
        if not cells:
            continue
        if len(cells) == 1 and delim != ";" and cells[0].count(";") >= 1:
            # a ';'-separated metadata line above a TAB/','-separated table (HBM logger)
            parts = [c.strip() for c in cells[0].split(";")]
            for j in range(0, len(parts) - 1, 2):
                if parts[j]:
                    metadata[parts[j].rstrip(":").strip()] = parts[j + 1]
            continue
        key = cells[0]
        if " : " in key:  # Bluehill: 'Text Inputs : Specimen label'
            key = key.split(" : ", 1)[1]
        elif ":" in key and len(cells) == 1:
            key, _, rest = key.partition(":")
            cells = [key, rest.strip()]
        value = cells[1] if len(cells) > 1 else ""
        if len(cells) > 2 and is_unit(cells[2]):  # 'Length,"18.5",mm'
            value = f"{value} {cells[2]}"
        metadata[key.strip().rstrip(":").strip()] = value
    return Table(names=[n.strip() for n in names], units=[u.strip() for u in units], data=data,
                 metadata=metadata, delimiter=delim, decimal=decimal,
                 first_data_line=start + 1, n_blocks=len(blocks), blocks=blocks,
                 notes=notes)


def _comparable_blocks_note(blocks: list[tuple[int, int]], chosen: tuple[int, int]
                            ) -> list[str]:
    """A note when blocks other than the longest (``chosen``) are of comparable size.

    Comparable: :data:`COMPARABLE_BLOCK_FRACTION` of the longest block's rows and at least
    :data:`COMPARABLE_BLOCK_ROWS` rows; smaller blocks (a results table) are not named.
    """
    longest = chosen[1] - chosen[0]
    least = max(COMPARABLE_BLOCK_ROWS, COMPARABLE_BLOCK_FRACTION * longest)
    comparable = [i for i, (b0, b1) in enumerate(blocks) if b1 - b0 >= least]
    if len(comparable) < 2:
        return []
    read = blocks.index(chosen) + 1
    ignored = [i + 1 for i in comparable if i + 1 != read]
    sizes = "; ".join(f"block {i + 1}: lines {blocks[i][0] + 1}–{blocks[i][1]}, "
                      f"{blocks[i][1] - blocks[i][0]} rows" for i in comparable)
    of = (f"{len(comparable)} data blocks of comparable size" if len(comparable) == len(blocks)
          else f"{len(blocks)} data blocks, {len(comparable)} of comparable size")
    return [f"the file holds {of} ({sizes}); read block {read} (the longest), ignored block"
            f"{'s' if len(ignored) > 1 else ''} {', '.join(map(str, ignored))}: if the test is "
            "split over them, join them into one block (delete the repeated header lines) or "
            f"split the file; [import] block = {ignored[0]} in the manifest reads block "
            f"{ignored[0]} of every curve"]
