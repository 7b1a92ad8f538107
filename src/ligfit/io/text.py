"""Finding the data table of a delimited testing-machine export.

Real exports put a metadata block, a name row and sometimes a unit row before the
numbers; they use ``,``, ``;``, TAB or spaces between fields and decimal points or
commas.  :func:`find_table` turns such a text into a :class:`Table` of floats plus the
header and metadata, without being told the layout, in steps that each do one job:
sniff the separator, classify every line (numeric or not, and its field count), group
numeric lines into blocks, choose the block, read its header rows above it, and read the
lines above the header as ``key = value`` metadata.

Decoding bytes to text is :mod:`ligfit.io.decoding` (:func:`decode`, :func:`decode_detected`
and :func:`mojibake_hint` are re-exported here, where they always were); splitting rows
into cells and cells into numbers is :mod:`ligfit.io.tokens`.

The module is one concept, finding the table (a little over 500 lines): its steps feed
each other in order and share two private records (:class:`_Lines`, :class:`_LineKinds`).
"""

from __future__ import annotations

import re
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import NamedTuple

import numpy as np

from ..core.errors import InputFileError
from .decoding import (
    CJK_WORDS,
    CONTROL,
    LEGACY_ENCODINGS,
    decode,
    decode_detected,
    mojibake_hint,
)
from .tokens import (
    MISSING,
    count_fields,
    detect_decimal,
    is_number,
    is_unit_row,
    mostly_numeric,
    parse_block,
    row_regex,
    split_rows,
    to_float,
    trim,
)
from .units import is_unit

__all__ = ["CJK_WORDS", "COMPARABLE_BLOCK_FRACTION", "COMPARABLE_BLOCK_ROWS", "DELIMITERS",
           "LEGACY_ENCODINGS", "SIDE_ROWS", "Table", "decode", "decode_detected",
           "detect_decimal", "find_table", "is_unit_row", "mojibake_hint", "to_float"]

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
#: at most this many rows at the top of a data block may carry extra cells beside it
#: (geometry typed into the first data row: ``0,0,0.1,,5.2,1.3,25``)
SIDE_ROWS = 5
_SEP_LINE = re.compile(r'^\ufeff?\s*"?sep=(.)"?\s*$', re.I)

#: a block of lines, ``(first, stop)``: 0-based, ``stop`` excluded
Block = tuple[int, int]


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


def _strip_controls(text: str) -> tuple[str, list[str]]:
    """Remove NUL and other control bytes (not TAB/CR/LF/FF/VT), with a note naming them."""
    first = CONTROL.search(text)
    if first is None:
        return text, []
    n = len(CONTROL.findall(text))
    line = text.count("\n", 0, first.start()) + 1
    ch = text[first.start()]
    kinds = "NUL" if ch == "\x00" else f"control (U+{ord(ch):04X})"
    return CONTROL.sub("", text), [
        f"{n} NUL/control byte{'s' if n > 1 else ''} removed from the text (the first, a "
        f"{kinds} byte, on line {line}): a text export with stray bytes, read as text"]


@dataclass
class _Lines:
    """The lines of an export and their cells, tokenised once and on demand."""

    lines: list[str]
    delim: str
    cells: dict[int, list[str]] = field(default_factory=dict)

    def row(self, k: int) -> list[str]:
        """The cells of line ``k`` (0-based), trailing empty cells trimmed."""
        if k not in self.cells:
            self.cells[k] = trim(split_rows([self.lines[k]], self.delim)[0])
        return self.cells[k]


@dataclass(frozen=True)
class _LineKinds:
    """What each line of an export is, as arrays over the lines.

    Attributes
    ----------
    numeric : ndarray of bool
        A data row (every cell, or most with a number first, a number).
    width : ndarray of int
        Fields of a data row (0 for other lines).
    partial : ndarray of int
        Fields of a row whose last cells are empty (``"50.01,,"``, a channel missing for a
        moment): it stays in the block around it (0 for other lines).
    """

    numeric: np.ndarray
    width: np.ndarray
    partial: np.ndarray


class _Header(NamedTuple):
    """A block's header: its first line, the names and units, and their lines (-1: none)."""

    top: int
    names: list[str]
    units: list[str]
    name_line: int
    unit_line: int


def _declared_separator(lines: list[str], delimiter: str | None
                        ) -> tuple[str | None, list[str]]:
    """The separator declared by an Excel first line ``sep=;``, and a note saying so.

    The declaring line is blanked in ``lines`` (it is no header).  An explicit
    ``delimiter`` wins and the first line is left alone.
    """
    if lines and delimiter is None and (m := _SEP_LINE.match(lines[0])):
        note = f"separator '{m.group(1)}' declared in the first line ({lines[0].strip()})"
        lines[0] = ""
        return m.group(1), [note]
    return delimiter, []


def _sniff_delimiter(lines: list[str], candidates: tuple[str, ...], path: Path | str) -> str:
    """The candidate separator that splits most sampled lines into two or more numbers.

    The sample is the first 200 lines plus an even spread of about 300 more; a tie keeps
    the earlier candidate (:data:`DELIMITERS` order).

    Raises
    ------
    InputFileError
        When no candidate gives a single numeric row of two or more fields.
    """
    step = max(1, len(lines) // 300)
    sample_idx = sorted(set(range(min(len(lines), 200))) | set(range(0, len(lines), step)))
    sample = [lines[i] for i in sample_idx]
    best: tuple[int, str] | None = None
    for d in candidates:
        rows_s = [trim(r) for r in split_rows(sample, d)]
        score = sum(1 for r in rows_s if len(r) >= 2 and all(is_number(c) for c in r))
        if best is None or score > best[0]:
            best = (score, d)
    assert best is not None
    score, delim = best
    if score == 0:
        raise InputFileError(path, "no block of numeric data with two or more columns was found",
                             "check that this is a force-elongation export (CSV or text)")
    return delim


def _classify_lines(doc: _Lines) -> _LineKinds:
    """Judge every line: a C-speed pattern for clean numeric rows, cell checks for the rest.

    The cells of the lines checked cell by cell are kept in ``doc`` (no second split).
    """
    lines, delim = doc.lines, doc.delim
    fast = row_regex(delim)
    numeric = np.zeros(len(lines), bool)
    width = np.zeros(len(lines), int)
    # a data row whose last cells are empty ("50.01,,": a channel missing for a moment) has
    # as many separators as the rows around it: it stays in their block (its empty cells
    # are missing values, dropped later with a note) instead of splitting the curve in two
    partial = np.zeros(len(lines), int)
    for i, ln in enumerate(lines):
        if fast.match(ln):
            numeric[i] = True
            width[i] = count_fields(ln, delim)
        elif ln.strip():
            full = split_rows([ln], delim)[0]
            r = trim(full)
            doc.cells[i] = r
            if mostly_numeric(r):
                numeric[i] = True
                width[i] = len(r)
            elif delim != " " and len(full) >= 2 and r and is_number(r[0]) and all(
                    is_number(c) or c.casefold() in MISSING for c in r):
                partial[i] = len(full)
    return _LineKinds(numeric, width, partial)


def _numeric_runs(kinds: _LineKinds) -> list[Block]:
    """Runs of consecutive data rows of one field count (a partial row joins the run)."""
    runs: list[Block] = []
    numeric, width, partial = kinds.numeric, kinds.width, kinds.partial
    i = 0
    n_lines = len(numeric)
    while i < n_lines:
        if numeric[i]:
            j = i + 1
            while j < n_lines and ((numeric[j] and width[j] == width[i])
                                   or partial[j] >= width[i] > 1):
                j += 1
            runs.append((i, j))
            i = j
        else:
            i += 1
    return runs


def _join_side_rows(runs: list[Block], kinds: _LineKinds, doc: _Lines
                    ) -> tuple[list[Block], dict[Block, int], dict[Block, Block]]:
    """Join a few wider rows on top of a run to it: data rows with cells beside the table.

    A run of at most :data:`SIDE_ROWS` rows right above a longer run, wider than it and
    numeric over the longer run's width, is that run's first rows (geometry typed beside
    the first data row), not a block of its own.

    Returns
    -------
    blocks : list of (int, int)
        The runs after joining, in file order.
    width : dict
        Each block's field count (the longer run's).
    side : dict
        Block -> its side rows ``(first, stop)``, for blocks that have them.
    """
    bwidth = {b: int(kinds.width[b[0]]) for b in runs}
    side: dict[Block, Block] = {}
    merged: list[Block] = []
    for b in runs:
        w = bwidth[b]
        if merged and merged[-1][1] == b[0] and b[1] - b[0] >= 2 and w >= 2:
            top = merged[-1]
            if (bwidth[top] > w and top[1] - top[0] <= SIDE_ROWS and top not in side
                    and all(all(is_number(c) or c.casefold() in MISSING
                                for c in (doc.row(k) + [""] * w)[:w])
                            for k in range(*top))):
                nb = (top[0], b[1])
                merged[-1] = nb
                bwidth[nb] = w
                side[nb] = top
                continue
        merged.append(b)
    return merged, bwidth, side


def _choose_block(blocks: list[Block], block: int | None, path: Path | str) -> Block:
    """The block asked for (1-based ``block``), else the longest (the first on a tie).

    Raises
    ------
    InputFileError
        When ``block`` is not between 1 and the number of blocks.
    """
    if block is None:
        return max(blocks, key=lambda b: b[1] - b[0])
    if not 1 <= block <= len(blocks):
        raise InputFileError(path, f"data block {block} was asked for but the file has "
                             f"{len(blocks)}", f"set 'block' between 1 and {len(blocks)}")
    return blocks[block - 1]


def _refuse_stray_rows(doc: _Lines, kinds: _LineKinds, chosen: Block, path: Path | str
                       ) -> None:
    """Refuse a bad data row: a row with a number between two numeric runs is no header.

    Raises
    ------
    InputFileError
        Naming the line, its first cell that is not a number and its field count.
    """
    start, stop = chosen
    n_lines = len(doc.lines)
    for k, nxt in ((start - 1, start - 2), (stop, stop + 1)):
        if 0 <= k < n_lines and 0 <= nxt < n_lines and kinds.numeric[nxt] \
                and doc.lines[k].strip():
            cells = doc.row(k)
            if any(is_number(c) for c in cells):
                bad = next((c for c in cells if not is_number(c) and c.casefold()
                            not in MISSING), cells[0])
                raise InputFileError(path, f"cell '{bad}' is not a number (or the row has "
                                     f"{len(cells)} fields where its neighbours have "
                                     f"{int(kinds.width[nxt])})", "fix or delete that row in "
                                     "the export", where=f"line {k + 1}")


def _block_decimal(body: list[str], delim: str, width: int) -> tuple[str, list[str]]:
    """The decimal mark of a block, judged on its first 200 rows, and a note when a comma
    in a comma-separated file is read as a decimal comma."""
    head_cells = [c for r in split_rows(body[:200], delim) for c in r[:width]]
    decimal = detect_decimal(head_cells, delim)
    example = next((c for c in head_cells if "," in c and "." not in c), "")
    if decimal == "," and delim == "," and example:
        return decimal, [f"quoted cells with a comma and no point (e.g. '{example}') in a "
                         "comma-separated file are read with a decimal comma; if the comma "
                         "is a thousands separator, set [import] decimal = \".\""]
    return decimal, []


def _above(doc: _Lines, k: int) -> int:
    """The nearest line at or above ``k`` that has a cell (-1 when there is none)."""
    while k >= 0 and not doc.row(k):
        k -= 1
    return k


def _header_of(doc: _Lines, numeric: np.ndarray, first: int, width: int) -> _Header:
    """The header of the block starting at line ``first``: a name row, optionally followed
    by a unit row (:func:`is_unit_row`), padded or cut to ``width`` cells."""
    names = [""] * width
    units = [""] * width
    k = _above(doc, first - 1)
    if k < 0 or numeric[k]:
        return _Header(first, names, units, -1, -1)
    cand = doc.row(k) + [""] * (width - len(doc.row(k)))
    if not is_unit_row(cand):
        return _Header(k, cand[:width], units, k, -1)
    units = list(cand[:width])
    k2 = _above(doc, k - 1)
    if k2 < 0 or numeric[k2]:
        return _Header(k, names, units, -1, k)
    return _Header(k2, (doc.row(k2) + [""] * width)[:width], units, k2, k)


def _other_blocks(doc: _Lines, numeric: np.ndarray, blocks: list[Block],
                  width: dict[Block, int], chosen: Block, header_top: int) -> np.ndarray:
    """Lines above the header that belong to another data block or its header.

    A curve split by a repeated header is data, not ``key = value`` pairs.
    """
    other = np.zeros(header_top, bool)
    for b0, b1 in blocks:
        if b0 < header_top and (b0, b1) != chosen:
            other[_header_of(doc, numeric, b0, width[(b0, b1)]).top:min(b1, header_top)] = True
    return other


def _metadata_pairs(cells: list[str], delim: str) -> list[tuple[str, str]]:
    """The ``(key, value)`` pairs of one metadata line's non-empty cells.

    ``key,value[,unit]`` (a unit cell is appended to the value: ``'Length,"18.5",mm'``),
    Bluehill's ``Text Inputs : Specimen label,value``, ``key: value`` in one cell, and a
    ``;``-separated line above a TAB- or ``,``-separated table (HBM logger:
    ``key;value;key;value``).
    """
    if len(cells) == 1 and delim != ";" and cells[0].count(";") >= 1:
        parts = [c.strip() for c in cells[0].split(";")]
        return [(parts[j].rstrip(":").strip(), parts[j + 1])
                for j in range(0, len(parts) - 1, 2) if parts[j]]
    key = cells[0]
    if " : " in key:  # Bluehill: 'Text Inputs : Specimen label'
        key = key.split(" : ", 1)[1]
    elif ":" in key and len(cells) == 1:
        key, _, rest = key.partition(":")
        cells = [key, rest.strip()]
    value = cells[1] if len(cells) > 1 else ""
    if len(cells) > 2 and is_unit(cells[2]):  # 'Length,"18.5",mm'
        value = f"{value} {cells[2]}"
    return [(key.strip().rstrip(":").strip(), value)]


def _metadata(doc: _Lines, header_top: int, skip: np.ndarray) -> dict[str, str]:
    """``key -> value`` of the lines above the header, except those in ``skip``; a later
    line with the same key wins."""
    metadata: dict[str, str] = {}
    for k in range(header_top):
        if skip[k]:
            continue
        cells = [c for c in doc.row(k) if c != ""]
        if cells:
            metadata.update(_metadata_pairs(cells, doc.delim))
    return metadata


def find_table(text: str, path: Path | str, block: int | None = None,
               delimiter: str | None = None, decimal: str | None = None) -> Table:
    """Find the numeric data block of an export and its header rows.

    Rows are tokenised with one CSV-aware tokenizer (quotes, so a thousands separator
    inside a quoted cell is not a field separator) before fields are counted; the table is
    the longest run of numeric rows of one field count, the unit row and the name row are
    the text rows just above it (a unit row is recognised by its cells, see
    :func:`is_unit_row`).  Up to :data:`SIDE_ROWS` first rows with extra cells beside the
    table (geometry typed into the first data row) join the block; their extra cells that
    hold one value each become metadata named by the name row.  NUL and control bytes are
    removed with a note.  A first line ``sep=;`` (Excel) declares the separator.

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
    text, notes = _strip_controls(text)
    lines = text.splitlines()
    delimiter, sep_notes = _declared_separator(lines, delimiter)
    notes += sep_notes
    delim = _sniff_delimiter(lines, (delimiter,) if delimiter else DELIMITERS, path)
    doc = _Lines(lines, delim)
    kinds = _classify_lines(doc)
    merged, bwidth, side = _join_side_rows(_numeric_runs(kinds), kinds, doc)
    blocks = [b for b in merged if b[1] - b[0] >= 2] or merged
    chosen = _choose_block(blocks, block, path)
    if block is None:
        notes += _comparable_blocks_note(blocks, chosen)
    start, stop = chosen
    width = bwidth[chosen]
    _refuse_stray_rows(doc, kinds, chosen, path)
    body_lines = lines[start:stop]
    if decimal is None:
        decimal, decimal_notes = _block_decimal(body_lines, delim, width)
        notes += decimal_notes
    data = parse_block(body_lines, delim, decimal, width, path, start)
    header = _header_of(doc, kinds.numeric, start, width)
    other = _other_blocks(doc, kinds.numeric, blocks, bwidth, chosen, header.top)
    metadata = _metadata(doc, header.top, other)
    if chosen in side:
        notes += _side_cells(side[chosen], width, doc.row, header.name_line, header.unit_line,
                             metadata)
    return Table(names=[n.strip() for n in header.names],
                 units=[u.strip() for u in header.units], data=data, metadata=metadata,
                 delimiter=delim, decimal=decimal, first_data_line=start + 1,
                 n_blocks=len(blocks), blocks=blocks, notes=notes)


def _side_cells(rows: tuple[int, int], width: int, row_at: Callable[[int], list[str]],
                name_line: int, unit_line: int, metadata: dict[str, str]) -> list[str]:
    """Cells beside the table in its first rows: metadata when a column holds one value.

    Adds ``name: value [unit]`` to ``metadata`` (the name from the name row, the unit from
    the unit row) and returns the notes saying what was read and what was ignored.
    """
    names = row_at(name_line) if name_line >= 0 else []
    units = row_at(unit_line) if unit_line >= 0 else []
    span = max(len(row_at(k)) for k in range(*rows))
    read, ignored = [], []
    for c in range(width, span):
        vals = [row_at(k)[c] for k in range(*rows) if c < len(row_at(k)) and row_at(k)[c]]
        if not vals:
            continue
        name = names[c] if c < len(names) else ""
        unit = units[c] if c < len(units) else ""
        if len(vals) == 1 and name:
            metadata[name] = f"{vals[0]} {unit.strip('()[] ')}".strip() if unit else vals[0]
            read.append(f"{name} = {metadata[name]}")
        else:
            ignored.append(f"column {c + 1}" + (f" '{name}'" if name else ""))
    out = []
    if read:
        out.append(f"cells beside the table in its first row{'s' if rows[1] - rows[0] > 1 else ''}"
                   f" read as metadata, not channels: {'; '.join(read)}")
    if ignored:
        out.append(f"cells beside the table ignored ({', '.join(ignored)}: not one value with "
                   "a name)")
    return out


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
