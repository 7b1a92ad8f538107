"""Channel roles: which column of an export is time, force, elongation, strain or stress.

A column's role comes from its name (:data:`CHANNELS`, in several languages; the exact
name first, then a whole word in it), from the manifest's column mapping, or, when no
name says it, from its unit (:func:`roles_from_units`).  Names carry their unit in
brackets, after ``in`` or as a suffix (:func:`split_name_unit`).  A set-point/command or
extensometer channel is used only when no measured machine channel exists, and several
columns of one quantity are reported, never silently picked (:func:`identify`).
"""

from __future__ import annotations

import re
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from ..core.errors import InputFileError
from . import units as U  # noqa: N812

if TYPE_CHECKING:  # annotations only (issue 38: the import chain)
    from .text import Table

# Channel names, normalised (NFKC, case-folded, unit removed).  Order = preference.
CHANNELS: dict[str, tuple[str, ...]] = {
    "time": ("time_s", "time", "test time", "elapsed time", "zeit", "prüfzeit", "testzeit",
             "versuchszeit", "laufzeit", "時間", "経過時間", "試験時間", "time sec",
             "时间", "试验时间", "시간", "время", "время испытания"),
    "force": ("force_n", "force", "load", "axial force", "standardkraft", "kraft",
              "prüfkraft", "試験力", "荷重", "tensile load", "axial load", "load cell",
              "力", "负荷", "试验力", "하중", "сила", "нагрузка", "усилие"),
    "elongation": ("elongation_mm", "elongation", "extension", "displacement",
                   "axial displacement", "crosshead", "crosshead displacement", "position",
                   "stroke", "machine displacement", "machine", "maschine", "maschinenweg",
                   "standardweg", "traversenweg", "weg", "verlängerung",
                   "längenänderung", "ストローク", "変位", "伸び", "deformation",
                   "位移", "变形", "伸长", "변위", "удлинение", "перемещение",
                   "абсолютная деформация", "абсолютное удлинение",
                   "clip-gauge", "clip gauge", "extensometer"),  # last: used only alone
    "strain": ("engineering strain", "strain", "tensile strain", "nominal strain",
               "dehnung", "ひずみ", "歪み", "歪", "应变", "변형률",
               "относительная деформация", "деформация",
               # a stretch L/L0: read as strain = stretch - 1, with a note
               "stretch", "stretch ratio", "λ", "lambda", "l/l0"),
    "stress": ("engineering stress", "stress", "tensile stress", "nominal stress", "spannung",
               "応力", "应力", "응력", "напряжение"),
}
QUANTITY = {"time": "time", "force": "force", "elongation": "length", "strain": "strain",
            "stress": "stress", "local_strain": "strain"}
#: Command / set-point / target channels: never chosen when a measured one exists.
COMMAND = re.compile(r"sollwert|\bsoll\b|set ?point|\bcommand|\bdemand|\btarget|目標|指令",
                     re.I)
#: Names of a stretch (L/L0) column: read as strain = stretch - 1.
STRETCH_NAME = re.compile(r"stretch|^λ|^lambda|l/l0", re.I)
#: Extensometer channels: used for elongation only when the manifest names them.
EXTENSOMETER = re.compile(r"clip|extenso|feindehnung|video|laser|\bdic\b|伸び計", re.I)
#: A strain measured on the specimen itself (extensometer, clip gauge, video, DIC, laser, or
#: Bluehill's numbered strain channels ``Tensile strain (Strain 1)``): the local strain read
#: beside the crosshead elongation (:func:`local_strain_column`).
LOCAL_STRAIN = re.compile(r"extenso|clip|video|laser|\bdic\b|optical|\blocal\b|\bgauge\b|"
                          r"\bstrain\s*\d|\bdehnung\s*\d|feindehnung|ひずみ計|伸び計", re.I)
#: A strain word in a column name (several languages).
STRAIN_WORD = re.compile(r"strain|dehnung|ひずみ|歪|应变|변형률|деформац", re.I)
#: A strain computed from the crosshead (``Tensile strain (Extension)``): not a local strain.
CROSSHEAD_STRAIN = re.compile(r"extension|crosshead|displacement|position|stroke|machine|"
                              r"traverse|maschine|standardweg", re.I)
#: a unit written as the name's last ``_`` part (``force_mN``, ``time_s``, ``stress_kPa``):
#: any unit :func:`ligfit.io.units.is_unit` reads (the SI grammar or the unit table), or
#: ``percent``/``pct``
_SUFFIX_UNIT = re.compile(r"_([^\W_\d][^\W_]{0,7}|%)$")
#: a rate written into a name (``stress_MPa_0.1pct_per_min``, ``load_N_5mm/min``): a
#: qualifier of the column, not its unit
_RATE_IN_NAME = re.compile(r"[_\s]+(?:\d+(?:[.,]\d+)?)\s*(?:pct|percent|%|mm|in|um|μm)?"
                           r"(?:_?per_?|/)(?:s|sec|min|h|hr)$", re.I)
_SUFFIX_WORDS = {"percent": "%", "pct": "%"}
_BRACKET_UNIT = re.compile(r"\s*[\(\[]([^\)\]]*)[\)\]]\s*$")
_IN_UNIT = re.compile(r"\s+in\s+(\S+)$", re.I)
_COMMA_UNIT = re.compile(r"\s*,\s*(\S+)$")  # 'Время, с', 'Сила, Н' (Russian exports)
_ALL_SYNONYMS = {syn for syns in CHANNELS.values() for syn in syns}


def _suffix_unit(name: str) -> str | None:
    """The unit a name ends in after ``_`` (``force_mN`` -> ``mN``), else None."""
    m = _SUFFIX_UNIT.search(name)
    if m is None:
        return None
    u = m.group(1)
    return u if u.casefold() in _SUFFIX_WORDS or U.is_unit(u) else None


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
        qualifier = norm_name(inner) in _ALL_SYNONYMS or (bool(unit_row) and not U.is_unit(inner))
        if not qualifier:
            return n[: m.start()].strip(), inner
        return n, None
    for pattern in (_IN_UNIT, _COMMA_UNIT):
        m = pattern.search(n)
        if m and U.is_unit(m.group(1)):
            return n[: m.start()].strip(), m.group(1)
    suffix = _suffix_unit(_RATE_IN_NAME.sub("", n))
    if suffix:
        return n, _SUFFIX_WORDS.get(suffix.casefold(), suffix)
    return n, None


def quantity_key(name: str, unit_row: str | None = None) -> str:
    """A column's name without its unit and any rate in it (``stress_MPa_1pct_per_min`` ->
    ``stress``): columns with one key hold the same quantity."""
    n = _RATE_IN_NAME.sub("", U.nfkc(name).strip().strip('"'))
    base, unit = split_name_unit(n, unit_row)
    if unit is not None and _suffix_unit(base):
        base = _SUFFIX_UNIT.sub("", base)
    return norm_name(base)


def channel_of(name: str) -> str | None:
    """The channel (``stress``, ``force`` ...) whose names ``name`` matches, else None."""
    key = quantity_key(name)
    for channel in ("stress", "strain", "force", "elongation", "time"):
        if any(key == syn or re.search(rf"(^|\W){re.escape(syn)}($|\W)", key)
               for syn in CHANNELS[channel]):
            return channel
    return None


def norm_name(name: str) -> str:
    """A name as names are compared: NFKC, ``_`` as a space, case-folded, one space."""
    return re.sub(r"\s+", " ", U.nfkc(name).replace("_", " ").casefold()).strip()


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
class _Columns:
    """The columns of a table as the role finder compares them (one entry per column)."""

    names: list[str]  # without the unit
    normed: list[str]  # compared form (:func:`norm_name`)
    keys: list[str]  # quantity key (:func:`quantity_key`)
    command: list[bool]  # a set-point/command channel
    extenso: list[bool]  # an extensometer channel

    @classmethod
    def of(cls, table: Table) -> _Columns:
        """The compared forms of ``table``'s column names (unit row taken into account)."""
        unit_rows = [table.units[i] if i < len(table.units) else None
                     for i in range(len(table.names))]
        names = [split_name_unit(n, u)[0] for n, u in zip(table.names, unit_rows, strict=True)]
        normed = [norm_name(n) for n in names]
        return cls(names=names, normed=normed,
                   keys=[quantity_key(n, u) for n, u in zip(table.names, unit_rows, strict=True)],
                   command=[bool(COMMAND.search(n)) for n in normed],
                   extenso=[bool(EXTENSOMETER.search(n)) for n in normed])


def _mapped_columns(table: Table, cols: _Columns, mapping: Mapping[str, str], path: Path
                    ) -> tuple[dict[str, int], dict[int, str]]:
    """Channel -> column of the manifest's column mapping (name as in the file, without its
    unit, or as compared), and why each was chosen.

    Raises
    ------
    InputFileError
        When a mapped column is not in the file.
    """
    found: dict[str, int] = {}
    why: dict[int, str] = {}
    for channel, wanted in mapping.items():
        hits = [i for i, n in enumerate(table.names) if n == wanted or cols.names[i] == wanted
                or cols.normed[i] == norm_name(wanted)]
        if not hits:
            raise InputFileError(path, f"the column '{wanted}' mapped to {channel} "
                                 f"is not in the file (columns: {', '.join(table.names)})",
                                 "fix the column mapping in the manifest")
        found[channel] = hits[0]
        why[hits[0]] = "named in the manifest"
    return found, why


def _first_match(cols: _Columns, syns: tuple[str, ...], taken: set[int], allow_command: bool,
                 allow_extenso: bool) -> tuple[int, str] | None:
    """The first free column (and the synonym) matching a synonym of ``syns``, in their
    order: the exact name first, then the synonym as a whole word of the name.

    Only columns whose command/extensometer kind is the allowed one are candidates; a
    ``true ...`` (logarithmic) strain or stress never is.
    """
    ok = [i for i in range(len(cols.normed)) if i not in taken
          and cols.extenso[i] == allow_extenso and cols.command[i] == allow_command
          and not cols.normed[i].startswith("true")]
    for syn in syns:
        hit = next((i for i in ok if cols.normed[i] == syn), None)
        if hit is None:
            hit = next((i for i in ok if re.search(
                rf"(^|\W){re.escape(syn)}($|\W)", cols.normed[i])), None)
        if hit is not None:
            return hit, syn
    return None


def _match_channel(cols: _Columns, syns: tuple[str, ...], taken: set[int]
                   ) -> tuple[int, str, list[int]] | None:
    """The column of one channel by its name, why, and the other columns of its quantity.

    A measured machine channel first; else an extensometer channel; else a
    set-point/command channel (each with a reason that says so).  Other free measured
    columns with the same quantity key (``stress_MPa_1pct_per_min``,
    ``stress_MPa_10pct_per_min``) are returned so the reader can refuse to pick one.
    """
    got = _first_match(cols, syns, taken, False, False)
    if got is not None:
        i, syn = got
        same = [j for j in range(len(cols.keys)) if j != i and j not in taken
                and not cols.command[j] and not cols.extenso[j] and cols.keys[j] == cols.keys[i]]
        return i, f"name matches '{syn}'", same
    got = _first_match(cols, syns, taken, False, True)
    if got is not None:
        return got[0], (f"name matches '{got[1]}'; an extensometer channel, used because no "
                        "machine displacement channel exists"), []
    got = _first_match(cols, syns, taken, True, False)
    if got is not None:
        return got[0], (f"name matches '{got[1]}'; a set-point/command channel, used because "
                        "no measured one exists"), []
    return None


def _why_unused(i: int, cols: _Columns, names: list[str], found: Mapping[str, int]) -> str:
    """Why column ``i`` was given no role, in words (for ``ligfit inspect``)."""
    n = cols.normed[i]
    if cols.command[i]:
        return "set-point/command channel (a measured channel is used)"
    if cols.extenso[i]:
        return ("extensometer channel: used for elongation only when the manifest names "
                "it ([import] columns = {elongation = \"...\"})")
    if n.startswith("true"):
        return "true (logarithmic) strain/stress: engineering values are used"
    hit = next((c for c, j in found.items() if j != i and any(
        re.search(rf"(^|\W){re.escape(s)}($|\W)", n) for s in CHANNELS[c])), None)
    if hit is not None:
        return f"also matches {hit}; '{names[found[hit]]}' is preferred"
    return "not a time, force or elongation channel"


def identify(table: Table, prefer: Mapping[str, tuple[str, ...]], mapping: Mapping[str, str],
             path: Path) -> tuple[dict[str, int], dict[int, str], dict[str, list[int]]]:
    """Give the columns of ``table`` their roles by name.

    Parameters
    ----------
    table : Table
        The export's data table (names and unit row).
    prefer : mapping
        Channel -> names the layout prefers, tried before :data:`CHANNELS`
        (:attr:`ligfit.io.layouts.Reader.prefer`).
    mapping : mapping
        Channel -> column name, from the manifest or ``--columns`` (always wins).
    path : Path
        For error messages only.

    Returns
    -------
    found : dict
        Channel -> 0-based column index.
    why : dict
        Column index -> why it was or was not chosen, for every column.
    ambiguous : dict
        Channel -> the columns of one quantity (:func:`quantity_key`) it could be.
    """
    cols = _Columns.of(table)
    found, why = _mapped_columns(table, cols, mapping, path)
    ambiguous: dict[str, list[int]] = {}
    for channel, syns in CHANNELS.items():
        if channel in found:
            continue
        got = _match_channel(cols, prefer.get(channel, ()) + syns, set(found.values()))
        if got is None:
            continue
        i, reason, same = got
        found[channel] = i
        why[i] = reason
        if same:
            ambiguous[channel] = [i, *same]
    local_strain_column(table, found, why)
    for i in range(len(cols.normed)):
        if i not in why:
            why[i] = _why_unused(i, cols, table.names, found)
    return found, why, ambiguous


def is_local_strain_name(name: str) -> bool:
    """True when a column name says it holds a strain measured on the specimen
    (:data:`LOCAL_STRAIN`), not one computed from the crosshead or a true strain."""
    n = norm_name(name)
    return bool(STRAIN_WORD.search(n) and LOCAL_STRAIN.search(n)
                and not CROSSHEAD_STRAIN.search(n) and not n.startswith("true"))


def local_strain_column(table: Table, found: dict[str, int], why: dict[int, str]) -> None:
    """Give the ``local_strain`` role to the export's extensometer/video strain column.

    Only beside force and a crosshead elongation (otherwise the strain is the record's
    deformation channel); a column named in the manifest (``[import] columns =
    {local_strain = "..."}``) was already given the role.  Of several candidates the first
    is taken and each other's ``why`` names the setting that chooses (``found`` and
    ``why`` updated in place).
    """
    if "local_strain" in found or "force" not in found or "elongation" not in found:
        return
    if EXTENSOMETER.search(norm_name(table.names[found["elongation"]])):
        return  # the elongation is already the extensometer's
    taken = {i for c, i in found.items() if c != "strain"}
    cands = [i for i, n in enumerate(table.names) if i not in taken and is_local_strain_name(n)]
    if not cands:
        return
    i = cands[0]
    if found.get("strain") == i:
        del found["strain"]
    found["local_strain"] = i
    why[i] = ("a strain measured on the specimen (extensometer, video, DIC): the local strain "
              "the material properties are computed from ([analysis] strain_source)")
    for j in cands[1:]:
        why[j] = (f"also a local strain; '{table.names[i]}' is used (choose with [import] "
                  f"columns = {{local_strain = \"{table.names[j]}\"}})")


def roles_from_units(table: Table, found: dict[str, int], why: dict[int, str]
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
                    norm_name(nm)) or EXTENSOMETER.search(norm_name(nm)):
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
