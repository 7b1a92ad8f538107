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

:func:`read_curve` runs the steps of reading, each its own function: open and decode
the file (text, ``.xlsx`` or TDMS), choose the layout (:mod:`ligfit.io.layouts`; a clean
canonical CSV takes the fast path of :mod:`ligfit.io.canonical`), find
the table (:mod:`ligfit.io.text`), give the columns their roles (:mod:`ligfit.io.channels`),
check that the required channels are there and unambiguous, convert units
(:mod:`ligfit.io.units`), and record what was read for ``ligfit inspect``.  The names of
those modules that outside code imports from here are re-exported.
"""

from __future__ import annotations

import re
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from ..core.errors import InputFileError, UnitError
from . import guard
from . import units as U  # noqa: N812
from .canonical import read_canonical
from .channels import (
    QUANTITY,
    STRETCH_NAME,
    ChannelInfo,
    channel_of,
    identify,
    norm_name,
    roles_from_units,
    split_name_unit,
)
from .decoding import decode_detected, mojibake_hint
from .layouts import READERS, detect_reader_why, get_reader
from .raw import RawCurve, finite_range
from .tdms import TDMS_MAGIC, read_tdms_table
from .text import find_table
from .xlsx import worksheet_rows

if TYPE_CHECKING:  # annotations only (issue 38: the import chain)
    from .layouts import Reader
    from .text import Table

__all__ = ["read_curve"]

_EXAMPLES = {"force": '"Load"', "elongation": '"Extension"', "strain": '"Strain"'}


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


def _xlsx_text(p: Path) -> str:
    """The first sheet of an ``.xlsx`` export as TAB-separated text (numbers in full; line
    N is the worksheet's row N)."""
    return "\n".join("\t".join(c.replace("\t", " ").replace("\n", " ") for c in cells)
                     for _, cells in worksheet_rows(p, "curve workbook"))


@dataclass(frozen=True)
class _Export:
    """A curve file opened: its text (empty for TDMS), how it was decoded, and the table of
    a TDMS file (read directly, no text)."""

    text: str
    encoding: str
    head: bytes  # the first 64 kB, for a mojibake hint
    tdms: Table | None
    columns: dict[str, str] | None  # the column mapping (TDMS group prefixes removed)


def _file_and_column(path: Path | str, wide: str | None) -> tuple[Path, str | None]:
    """The file of ``path`` and the column a ``#column`` suffix names (None without one).

    Raises
    ------
    InputFileError
        For ``wide`` without a ``#column`` suffix, and for a directory.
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
    return p, fragment


def _read_tdms(p: Path, block: int | None, columns: dict[str, str] | None
               ) -> tuple[Table, dict[str, str] | None]:
    """The table of a TDMS file and the column mapping without its ``Group/`` prefixes.

    A mapping ``"Group/Channel"`` names the group to read and the channel in it.
    """
    groups = sorted({v.split("/", 1)[0] for v in (columns or {}).values() if "/" in v})
    if len(groups) > 1:
        raise InputFileError(p, f"the column mapping names channels of {len(groups)} TDMS "
                             f"groups ({', '.join(groups)})", "map channels of one group")
    table = read_tdms_table(p, block, groups[0] if groups else None)
    if groups and columns:
        columns = {k: v.split("/", 1)[1] if "/" in v else v for k, v in columns.items()}
    return table, columns


def _open_export(p: Path, columns: dict[str, str] | None, block: int | None,
                 encoding: str | None) -> _Export:
    """Read a curve file within the read limits (:mod:`ligfit.io.guard`) and decode it.

    A text file with a NUL byte early is refused unread; an ``.xlsx`` workbook becomes
    TAB-separated text of its first sheet; a TDMS file is read into a table at once.
    """
    xlsx = p.suffix.lower() in {".xlsx", ".xlsm"}
    raw = guard.read_bytes(p, "curve file", text=not xlsx, binary_ok=(TDMS_MAGIC,))
    head = raw[:65536]
    if raw[:4] == TDMS_MAGIC:
        tdms, columns = _read_tdms(p, block, columns)
        return _Export("", "TDMS (binary, read with npTDMS)", head, tdms, columns)
    if raw[:4] == b"PK\x03\x04" and xlsx:
        guard.check_xlsx(p, "curve workbook")
        return _Export(_xlsx_text(p), "xlsx workbook (first sheet)", head, None, columns)
    guard.check_columns(raw, p)
    text, enc = decode_detected(raw, p, encoding)
    return _Export(text, enc, head, None, columns)


def _choose_reader(export: _Export, format: str | None) -> tuple[Reader, str]:
    """The layout to read with and why: TDMS is generic, a named one wins, else detected."""
    if export.tdms is not None:
        return READERS["generic"], "a NI TDMS file (channels by name and unit_string)"
    if format:
        return get_reader(format), "named (--format, or the sheet's or manifest's format)"
    return detect_reader_why(export.text)


def _with_fragment(columns: dict[str, str] | None, fragment: str | None, wide: str | None,
                   p: Path) -> dict[str, str]:
    """The column mapping plus the ``#column`` of the file name, as its channel
    (``wide``, else judged from the column's name)."""
    out = dict(columns or {})
    if fragment is None:
        return out
    channel = wide or channel_of(fragment)
    if channel is None:
        raise InputFileError(p, f"the column '{fragment}' named after '#' is not a time, "
                             "force, elongation, strain or stress column by its name",
                             "set [import] wide = \"stress\" (or the channel it holds)")
    out[channel] = fragment
    return out


def _locate_table(export: _Export, p: Path, block: int | None, delimiter: str | None,
                  decimal: str | None) -> tuple[Table, dict[str, str]]:
    """The export's data table (:func:`ligfit.io.text.find_table`; a TDMS file's as read)
    and the separators its first line declares (MTS 793: the decimal mark, unless given)."""
    declared = _mts_declared(export.text)
    if decimal is None and "decimal" in declared:
        decimal = declared["decimal"]
    if export.tdms is not None:
        return export.tdms, declared
    return find_table(export.text, p, block=block, delimiter=delimiter, decimal=decimal), declared


def _roles(table: Table, prefer: Mapping[str, tuple[str, ...]], columns: Mapping[str, str],
           p: Path) -> tuple[dict[str, int], dict[int, str], dict[str, list[int]], list[str]]:
    """The columns' roles by name (:func:`ligfit.io.channels.identify`), completed from the
    units (:func:`ligfit.io.channels.roles_from_units`, with its notes) when the names give
    neither force and elongation nor stress and strain."""
    found, why, ambiguous = identify(table, prefer, columns, p)
    if ("force" in found and "elongation" in found) or ("stress" in found and "strain" in found):
        return found, why, ambiguous, []
    return found, why, ambiguous, roles_from_units(table, found, why)


def _column_list(table: Table) -> str:
    return ", ".join(table.names) or "unnamed columns"


def _required(found: Mapping[str, int], history: bool, table: Table, p: Path) -> set[str]:
    """The channels a curve needs: force and elongation, else stress and strain, else force
    and strain (elongation = strain x L0, see :func:`ligfit.io.curve_from_raw`); a loading
    history (``history``) needs time and elongation.

    Raises
    ------
    InputFileError
        For a loading history without a time or an elongation column.
    """
    has_fe = "force" in found and "elongation" in found
    has_ss = "stress" in found and "strain" in found
    has_fs = "force" in found and "strain" in found
    if history and not ("time" in found and "elongation" in found):
        missing = [c for c in ("time", "elongation") if c not in found]
        raise InputFileError(
            p, f"a loading history needs time and elongation columns; no {' or '.join(missing)}"
            f" column was recognised among [{_column_list(table)}]",
            "name them time_s and elongation_mm (or e.g. 'Time (s)', 'Extension (mm)')")
    return ({"time", "elongation"} if history else set()) | (
        {"force", "elongation"} if has_fe or not (has_ss or has_fs) else
        {"stress", "strain"} if has_ss else {"force", "strain"})


def _settle_ambiguous(ambiguous: Mapping[str, list[int]], required: set[str],
                      columns: Mapping[str, str], found: dict[str, int], why: dict[int, str],
                      table: Table, p: Path) -> None:
    """Refuse several columns of a required channel; drop a channel not required.

    A channel several columns could be (:func:`ligfit.io.channels.identify`) is refused
    when it is required and not named in the column mapping; one not required is removed
    from ``found`` and each of its columns' ``why`` says so (both updated in place).
    """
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


def _missing_channels_error(found: Mapping[str, int], table: Table, garbled: str, p: Path
                            ) -> InputFileError:
    """The error for an export with neither force and elongation nor stress and strain,
    naming the first missing channel's manifest key (and a mojibake hint first)."""
    missing = [c for c in ("force", "elongation") if c not in found]
    if "force" in missing and "stress" in found:
        missing = ["strain"] if "strain" not in found else missing
    hint = (f"name the column in the manifest, e.g. [import.columns] {missing[0]} = "
            f"{_EXAMPLES[missing[0]]} (a strain column, in % or as a fraction, may stand "
            "for elongation: it is multiplied by length_mm)")
    if garbled:
        hint = f"{garbled}; or {hint}"
    return InputFileError(p, f"no {' or '.join(missing)} column was recognised among "
                          f"[{_column_list(table)}]", hint)


def _command_notes(found: Mapping[str, int], why: Mapping[int, str], table: Table
                   ) -> list[str]:
    """A note for each channel read from a set-point/command column (no measured one)."""
    return [f"{channel} column '{table.names[idx]}' is a set-point/command channel "
            "(no measured one in the file): check the export"
            for channel, idx in found.items()
            if "set-point/command channel, used" in why.get(idx, "")]


def _unit_of(table: Table, idx: int, channel: str, units: Mapping[str, str] | None
             ) -> tuple[str, str]:
    """The unit of column ``idx`` read as ``channel``, and a note when none was given.

    Precedence: the ``units`` mapping, the unit in the name, the unit row; else the
    channel's base unit (N, mm, s, fraction, MPa), with a note that it was assumed.
    """
    unit_row = table.units[idx] if idx < len(table.units) else ""
    unit_in_name = split_name_unit(table.names[idx], unit_row)[1]
    unit = (units or {}).get(channel) or unit_in_name or unit_row or None
    if unit is not None:
        return unit, ""
    unit = U.BASE_UNIT[QUANTITY[channel]]
    return unit, (f"no unit given for {channel} column '{table.names[idx]}': "
                  f"assumed {unit or 'fraction'}")


@dataclass
class _Converted:
    """The channels of a table in ligfit units, with what was read and done."""

    channels: dict[str, np.ndarray] = field(default_factory=dict)
    columns: dict[str, str] = field(default_factory=dict)  # channel -> column name
    units: dict[str, str] = field(default_factory=dict)  # channel -> unit as read
    conversions: list[str] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)


def _convert(table: Table, found: dict[str, int], why: dict[int, str],
             units: Mapping[str, str] | None, has_fe: bool, p: Path) -> _Converted:
    """Each found channel's column times its unit's factor to ligfit's unit.

    A channel ligfit does not need (time; stress or strain beside force and elongation)
    whose unit is unknown is dropped from ``found`` with a note (``why`` updated).

    Raises
    ------
    InputFileError
        For an unknown unit of a needed channel, naming the column and the manifest key.
    """
    out = _Converted()
    for channel, idx in list(found.items()):
        unit, note = _unit_of(table, idx, channel, units)
        if note:
            out.notes.append(note)
        try:
            f = U.factor(QUANTITY[channel], unit)
        except UnitError as exc:
            needed = (channel in ("force", "elongation") or not has_fe) and channel != "time"
            if not needed:  # a channel ligfit does not need: ignore it, say so
                del found[channel]
                why[idx] = f"unit '{unit}' is not a known {QUANTITY[channel]} unit (not needed)"
                out.notes.append(f"{channel} column '{table.names[idx]}' ignored: {why[idx]}")
                continue
            example = U.BASE_UNIT[QUANTITY[channel]] or "%"  # mm for elongation, N for force
            raise InputFileError(p, str(exc).split(";")[0] + f" (column '{table.names[idx]}')",
                                 "set the unit in the manifest, e.g. [import.units] "
                                 f"{channel} = \"{example}\"") from None
        out.channels[channel] = table.data[:, idx] * f
        if channel == "strain":
            _stretch(out, table, idx, unit, has_fe, p)
        out.columns[channel] = table.names[idx]
        out.units[channel] = unit
        if f != 1.0:
            out.conversions.append(f"{channel}: {U.nfkc(unit).strip('()[] ')} x {f:g} -> "
                                   f"{U.BASE_UNIT[QUANTITY[channel]] or 'fraction'}")
    return out


#: A strain column whose first values lie in this range (no % unit) starts near 1: a
#: stretch L/L0, not a strain.
STRETCH_START = (0.8, 1.25)


def _stretch(out: _Converted, table: Table, idx: int, unit: str, has_fe: bool, p: Path
             ) -> None:
    """A strain channel that is a stretch L/L0: converted to strain (``- 1``) with a note
    when its name or unit says so; refused with the fix when it only starts near 1 and it
    is needed (a note when it is not: force and elongation are used)."""
    name = table.names[idx]
    values = out.channels["strain"]
    if STRETCH_NAME.search(norm_name(split_name_unit(name)[0])) or U.is_stretch_unit(unit):
        out.channels["strain"] = values - 1.0
        out.notes[:] = [n for n in out.notes  # a stretch has no unit: no 'assumed' note
                        if not n.startswith(f"no unit given for strain column '{name}'")]
        out.notes.append(f"strain column '{name}' is a stretch L/L0: converted to strain = "
                         "stretch - 1")
        return
    finite = values[np.isfinite(values)]
    if finite.size < 3 or "%" in unit or U.normalise_unit(unit) in ("percent", "pct"):
        return
    start = float(np.median(finite[: min(5, finite.size)]))
    lo, hi = STRETCH_START
    if not (lo <= start <= hi and float(finite.min()) > 0.5):
        return
    what = (f"strain column '{name}' starts at {start:.3g}: a strain of {start:.0%} at the "
            "start of a test is not plausible, so it looks like a stretch L/L0")
    fix = ("if it is a stretch, set [import.units] strain = \"stretch\" in the manifest (or "
           "name the column 'stretch'): it is then read as strain = stretch - 1; if it is a "
           "strain in %, set strain = \"%\"")
    if has_fe:
        out.notes.append(f"{what} (not used: force and elongation are read); {fix}")
        return
    raise InputFileError(p, what, fix)


def _channel_infos(table: Table, found: Mapping[str, int], why: Mapping[int, str],
                   units_read: Mapping[str, str]) -> list[ChannelInfo]:
    """Every column of the table with its unit, role, why and range (for inspect)."""
    info = []
    role = {i: c for c, i in found.items()}
    for i, nm in enumerate(table.names):
        lo, hi = finite_range(table.data[:, i]) if i < table.data.shape[1] else (np.nan, np.nan)
        unit_row = table.units[i] if i < len(table.units) else ""
        unit = units_read.get(role.get(i, ""), "") or split_name_unit(nm, unit_row)[1] \
            or unit_row
        info.append(ChannelInfo(
            column=i + 1, name=nm, unit=U.nfkc(unit or ""), role=role.get(i, "ignored"),
            why=why.get(i, ""), minimum=lo, maximum=hi))
    return info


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
    p, fragment = _file_and_column(path, wide)
    export = _open_export(p, columns, block, encoding)
    columns = export.columns
    reader, reason = _choose_reader(export, format)
    if reader.name == "canonical" and not columns and not units and block is None:
        fast = read_canonical(export.text, p)
        if fast is not None:
            d = dict(fast.details, encoding=export.encoding, reason=reason)
            return RawCurve(**{**fast.__dict__, "details": d})
    table, declared = _locate_table(export, p, block, delimiter, decimal)
    columns = _with_fragment(columns, fragment, wide, p)
    found, why, ambiguous, unit_notes = _roles(table, reader.prefer, columns, p)
    garbled = mojibake_hint(export.head, table.names, export.encoding) if table.names else ""
    has_fe = "force" in found and "elongation" in found
    has_pair = has_fe or ("stress" in found and "strain" in found) or (
        "force" in found and "strain" in found)
    required = _required(found, history, table, p)
    _settle_ambiguous(ambiguous, required, columns, found, why, table, p)
    if not (has_pair or history):
        raise _missing_channels_error(found, table, garbled, p)
    notes = [*table.notes, *unit_notes, *([garbled] if garbled else []),
             *_command_notes(found, why, table)]  # table.notes: e.g. a block ignored
    conv = _convert(table, found, why, units, has_fe, p)
    details = {"encoding": export.encoding, "reason": reason, "delimiter": table.delimiter,
               "decimal": table.decimal, "declared": declared, "first_data_line":
               table.first_data_line, "rows": int(table.data.shape[0]),
               "blocks": table.n_blocks, "channels": _channel_infos(table, found, why, conv.units),
               "conversions": conv.conversions}
    meta = {k: v for k, v in table.metadata.items() if not re.match(r"MTS\s*793\|", k)}
    source = f"{p}#{fragment}" if fragment is not None else str(p)
    return RawCurve(source=source, reader=reader.name, channels=conv.channels,
                    columns=conv.columns, units_as_read=conv.units, metadata=meta,
                    notes=tuple(notes + conv.notes), details=details)
