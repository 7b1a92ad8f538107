"""Curve readers: canonical CSV, generic delimited exports and named vendor layouts.

Every reader returns a :class:`RawCurve` (channels in ligfit units plus the file's
metadata).  Vendor readers are the generic table finder with the vendor's marker
lines and channel names; they are chosen automatically by :func:`detect_reader`
or by name (``format`` column of the sheet, ``format`` key of the manifest).

Layouts follow the vendors' documented ASCII/CSV exports:
Instron Bluehill 2/3 "RawData" CSV and Bluehill Universal tracking CSV,
ZwickRoell testXpert II/III ASCII, MTS 793 MultiPurpose TestWare and TestSuite
text, Shimadzu Trapezium/AG-IS CSV and Tinius Olsen Horizon CSV.  Only the
Bluehill 2 layout was checked on a real file; the others on fixtures written from
the documented layouts (see ``tests/fixtures``).
"""

from __future__ import annotations

import re
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import InputFileError, UnitError, UnknownNameError
from . import units as U  # noqa: N812
from .text import Table, decode, find_table

# Channel names, normalised (case-folded, unit removed).  Order = preference.
CHANNELS: dict[str, tuple[str, ...]] = {
    "time": ("time_s", "time", "test time", "elapsed time", "zeit", "prüfzeit", "testzeit",
             "versuchszeit", "時間", "経過時間", "試験時間", "time sec"),
    "force": ("force_n", "force", "load", "axial force", "standardkraft", "kraft",
              "prüfkraft", "試験力", "荷重", "tensile load", "axial load", "load cell"),
    "elongation": ("elongation_mm", "elongation", "extension", "displacement",
                   "axial displacement", "crosshead", "crosshead displacement", "position",
                   "stroke", "standardweg", "traversenweg", "weg", "verlängerung",
                   "längenänderung", "ストローク", "変位", "伸び", "deformation"),
    "strain": ("engineering strain", "strain", "tensile strain", "nominal strain",
               "dehnung", "ひずみ", "歪み", "歪"),
    "stress": ("engineering stress", "stress", "tensile stress", "nominal stress", "spannung",
               "応力"),
}
QUANTITY = {"time": "time", "force": "force", "elongation": "length", "strain": "strain",
            "stress": "stress"}
_SUFFIX_UNIT = re.compile(r"_(s|ms|min|mm|m|cm|in|n|kn|lbf|mpa|kpa|pa)$", re.I)
_BRACKET_UNIT = re.compile(r"\s*[\(\[]([^\)\]]*)[\)\]]\s*$")
_IN_UNIT = re.compile(r"\s+in\s+(\S+)$", re.I)


def split_name_unit(name: str) -> tuple[str, str | None]:
    """Split ``'Load (kN)'``, ``'Extension [mm]'``, ``'Kraft in N'`` or ``'force_N'``."""
    n = name.strip().strip('"')
    m = _BRACKET_UNIT.search(n)
    if m:
        return n[: m.start()].strip(), m.group(1).strip()
    m = _IN_UNIT.search(n)
    if m and U.is_unit(m.group(1)):
        return n[: m.start()].strip(), m.group(1)
    m = _SUFFIX_UNIT.search(n)
    if m:
        return n, m.group(1)
    return n, None


def _norm(name: str) -> str:
    return re.sub(r"\s+", " ", name.replace("_", " ").casefold()).strip()


@dataclass(frozen=True)
class RawCurve:
    """Channels of one export in ligfit units (N, mm, s, strain fraction, MPa)."""

    source: str
    reader: str
    channels: dict[str, np.ndarray]
    columns: dict[str, str]  # channel -> column name in the file
    units_as_read: dict[str, str]
    metadata: dict[str, str] = field(default_factory=dict)
    notes: tuple[str, ...] = ()

    def geometry_from_metadata(self) -> dict[str, float]:
        """Length (mm) and area (mm²) stated in the metadata block, if any."""
        out: dict[str, float] = {}
        for key, value in self.metadata.items():
            name, unit = split_name_unit(key)
            n = _norm(name)
            try:
                v = float(value.replace(",", "."))
            except ValueError:
                continue
            try:
                if ("cross" in n and "section" in n) or n in {"area", "querschnitt"}:
                    out["area_mm2"] = v * U.factor("area", unit or "mm2")
                elif n in {"specimen length", "gauge length", "length", "messlänge",
                           "anfangsmesslänge", "resting length"}:
                    out["length_mm"] = v * U.factor("length", unit or "mm")
            except UnitError:
                continue
        return out


@dataclass(frozen=True)
class Reader:
    """A named export layout: marker lines that identify it and options for the table finder."""

    name: str
    description: str
    markers: tuple[str, ...] = ()  # regexes searched in the first lines
    priority: int = 0
    prefer: dict[str, tuple[str, ...]] = field(default_factory=dict)

    def matches(self, head: str) -> bool:
        return any(re.search(m, head, re.I | re.M) for m in self.markers)


READERS: dict[str, Reader] = {r.name: r for r in (
    Reader("canonical", "ligfit canonical CSV: time_s,elongation_mm,force_N",
           (r"^\ufeff?\s*time_s\s*,\s*elongation_mm\s*,\s*force_n",), priority=10),
    Reader("bluehill", "Instron Bluehill 2/3 RawData CSV (name row + unit row)",
           (r"^\s*\"?(Text Inputs|General|Results Table \d*)\s*:",
            r"^\s*\"?Time\"?,\"?Extension\"?,\"?Load\"?"), priority=5),
    Reader("bluehill-universal", "Instron Bluehill Universal tracking CSV",
           (r"Bluehill Universal", r"^\s*\"?Time \(s\)\"?,\"?(Displacement|Extension) \(mm\)\"?"
            r",\"?Force \(N\)"), priority=6),
    Reader("zwick", "ZwickRoell testXpert ASCII export (German or English channel names)",
           (r"testXpert", r"Standardkraft", r"Standardweg", r"Prüfzeit"), priority=5),
    Reader("mts", "MTS 793 MultiPurpose TestWare / TestSuite text export",
           (r"^\s*Data Acquisition", r"MTS\s*(793|TestSuite|Test\s*Suite)", r"Station Name",
            r"Axial (Force|Displacement)"), priority=5,
           prefer={"force": ("axial force",), "elongation": ("axial displacement",)}),
    Reader("shimadzu", "Shimadzu Trapezium / AG-IS CSV (Japanese or English channel names)",
           (r"Trapezium", r"試験力", r"ストローク", r"Shimadzu"), priority=5),
    Reader("tinius-olsen", "Tinius Olsen Horizon CSV",
           (r"Tinius\s*Olsen", r"Horizon"), priority=5),
    Reader("generic", "any delimited text with a header row", (), priority=0),
)}


def detect_reader(text: str) -> Reader:
    """Pick the reader whose markers appear in the first 60 lines (else ``generic``)."""
    head = "\n".join(head_lines(text, 60))
    hits = [r for r in READERS.values() if r.markers and r.matches(head)]
    return max(hits, key=lambda r: r.priority) if hits else READERS["generic"]


def get_reader(name: str) -> Reader:
    """Look up a reader by name, with a suggestion for a misspelt one."""
    if name in READERS:
        return READERS[name]
    import difflib

    close = difflib.get_close_matches(name, list(READERS), n=1)
    hint = f"did you mean '{close[0]}'? " if close else ""
    raise UnknownNameError(f"reader '{name}' is not known; {hint}known readers: "
                           f"{', '.join(READERS)}")


def _identify(table: Table, reader: Reader, mapping: dict[str, str], path: Path
              ) -> dict[str, int]:
    names = [split_name_unit(n)[0] for n in table.names]
    normed = [_norm(n) for n in names]
    found: dict[str, int] = {}
    for channel, wanted in mapping.items():
        hits = [i for i, n in enumerate(table.names) if n == wanted or names[i] == wanted
                or normed[i] == _norm(wanted)]
        if not hits:
            raise InputFileError(path, f"the column '{wanted}' mapped to {channel} "
                                 f"is not in the file (columns: {', '.join(table.names)})",
                                 "fix the column mapping in the manifest")
        found[channel] = hits[0]
    for channel, syns in CHANNELS.items():
        if channel in found:
            continue
        syns = reader.prefer.get(channel, ()) + syns
        taken = set(found.values())
        for syn in syns:  # exact name first, then whole-word containment
            hit = next((i for i, n in enumerate(normed) if n == syn and i not in taken), None)
            if hit is None:
                hit = next((i for i, n in enumerate(normed) if i not in taken
                            and re.search(rf"(^|\W){re.escape(syn)}($|\W)", n)
                            and not n.startswith("true")), None)
            if hit is not None:
                found[channel] = hit
                break
    return found


def head_lines(text: str, k: int) -> list[str]:
    """The first ``k`` lines of ``text`` without splitting all of it (O(k), not O(file))."""
    lines: list[str] = []
    pos = 0
    while len(lines) < k and pos < len(text):
        end = text.find("\n", pos)
        end = len(text) if end < 0 else end + 1
        lines.extend(text[pos:end].splitlines() or [""])
        pos = end
    return lines[:k]


class _TextStream:
    """Read-only file-like view of a str from an offset, handed to pandas piece by piece.

    ``io.StringIO(text)`` would copy the whole text into a 4-byte-per-character buffer
    (about 1.2 GB more for a 300 MB export); this hands out slices as pandas asks.
    """

    def __init__(self, text: str, pos: int = 0) -> None:
        self.text, self.pos = text, pos

    def read(self, size: int | None = -1) -> str:
        end = len(self.text) if size is None or size < 0 else self.pos + size
        out = self.text[self.pos:end]
        self.pos += len(out)
        return out

    def __iter__(self) -> Iterator[str]:  # pandas wants a file-like object to have it
        return iter(self.text[self.pos:].splitlines(keepends=True))


def _read_canonical(text: str, p: Path) -> RawCurve | None:
    """Fast path for the canonical CSV (leading '#' comment lines allowed); None if not clean.

    Memory: the text is streamed to pandas' C parser with float64 dtypes and the three
    columns are taken without copies (about 0.9 GB peak for a 10 M-sample, 300 MB file).
    """
    import pandas as pd

    pos = 0
    meta: dict[str, str] = {}
    while pos < len(text):
        end = text.find("\n", pos)
        end = len(text) if end < 0 else end + 1
        line = text[pos:end]
        if not (line.startswith("#") or not line.strip()):
            break
        if line.startswith("#"):
            meta[f"comment {len(meta) + 1}"] = line.lstrip("# ").strip()
        pos = end
    try:
        df = pd.read_csv(_TextStream(text, pos), dtype="float64", engine="c")
    except (ValueError, pd.errors.ParserError):
        return None
    cols = [c.strip().casefold() for c in df.columns]
    if cols[:3] != ["time_s", "elongation_mm", "force_n"] or len(df) < 2:
        return None
    v = [df.iloc[:, i].to_numpy(dtype=float) for i in range(3)]
    names = [str(c) for c in df.columns[:3]]
    del df
    return RawCurve(source=str(p), reader="canonical",
                    channels={"time": v[0], "elongation": v[1], "force": v[2]},
                    columns={"time": names[0], "elongation": names[1], "force": names[2]},
                    units_as_read={"time": "s", "elongation": "mm", "force": "N"}, metadata=meta)


def read_curve(path: Path | str, format: str | None = None, *, encoding: str | None = None,
               block: int | None = None, columns: dict[str, str] | None = None,
               units: dict[str, str] | None = None, delimiter: str | None = None,
               decimal: str | None = None) -> RawCurve:
    """Read one force-elongation (or stress-strain) export.

    Parameters
    ----------
    path : path-like
        The export file.
    format : str, optional
        Reader name (see :data:`READERS`); detected when omitted.
    encoding, block, delimiter, decimal : optional
        Override detection; ``block`` is 1-based.
    columns : dict, optional
        Channel -> column name, for channels ``time``, ``force``, ``elongation``,
        ``strain``, ``stress``.
    units : dict, optional
        Channel -> unit, overriding units found in the file.

    Returns
    -------
    RawCurve
    """
    p = Path(path)
    if not p.is_file():
        raise InputFileError(p, "the file does not exist",
                             "check the path (paths in a sheet are relative to the sheet)")
    raw = p.read_bytes()
    text = decode(raw, p, encoding)
    del raw  # one copy of a large export in memory, not two
    reader = get_reader(format) if format else detect_reader(text)
    if reader.name == "canonical" and not columns and not units and block is None:
        fast = _read_canonical(text, p)
        if fast is not None:
            return fast
    table = find_table(text, p, block=block, delimiter=delimiter, decimal=decimal)
    found = _identify(table, reader, columns or {}, p)
    has_fe = "force" in found and "elongation" in found
    has_ss = "stress" in found and "strain" in found
    if not (has_fe or has_ss):
        missing = [c for c in ("force", "elongation") if c not in found]
        raise InputFileError(
            p, f"no {' or '.join(missing)} column was recognised among "
            f"[{', '.join(table.names) or 'unnamed columns'}]",
            "name the columns in the manifest, e.g. [import.columns] force = \"Load\"")
    channels: dict[str, np.ndarray] = {}
    colnames: dict[str, str] = {}
    units_read: dict[str, str] = {}
    notes: list[str] = []
    for channel, idx in found.items():
        name, unit_in_name = split_name_unit(table.names[idx])
        unit = (units or {}).get(channel) or unit_in_name or table.units[idx] or None
        if unit is None:
            unit = U.BASE_UNIT[QUANTITY[channel]]
            notes.append(f"no unit given for {channel} column '{table.names[idx]}': "
                         f"assumed {unit or 'fraction'}")
        try:
            f = U.factor(QUANTITY[channel], unit)
        except UnitError as exc:
            raise InputFileError(p, str(exc).split(";")[0] + f" (column '{table.names[idx]}')",
                                 "set the unit in the manifest, e.g. [import.units] "
                                 f"{channel} = \"N\"") from None
        channels[channel] = table.data[:, idx] * f
        colnames[channel] = table.names[idx]
        units_read[channel] = unit
    return RawCurve(source=str(p), reader=reader.name, channels=channels, columns=colnames,
                    units_as_read=units_read, metadata=dict(table.metadata), notes=tuple(notes))
