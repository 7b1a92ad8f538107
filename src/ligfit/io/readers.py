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

import math
import re
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import InputFileError, UnitError, UnknownNameError
from . import guard
from . import units as U  # noqa: N812
from .tdms import TDMS_MAGIC, read_tdms_table
from .text import Table, decode_detected, find_table, mojibake_hint

# Channel names, normalised (NFKC, case-folded, unit removed).  Order = preference.
CHANNELS: dict[str, tuple[str, ...]] = {
    "time": ("time_s", "time", "test time", "elapsed time", "zeit", "prüfzeit", "testzeit",
             "versuchszeit", "laufzeit", "時間", "経過時間", "試験時間", "time sec",
             "时间", "试验时间", "시간"),
    "force": ("force_n", "force", "load", "axial force", "standardkraft", "kraft",
              "prüfkraft", "試験力", "荷重", "tensile load", "axial load", "load cell",
              "力", "负荷", "试验力", "하중"),
    "elongation": ("elongation_mm", "elongation", "extension", "displacement",
                   "axial displacement", "crosshead", "crosshead displacement", "position",
                   "stroke", "machine displacement", "machine", "maschine", "maschinenweg",
                   "standardweg", "traversenweg", "weg", "verlängerung",
                   "längenänderung", "ストローク", "変位", "伸び", "deformation",
                   "位移", "变形", "伸长", "변위",
                   "clip-gauge", "clip gauge", "extensometer"),  # last: used only alone
    "strain": ("engineering strain", "strain", "tensile strain", "nominal strain",
               "dehnung", "ひずみ", "歪み", "歪", "应变", "변형률"),
    "stress": ("engineering stress", "stress", "tensile stress", "nominal stress", "spannung",
               "応力", "应力", "응력"),
}
QUANTITY = {"time": "time", "force": "force", "elongation": "length", "strain": "strain",
            "stress": "stress"}
#: Command / set-point / target channels: never chosen when a measured one exists.
COMMAND = re.compile(r"sollwert|\bsoll\b|set ?point|\bcommand|\bdemand|\btarget|目標|指令",
                     re.I)
#: Extensometer channels: used for elongation only when the manifest names them.
EXTENSOMETER = re.compile(r"clip|extenso|feindehnung|video|laser|\bdic\b|伸び計", re.I)
_SUFFIX_UNIT = re.compile(r"_(s|ms|min|mm|m|cm|in|n|kn|lbf|mpa|kpa|pa|percent|pct)$", re.I)
#: a rate written into a name (``stress_MPa_0.1pct_per_min``, ``load_N_5mm/min``): a
#: qualifier of the column, not its unit
_RATE_IN_NAME = re.compile(r"[_\s]+(?:\d+(?:[.,]\d+)?)\s*(?:pct|percent|%|mm|in|um|μm)?"
                           r"(?:_?per_?|/)(?:s|sec|min|h|hr)$", re.I)
_SUFFIX_WORDS = {"percent": "%", "pct": "%"}
_BRACKET_UNIT = re.compile(r"\s*[\(\[]([^\)\]]*)[\)\]]\s*$")
_IN_UNIT = re.compile(r"\s+in\s+(\S+)$", re.I)
_ALL_SYNONYMS = {syn for syns in CHANNELS.values() for syn in syns}


def split_name_unit(name: str, unit_row: str | None = None) -> tuple[str, str | None]:
    """Split ``'Load (kN)'``, ``'Extension [mm]'``, ``'Kraft in N'`` or ``'force_N'``.

    A bracketed word that is a channel name, not a unit (``'Tensile strain
    (Extension)'``), is a qualifier and stays in the name; so is any bracket that
    is not a unit when the file has a unit row (``unit_row``) for that column.
    """
    n = U.nfkc(name).strip().strip('"')
    m = _BRACKET_UNIT.search(n)
    if m:
        inner = m.group(1).strip()
        qualifier = _norm(inner) in _ALL_SYNONYMS or (bool(unit_row) and not U.is_unit(inner))
        if not qualifier:
            return n[: m.start()].strip(), inner
        return n, None
    m = _IN_UNIT.search(n)
    if m and U.is_unit(m.group(1)):
        return n[: m.start()].strip(), m.group(1)
    m = _SUFFIX_UNIT.search(_RATE_IN_NAME.sub("", n))
    if m:
        return n, _SUFFIX_WORDS.get(m.group(1).casefold(), m.group(1))
    return n, None


def quantity_key(name: str, unit_row: str | None = None) -> str:
    """A column's name without its unit and any rate in it (``stress_MPa_1pct_per_min`` ->
    ``stress``): columns with one key hold the same quantity."""
    n = _RATE_IN_NAME.sub("", U.nfkc(name).strip().strip('"'))
    base, unit = split_name_unit(n, unit_row)
    if unit is not None and _SUFFIX_UNIT.search(base):
        base = _SUFFIX_UNIT.sub("", base)
    return _norm(base)


def channel_of(name: str) -> str | None:
    """The channel (``stress``, ``force`` ...) whose names ``name`` matches, else None."""
    key = quantity_key(name)
    for channel in ("stress", "strain", "force", "elongation", "time"):
        if any(key == syn or re.search(rf"(^|\W){re.escape(syn)}($|\W)", key)
               for syn in CHANNELS[channel]):
            return channel
    return None


def _norm(name: str) -> str:
    return re.sub(r"\s+", " ", U.nfkc(name).replace("_", " ").casefold()).strip()


def _meta_number(value: str, key_unit: str | None, decimal: str = "."
                 ) -> tuple[float, str | None] | None:
    """``'18.5 mm'``, ``'0,354'`` -> (value, unit); None if not a number."""
    v = U.nfkc(value).strip().strip('"')
    m = re.fullmatch(r"([+-]?(?:\d[\d.,]*|[.,]\d+)(?:[eE][+-]?\d+)?)\s*(\S*)", v)
    if not m:
        return None
    num, unit = m.group(1), m.group(2) or key_unit
    if decimal == ",":
        num = num.replace(".", "").replace(",", ".")
    elif "," in num and "." in num:
        num = num.replace(",", "")
    elif "," in num:  # '0,354' is a decimal comma; '5,000' a thousands separator
        thousands = re.fullmatch(r"[+-]?[1-9]\d{0,2}(,\d{3})+", num)
        num = num.replace(",", "") if thousands else num.replace(",", ".")
    try:
        return float(num), unit
    except ValueError:
        return None


_META_KEYS: dict[str, tuple[str, ...]] = {
    "length_mm": ("specimen length", "gauge length", "length", "messlänge", "anfangsmesslänge",
                  "resting length", "länge", "probenlänge", "initial length", "試験片長さ",
                  "標点距離", "つかみ具間距離", "grip distance", "einspannlänge"),
    "area_mm2": ("area", "cross-section", "cross section", "cross sectional area",
                 "specimen cross-section", "querschnitt", "querschnittsfläche", "断面積"),
    "diameter_mm": ("diameter", "durchmesser", "specimen diameter", "直径"),
    "width_mm": ("width", "breite", "specimen width", "幅"),
    "thickness_mm": ("thickness", "dicke", "specimen thickness", "厚さ"),
    "crosshead_mm_per_s": ("rate", "rate 1", "speed", "test speed", "crosshead speed",
                           "prüfgeschwindigkeit", "geschwindigkeit", "試験速度"),
    "specimen_label": ("specimen label", "specimen", "probe", "probenname", "specimen id",
                       "試験片名"),
}
_META_QUANTITY = {"length_mm": "length", "area_mm2": "area", "diameter_mm": "length",
                  "width_mm": "length", "thickness_mm": "length",
                  "crosshead_mm_per_s": "velocity"}


@dataclass(frozen=True)
class ChannelInfo:
    """One column of an export as read: name, unit, role and why (for ``ligfit inspect``)."""

    column: int
    name: str
    unit: str
    role: str  # time, force, elongation, strain, stress or ignored
    why: str
    minimum: float = float("nan")
    maximum: float = float("nan")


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
    details: dict[str, Any] = field(default_factory=dict)  # what inspect reports

    def metadata_values(self) -> dict[str, Any]:
        """Geometry, rate and label stated in the metadata, in ligfit units.

        Returns a dict with any of ``length_mm``, ``area_mm2``, ``diameter_mm``,
        ``width_mm``, ``thickness_mm``, ``crosshead_mm_per_s`` (float) and
        ``specimen_label`` (str); each entry's source key is in ``"<name>_key"``.
        """
        out: dict[str, Any] = {}
        dec = str(self.details.get("decimal", "."))
        for key, value in self.metadata.items():
            name, unit = split_name_unit(key)
            n = _norm(name)
            for target, keys in _META_KEYS.items():
                if target in out or n not in keys:
                    continue
                if target == "specimen_label":
                    if value.strip():
                        out[target], out[target + "_key"] = value.strip(), key
                    continue
                parsed = _meta_number(value, unit, dec)
                if parsed is None or not math.isfinite(parsed[0]) or parsed[0] <= 0:
                    continue
                q = _META_QUANTITY[target]
                if q == "velocity" and not parsed[1]:
                    continue  # a rate without a unit could be a strain rate: not guessed
                try:
                    f = U.factor(q, parsed[1] or U.BASE_UNIT[q])
                except UnitError:
                    continue
                out[target], out[target + "_key"] = parsed[0] * f, key
        return out

    def geometry_from_metadata(self) -> dict[str, float]:
        """Length (mm) and area (mm²) stated in the metadata block, if any.

        The area is taken as stated, else π d²/4 from a diameter, else width ×
        thickness.
        """
        mv = self.metadata_values()
        out: dict[str, float] = {}
        if "length_mm" in mv:
            out["length_mm"] = float(mv["length_mm"])
        if "area_mm2" in mv:
            out["area_mm2"] = float(mv["area_mm2"])
        elif "diameter_mm" in mv:
            out["area_mm2"] = math.pi * float(mv["diameter_mm"]) ** 2 / 4
        elif "width_mm" in mv and "thickness_mm" in mv:
            out["area_mm2"] = float(mv["width_mm"]) * float(mv["thickness_mm"])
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
        return self.match(head) is not None

    def match(self, head: str) -> str | None:
        """The first marker found in ``head`` (as text), else None."""
        for m in self.markers:
            hit = re.search(m, head, re.I | re.M)
            if hit:
                return hit.group(0).strip()
        return None


READERS: dict[str, Reader] = {r.name: r for r in (
    Reader("canonical", "ligfit canonical CSV: time_s,elongation_mm,force_N",
           (r"^\ufeff?\s*time_s\s*,\s*elongation_mm\s*,\s*force_n",), priority=10),
    Reader("bluehill", "Instron Bluehill 2/3 RawData CSV (name row + unit row; also the "
           "'Specimen properties' layout)",
           (r"^\s*\"?(Text Inputs|General|Results Table \d*|Specimen properties)\s*:",
            r"^\s*\"?Test\s*:\s*Rate",
            r"^\s*\"?Time\"?,\"?Extension\"?,\"?Load\"?",
            r"^\s*\"?Extension\"?,\"?Load\"?"), priority=5),
    Reader("bluehill-universal", "Instron Bluehill Universal tracking CSV",
           (r"Bluehill Universal", r"^\s*\"?Time \(s\)\"?,\"?(Displacement|Extension) \(mm\)\"?"
            r",\"?Force \(N\)"), priority=6),
    Reader("zwick", "ZwickRoell testXpert ASCII export (German or English channel names)",
           (r"testXpert", r"Standardkraft", r"Standardweg", r"Prüfzeit"), priority=5),
    Reader("mts", "MTS 793 MultiPurpose TestWare / TestSuite text export",
           (r"^\s*Data Acquisition", r"MTS\s*(793|TestSuite|Test\s*Suite)", r"Station Name",
            r"Axial (Force|Displacement)", r"^\s*Datenerfassung"), priority=5,
           prefer={"force": ("axial force",), "elongation": ("axial displacement",)}),
    Reader("instron-hbm", "Instron 8800 frame logged by an HBM amplifier (';' metadata line, "
           "TAB table, German channel names)",
           (r"^\s*Maschine\s*\[", r"\bHBM\b", r"Clip-Gauge\s*\["), priority=5,
           prefer={"elongation": ("maschine",)}),
    Reader("shimadzu", "Shimadzu Trapezium / AG-IS CSV (Japanese or English channel names)",
           (r"Trapezium", r"試験力", r"ストローク", r"Shimadzu"), priority=5),
    Reader("tinius-olsen", "Tinius Olsen Horizon CSV",
           (r"Tinius\s*Olsen", r"Horizon"), priority=5),
    Reader("generic", "any delimited text with a header row", (), priority=0),
)}


def detect_reader(text: str) -> Reader:
    """Pick the reader whose markers appear in the first 60 lines (else ``generic``)."""
    return detect_reader_why(text)[0]


def detect_reader_why(text: str) -> tuple[Reader, str]:
    """:func:`detect_reader` and the reason (the marker found), after NFKC normalisation."""
    head = U.nfkc("\n".join(head_lines(text, 60)))
    hits = [(r, r.match(head)) for r in READERS.values() if r.markers]
    hits = [(r, m) for r, m in hits if m is not None]
    if not hits:
        return READERS["generic"], "no vendor marker in the first 60 lines"
    r, m = max(hits, key=lambda h: h[0].priority)
    return r, f"marker '{m}' in the first 60 lines"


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
              ) -> tuple[dict[str, int], dict[int, str], dict[str, list[int]]]:
    """Channel -> column index, for each column why it was (not) chosen, and the channels
    that several columns of one quantity (:func:`quantity_key`) could be."""
    names = [split_name_unit(n, table.units[i] if i < len(table.units) else None)[0]
             for i, n in enumerate(table.names)]
    normed = [_norm(n) for n in names]
    keys = [quantity_key(n, table.units[i] if i < len(table.units) else None)
            for i, n in enumerate(table.names)]
    found: dict[str, int] = {}
    why: dict[int, str] = {}
    ambiguous: dict[str, list[int]] = {}
    for channel, wanted in mapping.items():
        hits = [i for i, n in enumerate(table.names) if n == wanted or names[i] == wanted
                or normed[i] == _norm(wanted)]
        if not hits:
            raise InputFileError(path, f"the column '{wanted}' mapped to {channel} "
                                 f"is not in the file (columns: {', '.join(table.names)})",
                                 "fix the column mapping in the manifest")
        found[channel] = hits[0]
        why[hits[0]] = "named in the manifest"
    command = [bool(COMMAND.search(n)) for n in normed]
    extenso = [bool(EXTENSOMETER.search(n)) for n in normed]
    for channel, syns in CHANNELS.items():
        if channel in found:
            continue
        syns = reader.prefer.get(channel, ()) + syns
        taken = set(found.values())

        def first(allow_command: bool, allow_extenso: bool = False,
                  syns: tuple[str, ...] = syns, taken: set[int] = taken
                  ) -> tuple[int, str] | None:
            for syn in syns:  # exact name first, then whole-word containment
                ok = [i for i in range(len(normed)) if i not in taken
                      and extenso[i] == allow_extenso
                      and command[i] == allow_command and not normed[i].startswith("true")]
                hit = next((i for i in ok if normed[i] == syn), None)
                if hit is None:
                    hit = next((i for i in ok if re.search(
                        rf"(^|\W){re.escape(syn)}($|\W)", normed[i])), None)
                if hit is not None:
                    return hit, syn
            return None

        got = first(False)
        if got is not None:
            found[channel] = got[0]
            why[got[0]] = f"name matches '{got[1]}'"
            same = [i for i in range(len(keys)) if i != got[0] and i not in taken
                    and not command[i] and not extenso[i] and keys[i] == keys[got[0]]]
            if same:
                ambiguous[channel] = [got[0], *same]
            continue
        got = first(False, True)
        if got is not None:
            found[channel] = got[0]
            why[got[0]] = (f"name matches '{got[1]}'; an extensometer channel, used because no "
                           "machine displacement channel exists")
            continue
        got = first(True)
        if got is not None:
            found[channel] = got[0]
            why[got[0]] = (f"name matches '{got[1]}'; a set-point/command channel, used because "
                           "no measured one exists")
    for i, n in enumerate(normed):
        if i in why:
            continue
        hit = next((c for c, j in found.items() if j != i and any(
            re.search(rf"(^|\W){re.escape(s)}($|\W)", n) for s in CHANNELS[c])), None)
        if command[i]:
            why[i] = "set-point/command channel (a measured channel is used)"
        elif extenso[i]:
            why[i] = ("extensometer channel: used for elongation only when the manifest names "
                      "it ([import] columns = {elongation = \"...\"})")
        elif n.startswith("true"):
            why[i] = "true (logarithmic) strain/stress: engineering values are used"
        elif hit is not None:
            why[i] = f"also matches {hit}; '{table.names[found[hit]]}' is preferred"
        else:
            why[i] = "not a time, force or elongation channel"
    return found, why, ambiguous


def _roles_from_units(table: Table, found: dict[str, int], why: dict[int, str]
                      ) -> list[str]:
    """Time, force and elongation from the unit row when no name says which column is which.

    A column is given a role only when it is the one unassigned column whose unit is a unit
    of that quantity (``(s)``, ``(N)``, ``(mm)``); returns the notes that say so.
    """
    notes = []
    taken = set(found.values())
    for channel in ("force", "elongation", "time"):
        if channel in found:
            continue
        cands = []
        for i, nm in enumerate(table.names):
            unit_row = table.units[i] if i < len(table.units) else ""
            unit = split_name_unit(nm, unit_row)[1] or unit_row
            if i in taken or not unit or U.normalise_unit(unit) == "" or COMMAND.search(
                    _norm(nm)) or EXTENSOMETER.search(_norm(nm)):
                continue  # a set-point or extensometer channel is never taken by its unit
            if U.knows(QUANTITY[channel], unit):
                cands.append(i)
        if len(cands) == 1:
            i = cands[0]
            found[channel] = i
            taken.add(i)
            unit = (table.units[i] if i < len(table.units) and table.units[i] else
                    split_name_unit(table.names[i])[1] or "")
            why[i] = (f"unit '{unit}' is a {QUANTITY[channel]} unit (its name is not a known "
                      f"{channel} name)")
            notes.append(f"column {i + 1} '{table.names[i]}' taken as {channel} from its unit "
                         f"'{unit}' (the name is not one ligfit knows): check the roles with "
                         "ligfit inspect, or name the columns in [import] columns")
    return notes


def _mts_declared(text: str) -> dict[str, str]:
    """Separators declared in an MTS 793 first line ``MTS793|MPT|DEU|1|2|,|.|:|``.

    Field 6 is the decimal character, field 7 the grouping (date/thousands) character and
    field 8 the time separator; the table itself is TAB-separated.
    """
    first = text.lstrip("\ufeff").split("\n", 1)[0].strip()
    if not re.match(r"^MTS\s*793\|", first, re.I):
        return {}
    parts = first.split("|")
    out = {"language": parts[2] if len(parts) > 2 else ""}
    if len(parts) > 5 and parts[5] in {",", "."}:
        out["decimal"] = parts[5]
    if len(parts) > 6 and parts[6]:
        out["grouping"] = parts[6]
    if len(parts) > 7 and parts[7]:
        out["time separator"] = parts[7]
    return out


def _range(col: np.ndarray) -> tuple[float, float]:
    finite = col[np.isfinite(col)]
    return (float(finite.min()), float(finite.max())) if finite.size else (np.nan, np.nan)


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

    pos = skip = 0  # character offset and count of the leading comment/blank lines
    meta: dict[str, str] = {}
    while pos < len(text):
        end = text.find("\n", pos)
        end = len(text) if end < 0 else end + 1
        line = text[pos:end]
        if not (line.startswith("#") or not line.strip()):
            break
        if line.startswith("#"):
            meta[f"comment {len(meta) + 1}"] = line.lstrip("# ").strip()
        pos, skip = end, skip + 1
    try:
        df = pd.read_csv(_TextStream(text, pos), dtype="float64", engine="c")
    except (ValueError, pd.errors.ParserError):
        return None
    cols = [c.strip().casefold() for c in df.columns]
    if cols[:3] != ["time_s", "elongation_mm", "force_n"] or len(df) < 2:
        return None
    v = [df.iloc[:, i].to_numpy(dtype=float) for i in range(3)]  # views, no copies
    names = [str(c) for c in df.columns]
    rows = len(df)
    del df
    info = [ChannelInfo(i + 1, nm, u, r, "canonical column", *_range(v[i]))
            for i, (nm, u, r) in enumerate(zip(names[:3], ("s", "mm", "N"),
                                               ("time", "elongation", "force"), strict=True))]
    info += [ChannelInfo(i + 1, nm, "", "ignored", "not a canonical column")
             for i, nm in enumerate(names) if i >= 3]
    return RawCurve(source=str(p), reader="canonical",
                    channels={"time": v[0], "elongation": v[1], "force": v[2]},
                    columns={"time": names[0], "elongation": names[1], "force": names[2]},
                    units_as_read={"time": "s", "elongation": "mm", "force": "N"}, metadata=meta,
                    details={"delimiter": ",", "decimal": ".", "rows": rows, "blocks": 1,
                             "channels": info, "conversions": [], "declared": {},
                             "first_data_line": skip + 2})


def _xlsx_text(p: Path) -> str:
    """The first sheet of an ``.xlsx`` export as TAB-separated text (numbers in full)."""
    try:
        import openpyxl

        wb = openpyxl.load_workbook(p, read_only=True, data_only=True)
    except Exception as exc:  # openpyxl raises many types for a broken file
        raise InputFileError(p, f"is not a readable .xlsx workbook ({exc.__class__.__name__})",
                             "save the export again as .xlsx, or as CSV/text") from None
    try:
        ws = wb.worksheets[0]
        lines = []
        for row in guard.capped_rows(ws.iter_rows(values_only=True), p):
            cells = ["" if v is None else repr(v) if isinstance(v, float) else str(v)
                     for v in row]
            lines.append("\t".join(c.replace("\t", " ").replace("\n", " ") for c in cells))
    finally:
        wb.close()
    return "\n".join(lines)


def read_curve(path: Path | str, format: str | None = None, *, encoding: str | None = None,
               block: int | None = None, columns: dict[str, str] | None = None,
               units: dict[str, str] | None = None, delimiter: str | None = None,
               decimal: str | None = None, history: bool = False, wide: str | None = None
               ) -> RawCurve:
    """Read one force-elongation (or stress-strain) export.

    Parameters
    ----------
    path : path-like
        The export file (text/CSV of any vendor layout, or ``.xlsx``: first sheet).
    format : str, optional
        Reader name (see :data:`READERS`); detected when omitted.
    encoding, block, delimiter, decimal : optional
        Override detection; ``block`` is 1-based.
    columns : dict, optional
        Channel -> column name, for channels ``time``, ``force``, ``elongation``,
        ``strain``, ``stress``.
    units : dict, optional
        Channel -> unit, overriding units found in the file.
    history : bool
        A loading history (``ligfit predict --history``): time and elongation are enough,
        no force column is needed.
    wide : str, optional
        A table with one column per curve (``[import] wide = "stress"``): ``path`` ends in
        ``#column``, the column of that channel to read.  Without ``wide`` a ``#column``
        suffix is still read, its channel judged from the column's name.

    Returns
    -------
    RawCurve
        ``details`` holds what :func:`ligfit.io.inspect` reports (encoding, separators,
        every channel and why it was or was not used).
    """
    p = Path(path)
    fragment = None
    if not p.exists() and "#" in p.name:  # 'table.csv#stress_MPa_1pct_per_min'
        file_part, _, fragment = str(path).rpartition("#")
        p = Path(file_part)
    elif wide:
        raise InputFileError(p, f"[import] wide = \"{wide}\" reads one column per specimen, "
                             "but this file name names no column",
                             f"write the file as \"{p.name}#COLUMN\" in the sheet")
    if p.is_dir():
        raise InputFileError(p, "is a directory, not a curve file",
                             "give the path of the export file inside it")
    xlsx = p.suffix.lower() in {".xlsx", ".xlsm"}
    # what it is, bounded (guard.py); a text file with a NUL byte early is refused unread
    raw = guard.read_bytes(p, "curve file", text=not xlsx, binary_ok=(TDMS_MAGIC,))
    head_bytes = raw[:65536]  # for a mojibake hint
    tdms = None
    if raw[:4] == TDMS_MAGIC:
        # a mapping "Group/Channel" names the group to read and the channel in it
        groups = sorted({v.split("/", 1)[0] for v in (columns or {}).values() if "/" in v})
        if len(groups) > 1:
            raise InputFileError(p, f"the column mapping names channels of {len(groups)} TDMS "
                                 f"groups ({', '.join(groups)})", "map channels of one group")
        tdms = read_tdms_table(p, block, groups[0] if groups else None)
        if groups and columns:
            columns = {k: v.split("/", 1)[1] if "/" in v else v for k, v in columns.items()}
        text, enc = "", "TDMS (binary, read with npTDMS)"
    elif raw[:4] == b"PK\x03\x04" and xlsx:
        guard.check_xlsx(p, "curve workbook")
        text, enc = _xlsx_text(p), "xlsx workbook (first sheet)"
    else:
        guard.check_columns(raw, p)
        text, enc = decode_detected(raw, p, encoding)
    del raw  # one copy of a large export in memory, not two
    if tdms is not None:
        reader, reason = READERS["generic"], "a NI TDMS file (channels by name and unit_string)"
    elif format:
        reader, reason = get_reader(format), "named (--format, or the sheet's or manifest's format)"
    else:
        reader, reason = detect_reader_why(text)
    if reader.name == "canonical" and not columns and not units and block is None:
        fast = _read_canonical(text, p)
        if fast is not None:
            d = dict(fast.details, encoding=enc, reason=reason)
            return RawCurve(**{**fast.__dict__, "details": d})
    declared = _mts_declared(text)
    if decimal is None and "decimal" in declared:
        decimal = declared["decimal"]
    table = tdms if tdms is not None else find_table(text, p, block=block, delimiter=delimiter,
                                                    decimal=decimal)
    columns = dict(columns or {})
    if fragment is not None:
        channel = wide or channel_of(fragment)
        if channel is None:
            raise InputFileError(p, f"the column '{fragment}' named after '#' is not a time, "
                                 "force, elongation, strain or stress column by its name",
                                 "set [import] wide = \"stress\" (or the channel it holds)")
        columns[channel] = fragment
    found, why, ambiguous = _identify(table, reader, columns, p)
    unit_notes: list[str] = []
    if not ("force" in found and "elongation" in found) and not (
            "stress" in found and "strain" in found):
        unit_notes = _roles_from_units(table, found, why)
    garbled = mojibake_hint(head_bytes, table.names, enc) if table.names else ""
    has_fe = "force" in found and "elongation" in found
    has_ss = "stress" in found and "strain" in found
    # force against strain (percent or fraction): elongation is strain x L0 (study.py)
    has_fs = "force" in found and "strain" in found
    if history and not ("time" in found and "elongation" in found):
        missing = [c for c in ("time", "elongation") if c not in found]
        raise InputFileError(
            p, f"a loading history needs time and elongation columns; no {' or '.join(missing)}"
            f" column was recognised among [{', '.join(table.names) or 'unnamed columns'}]",
            "name them time_s and elongation_mm (or e.g. 'Time (s)', 'Extension (mm)')")
    required = ({"time", "elongation"} if history else set()) | (
        {"force", "elongation"} if has_fe or not (has_ss or has_fs) else
        {"stress", "strain"} if has_ss else {"force", "strain"})
    for channel, same_cols in ambiguous.items():
        if channel not in required or channel in columns:
            continue
        cols = ", ".join(f"'{table.names[i]}'" for i in same_cols)
        raise InputFileError(
            p, f"{len(same_cols)} columns hold {channel} ({cols}): ligfit will not pick one",
            f"choose one in the manifest, [import] columns = {{{channel} = "
            f"\"{table.names[same_cols[1]]}\"}} (or --columns {channel}=...), or read one "
            f"curve per column: [import] wide = \"{channel}\" and file = "
            f"\"{p.name}#{table.names[same_cols[0]]}\" in each sheet row")
    for channel, same_cols in ambiguous.items():
        if channel in found and channel not in required and channel not in columns:
            for i in same_cols:
                why[i] = (f"one of {len(same_cols)} {channel} columns (not required: force and "
                          "elongation are used)")
            del found[channel]
    if not (has_fe or has_ss or has_fs or history):
        missing = [c for c in ("force", "elongation") if c not in found]
        if "force" in missing and "stress" in found:
            missing = ["strain"] if "strain" not in found else missing
        examples = {"force": '"Load"', "elongation": '"Extension"', "strain": '"Strain"'}
        hint = (f"name the column in the manifest, e.g. [import.columns] {missing[0]} = "
                f"{examples[missing[0]]} (a strain column, in % or as a fraction, may stand "
                "for elongation: it is multiplied by length_mm)")
        if garbled:
            hint = f"{garbled}; or {hint}"
        raise InputFileError(
            p, f"no {' or '.join(missing)} column was recognised among "
            f"[{', '.join(table.names) or 'unnamed columns'}]", hint)
    channels: dict[str, np.ndarray] = {}
    colnames: dict[str, str] = {}
    units_read: dict[str, str] = {}
    notes: list[str] = list(table.notes)  # e.g. a data block of comparable size ignored
    notes += unit_notes
    if garbled:
        notes.append(garbled)
    conversions: list[str] = []
    for channel, idx in found.items():
        if "set-point/command channel, used" in why.get(idx, ""):
            notes.append(f"{channel} column '{table.names[idx]}' is a set-point/command channel "
                         "(no measured one in the file): check the export")
    for channel, idx in list(found.items()):
        unit_row = table.units[idx] if idx < len(table.units) else ""
        name, unit_in_name = split_name_unit(table.names[idx], unit_row)
        unit = (units or {}).get(channel) or unit_in_name or unit_row or None
        if unit is None:
            unit = U.BASE_UNIT[QUANTITY[channel]]
            notes.append(f"no unit given for {channel} column '{table.names[idx]}': "
                         f"assumed {unit or 'fraction'}")
        try:
            f = U.factor(QUANTITY[channel], unit)
        except UnitError as exc:
            needed = (channel in ("force", "elongation") or not has_fe) and channel != "time"
            if not needed:  # a channel ligfit does not need: ignore it, say so
                del found[channel]
                why[idx] = f"unit '{unit}' is not a known {QUANTITY[channel]} unit (not needed)"
                notes.append(f"{channel} column '{table.names[idx]}' ignored: {why[idx]}")
                continue
            example = U.BASE_UNIT[QUANTITY[channel]] or "%"  # mm for elongation, N for force
            raise InputFileError(p, str(exc).split(";")[0] + f" (column '{table.names[idx]}')",
                                 "set the unit in the manifest, e.g. [import.units] "
                                 f"{channel} = \"{example}\"") from None
        channels[channel] = table.data[:, idx] * f
        colnames[channel] = table.names[idx]
        units_read[channel] = unit
        if f != 1.0:
            conversions.append(f"{channel}: {U.nfkc(unit).strip('()[] ')} x {f:g} -> "
                               f"{U.BASE_UNIT[QUANTITY[channel]] or 'fraction'}")
    info = []
    role = {i: c for c, i in found.items()}
    for i, nm in enumerate(table.names):
        lo, hi = _range(table.data[:, i]) if i < table.data.shape[1] else (np.nan, np.nan)
        unit_row = table.units[i] if i < len(table.units) else ""
        unit = units_read.get(role.get(i, ""), "") or split_name_unit(nm, unit_row)[1] \
            or unit_row
        info.append(ChannelInfo(
            column=i + 1, name=nm, unit=U.nfkc(unit or ""), role=role.get(i, "ignored"),
            why=why.get(i, ""), minimum=lo, maximum=hi))
    details = {"encoding": enc, "reason": reason, "delimiter": table.delimiter,
               "decimal": table.decimal, "declared": declared, "first_data_line":
               table.first_data_line, "rows": int(table.data.shape[0]),
               "blocks": table.n_blocks, "channels": info, "conversions": conversions}
    meta = {k: v for k, v in table.metadata.items() if not re.match(r"MTS\s*793\|", k)}
    source = f"{p}#{fragment}" if fragment is not None else str(p)
    return RawCurve(source=source, reader=reader.name, channels=channels, columns=colnames,
                    units_as_read=units_read, metadata=meta, notes=tuple(notes),
                    details=details)
