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
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    import pandas as pd

from ..errors import InputFileError
from .units import is_unit, nfkc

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
    """:func:`decode`, also returning the encoding used (and how it was chosen).

    Detection: a byte-order mark (UTF-8, UTF-16), UTF-16 without one (every other byte
    NUL), strict UTF-8, then the candidates of :data:`LEGACY_ENCODINGS` (Shift-JIS,
    GB18030, cp949, cp1252) judged by :func:`_plausibility`; latin-1 as the last resort.
    NUL and other control bytes up to 1 % of the text are kept here (the table finder
    removes them with a note); more is a binary file.
    """
    if not raw.strip():
        raise InputFileError(path, "the file is empty", "export the test data again")
    if encoding:
        try:
            return raw.decode(encoding), f"{encoding} (as asked)"
        except (UnicodeDecodeError, LookupError) as exc:
            raise InputFileError(
                path, f"cannot be decoded as {encoding} ({exc.__class__.__name__})",
                "set the right [import] encoding in the manifest (or --encoding) or remove "
                "it to detect it",
            ) from None
    if raw.startswith(b"\xef\xbb\xbf"):
        text, enc = raw[3:].decode("utf-8", errors="replace"), "utf-8 (byte-order mark)"
    elif raw.startswith((b"\xff\xfe", b"\xfe\xff")):
        text, enc = raw.decode("utf-16", errors="replace"), "utf-16 (byte-order mark)"
    elif (bom_less := _utf16_without_bom(raw)) is not None:
        text, enc = raw.decode(bom_less, errors="replace"), f"{bom_less} (no byte-order mark)"
    else:
        try:
            text, enc = raw.decode("utf-8"), "utf-8"
        except UnicodeDecodeError:
            text, enc = _decode_legacy(raw)
    sample = text[:65536]
    controls = len(_CONTROL.findall(sample))
    if controls > 0.01 * len(sample):
        raise InputFileError(path, "is a binary file, not a text export",
                             "export the curve as CSV or text from the testing software")
    return text, enc


#: Legacy (non-UTF) encodings tried when a file is not UTF-8, in order of preference on a tie.
LEGACY_ENCODINGS = ("shift_jis", "gb18030", "cp949", "cp1252")
#: Channel names and units whose presence in a decoding is strong evidence for it
#: (Japanese, Chinese and Korean exports), after NFKC normalisation.
CJK_WORDS = ("試験力", "荷重", "ストローク", "変位", "時間", "経過時間", "ひずみ", "応力", "伸び",
             "时间", "位移", "变形", "负荷", "应变", "应力", "试验力", "伸长", "力",
             "시간", "변위", "하중", "응력", "변형률", "秒")
_HAN = re.compile(r"[\u4e00-\u9fff]")
_KANA = re.compile(r"[\u3040-\u30ff]")
_HALF_KANA = re.compile(r"[\uff66-\uff9f]")
_HANGUL = re.compile(r"[\uac00-\ud7a3]")
_HALF_KANA_WORD = re.compile(r"[\uff66-\uff9f]{2,}")
#: symbols of Western exports that stand alone (``± 0.5``, ``23 °C``)
_WESTERN_SYMBOLS = frozenset("°±µ²³·×÷§")
_ENC_NAMES = {"shift_jis": "shift_jis (Japanese)", "gb18030": "gb18030 (Chinese, GBK)",
              "cp949": "cp949 (Korean)", "cp1252": "cp1252 (Western European)"}


def _utf16_without_bom(raw: bytes) -> str | None:
    """``utf-16-le``/``-be`` when nearly every other byte of the head is NUL, else None."""
    head = raw[:4096]
    if len(head) < 8:
        return None
    even, odd = head[0::2], head[1::2]
    if odd.count(0) > 0.6 * len(odd) and even.count(0) < 0.1 * len(even):
        return "utf-16-le"
    if even.count(0) > 0.6 * len(even) and odd.count(0) < 0.1 * len(odd):
        return "utf-16-be"
    return None


def _plausibility(text: str, encoding: str) -> float:
    """How much ``text`` looks like real text in ``encoding`` (0 .. 1).

    Mojibake mixes scripts inside one word: a Chinese character between Latin letters
    (cp1252 ``Prüfzeit`` read as GB18030), half-width katakana beside kanji (GBK read as
    Shift-JIS), accented capitals and symbols with no Latin letter beside them (GBK read as
    cp1252, ``Ê±¼ä``).  The score is the fraction of non-ASCII characters that sit in a
    word of one script (CJK decodings), or next to an ASCII letter (cp1252; a symbol such as
    ``°`` or ``±`` between ASCII characters).
    """
    chars = [(i, ch) for i, ch in enumerate(text[:65536]) if ord(ch) > 127]
    if not chars:
        return 1.0
    good = 0
    for i, ch in chars:
        left = text[i - 1] if i > 0 else " "
        right = text[i + 1] if i + 1 < len(text) else " "
        if encoding == "cp1252":
            if ch in _WESTERN_SYMBOLS:  # '± 0.5', '23 °C', 'µm': not beside other bytes
                good += left.isascii() and right.isascii()
            else:  # a letter of a word: 'Prüfzeit', 'Länge'
                good += (left.isascii() and left.isalpha()) or (right.isascii()
                                                                and right.isalpha())
        else:
            latin = (left.isascii() and left.isalpha()) or (right.isascii() and right.isalpha())
            mixed = bool(_HALF_KANA.match(ch)) and bool(
                _HAN.match(left) or _HAN.match(right)) or bool(_HAN.match(ch)) and bool(
                _HALF_KANA.match(left) or _HALF_KANA.match(right))
            good += not latin and not mixed and not 0x80 <= ord(ch) < 0x100
    return good / len(chars)


def _decode_legacy(raw: bytes) -> tuple[str, str]:
    """Pick the legacy encoding of a non-UTF-8 export (see :func:`decode_detected`).

    The choice is made on the head of the file (256 kB, cut at a line end); the whole file
    is then decoded once with it (or, should a later byte not fit, the next that does).
    """
    head = raw[:262144]
    if len(raw) > len(head) and b"\n" in head:
        head = head[:head.rindex(b"\n") + 1]
    text, enc, name = _choose_legacy(head)
    if len(head) == len(raw):
        return text, name
    order = [enc, *(e for e in LEGACY_ENCODINGS if e != enc), "latin-1"]
    for e in order:
        try:
            full = raw.decode(e)
        except UnicodeDecodeError:
            continue
        return full, name if e == enc else f"{e} (not UTF-8; {enc} fits the head only)"
    return raw.decode("latin-1"), "latin-1 (not UTF-8 or cp1252)"  # pragma: no cover


def _choose_legacy(raw: bytes) -> tuple[str, str, str]:
    """(text, codec, description) of the best legacy decoding of ``raw``."""
    decoded: dict[str, str] = {}
    for enc in LEGACY_ENCODINGS:
        try:
            decoded[enc] = raw.decode(enc)
        except UnicodeDecodeError:
            continue
    if not decoded:
        return raw.decode("latin-1"), "latin-1", "latin-1 (not UTF-8 or cp1252)"
    words = {e: sum(nfkc(t[:65536]).count(w) for w in CJK_WORDS) for e, t in decoded.items()
             if e != "cp1252"}
    if words and max(words.values()) > 0:
        best = max(words, key=lambda e: (words[e], _plausibility(decoded[e], e)))
        return (decoded[best], best,
                f"{_ENC_NAMES[best]}, not UTF-8: its channel names decode")
    score = {e: _plausibility(t, e) for e, t in decoded.items()}
    if "cp1252" in score and score["cp1252"] >= 0.5:
        return decoded["cp1252"], "cp1252", "cp1252 (not UTF-8)"
    cjk = [e for e in ("shift_jis", "gb18030") if e in score and score[e] >= 0.8 and (
        _KANA.search(decoded[e]) if e == "shift_jis" else len(_HAN.findall(decoded[e])) >= 2)]
    if not cjk and "shift_jis" in score and score["shift_jis"] >= 0.8 and _HALF_KANA_WORD.search(
            decoded["shift_jis"]):
        cjk = ["shift_jis"]
    if cjk:
        return decoded[cjk[0]], cjk[0], f"{_ENC_NAMES[cjk[0]]}, not UTF-8"
    if "cp1252" in decoded:
        return decoded["cp1252"], "cp1252", "cp1252 (not UTF-8)"
    return raw.decode("latin-1"), "latin-1", "latin-1 (not UTF-8 or cp1252)"


def mojibake_hint(raw: bytes, names: list[str], encoding_used: str) -> str:
    """When ``names`` look like mojibake, the encoding they probably are in, in words.

    Returns ``""`` when the names do not look garbled or no other encoding explains them.
    """
    joined = " ".join(names)
    non_ascii = [c for c in joined if ord(c) > 127]
    if not non_ascii or _plausibility(joined, "cp1252" if "cp1252" in encoding_used
                                      or "latin" in encoding_used else "gb18030") >= 0.5:
        if "\ufffd" not in joined:
            return ""
    hits: dict[str, tuple[int, float]] = {}
    for enc in ("utf-8", *LEGACY_ENCODINGS):
        if encoding_used.startswith(enc):
            continue
        try:
            t = raw[:65536].decode(enc)
        except UnicodeDecodeError:
            continue
        n = sum(nfkc(t).count(w) for w in CJK_WORDS)
        if n:
            hits[enc] = (n, _plausibility(t, enc))
    if hits:
        enc = max(hits, key=lambda e: hits[e])
        return (f"the column names look garbled (mojibake of another encoding): the file "
                f"is probably {_ENC_NAMES.get(enc, enc)}; set [import] encoding = "
                f"\"{enc}\" in the manifest (or --encoding {enc})")
    return ("the column names look garbled (mojibake): set the file's encoding with "
            "[import] encoding in the manifest (or --encoding), e.g. gb18030, shift_jis, cp1252")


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
                            or _THOUSANDS_DOT.match(c) or _THOUSANDS_COMMA.match(c))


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


_UNQUOTED_NUM = r"[+-]?(?:\d+[.,]?\d*|[.,]\d+)(?:[eE][+-]?\d+)?"
#: a quoted number may carry thousands separators (Bluehill: ``"1,004.80328"``)
_QUOTED_NUM = r'"\s*[+-]?(?:\d[\d.,\u00a0\' ]*|[.,]\d+)(?:[eE][+-]?\d+)?\s*"'
_NUM_CELL = rf"\s*(?:{_UNQUOTED_NUM}|{_QUOTED_NUM})\s*"
_QUOTED = re.compile(r'"[^"]*"')
_SEP_LINE = re.compile(r'^\ufeff?\s*"?sep=(.)"?\s*$', re.I)
_THOUSANDS_FULL = {".": re.compile(r"^[+-]?\d{1,3}(?:,\d{3})+(?:\.\d*)?(?:[eE][+-]?\d+)?$"),
                   ",": re.compile(r"^[+-]?\d{1,3}(?:\.\d{3})+(?:,\d*)?(?:[eE][+-]?\d+)?$")}
#: at most this many rows at the top of a data block may carry extra cells beside it
#: (geometry typed into the first data row: ``0,0,0.1,,5.2,1.3,25``)
SIDE_ROWS = 5


def _row_regex(delim: str) -> re.Pattern[str]:
    if delim == " ":
        return re.compile(rf"^\s*{_NUM_CELL}(?:\s+{_NUM_CELL})+$")
    d = re.escape(delim)
    return re.compile(rf"^{_NUM_CELL}(?:{d}{_NUM_CELL})+(?:{d}\s*)*$")


def _count_fields(line: str, delim: str) -> int:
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
    if dot and all(_THOUSANDS_FULL["."].match(c.strip('" ')) for c in comma):
        return "."
    if delim == ",":
        return "," if not dot else "."
    ncomma = sum(bool(re.match(r"^[+-]?\d*,\d+", c.strip('" '))) for c in comma)
    ndot = sum(bool(re.match(r"^[+-]?\d*\.\d+", c.strip('" '))) for c in dot)
    return "," if ncomma > ndot else "."


def _numeric_column(col: pd.Series, decimal: str) -> np.ndarray:
    """One column of cells (pandas Series of str/NaN) to floats; ValueError if a cell is not
    a number.  The thousands separator is removed only from cells that group digits by three.
    """
    import pandas as pd

    if decimal == ".":  # plain cells (the C reader removed quotes): no string operations
        try:
            return pd.to_numeric(col, errors="raise").to_numpy(float)
        except (ValueError, TypeError):
            pass
    s = col.str.strip().str.strip('"').str.replace("\u00a0", "", regex=False)
    thousands = "," if decimal == "." else "."
    has = s.str.contains(thousands, regex=False, na=False)
    if has.any():
        if not s[has].str.fullmatch(_THOUSANDS_FULL[decimal].pattern[1:-1]).all():
            raise ValueError("a separator that is not a thousands group")
        s = s.str.replace(thousands, "", regex=False)
    if decimal == ",":
        s = s.str.replace(",", ".", regex=False)
    return pd.to_numeric(s, errors="raise").to_numpy(float)


def _parse_block(body: list[str], delim: str, decimal: str, width: int, path: Path | str,
                 start: int) -> np.ndarray:
    """Parse the data block with pandas' C reader; report the first bad cell exactly."""
    import io

    import pandas as pd

    try:
        df = pd.read_csv(io.StringIO("\n".join(body)), sep=r"\s+" if delim == " " else delim,
                         header=None, quotechar='"', skipinitialspace=True,
                         na_values=list(_MISSING), keep_default_na=True,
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


def _strip_controls(text: str) -> tuple[str, list[str]]:
    """Remove NUL and other control bytes (not TAB/CR/LF/FF/VT), with a note naming them."""
    first = _CONTROL.search(text)
    if first is None:
        return text, []
    n = len(_CONTROL.findall(text))
    line = text.count("\n", 0, first.start()) + 1
    ch = text[first.start()]
    kinds = "NUL" if ch == "\x00" else f"control (U+{ord(ch):04X})"
    return _CONTROL.sub("", text), [
        f"{n} NUL/control byte{'s' if n > 1 else ''} removed from the text (the first, a "
        f"{kinds} byte, on line {line}): a text export with stray bytes, read as text"]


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
    if lines and delimiter is None and (m := _SEP_LINE.match(lines[0])):
        delimiter = m.group(1)
        notes.append(f"separator '{delimiter}' declared in the first line ({lines[0].strip()})")
        lines[0] = ""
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

    runs: list[tuple[int, int]] = []
    i = 0
    n_lines = len(lines)
    while i < n_lines:
        if is_num[i]:
            j = i + 1
            while j < n_lines and ((is_num[j] and width_of[j] == width_of[i])
                                   or partial_width[j] >= width_of[i] > 1):
                j += 1
            runs.append((i, j))
            i = j
        else:
            i += 1
    # a few wider rows on top of a run whose first cells are numbers: data rows with
    # cells beside the table (side cells), not a block of their own
    bwidth = {b: int(width_of[b[0]]) for b in runs}
    side: dict[tuple[int, int], tuple[int, int]] = {}  # block -> its side rows (first, stop)
    merged: list[tuple[int, int]] = []
    for b in runs:
        w = bwidth[b]
        if merged and merged[-1][1] == b[0] and b[1] - b[0] >= 2 and w >= 2:
            top = merged[-1]
            top_w = bwidth[top]
            if (top_w > w and top[1] - top[0] <= SIDE_ROWS and top not in side
                    and all(all(_is_num_any(c) or c.casefold() in _MISSING
                                for c in (row_at(k) + [""] * w)[:w])
                            for k in range(*top))):
                nb = (top[0], b[1])
                merged[-1] = nb
                bwidth[nb] = w
                side[nb] = top
                continue
        merged.append(b)
    blocks = [b for b in merged if b[1] - b[0] >= 2] or merged
    if block is not None:
        if not 1 <= block <= len(blocks):
            raise InputFileError(path, f"data block {block} was asked for but the file has "
                                 f"{len(blocks)}", f"set 'block' between 1 and {len(blocks)}")
        start, stop = blocks[block - 1]
    else:
        start, stop = max(blocks, key=lambda b: b[1] - b[0])
    notes += [] if block is not None else _comparable_blocks_note(blocks, (start, stop))
    width = bwidth[(start, stop)]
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
    body_lines = lines[start:stop]
    if decimal is None:
        head_cells = [c for r in _split(body_lines[:200], delim) for c in r[:width]]
        decimal = detect_decimal(head_cells, delim)
        example = next((c for c in head_cells if "," in c and "." not in c), "")
        if decimal == "," and delim == "," and example:
            notes.append(f"quoted cells with a comma and no point (e.g. '{example}') in a "
                         "comma-separated file are read with a decimal comma; if the comma "
                         "is a thousands separator, set [import] decimal = \".\"")
    data = _parse_block(body_lines, delim, decimal, width, path, start)

    # header: a name row, optionally followed by a unit row
    def header_of(first: int, width: int) -> tuple[int, list[str], list[str], int, int]:
        """The first line of a block's header, its names and units (and their lines)."""
        k = first - 1
        while k >= 0 and not row_at(k):
            k -= 1
        names = [""] * width
        units = [""] * width
        if k < 0 or is_num[k]:
            return first, names, units, -1, -1
        cand = row_at(k) + [""] * (width - len(row_at(k)))
        if is_unit_row(cand):
            units = [c for c in cand[:width]]
            k2 = k - 1
            while k2 >= 0 and not row_at(k2):
                k2 -= 1
            if k2 < 0 or is_num[k2]:
                return k, names, units, -1, k
            return k2, (row_at(k2) + [""] * width)[:width], units, k2, k
        return k, cand[:width], units, k, -1

    header_top, names, units, name_line, unit_line = header_of(start, width)
    # metadata: the lines above the header, but not another data block or its header (a
    # curve split by a repeated header is data, not key = value pairs)
    other = np.zeros(header_top, bool)
    for b0, b1 in blocks:
        if b0 < header_top and (b0, b1) != (start, stop):
            other[header_of(b0, bwidth[(b0, b1)])[0]:min(b1, header_top)] = True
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
    if (start, stop) in side:
        notes += _side_cells(side[(start, stop)], width, row_at, name_line, unit_line, metadata)
    return Table(names=[n.strip() for n in names], units=[u.strip() for u in units], data=data,
                 metadata=metadata, delimiter=delim, decimal=decimal,
                 first_data_line=start + 1, n_blocks=len(blocks), blocks=blocks,
                 notes=notes)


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
