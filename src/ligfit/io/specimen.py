"""One specimen: a sheet row resolved into its curve, geometry, rate, group and metadata.

:func:`specimen_from_row` reads a row's curve and takes its length, area, strain rate
and crosshead speed from the sheet, else from the export's metadata
(:func:`resolve_geometry`, noting where the two disagree), its linear range, group and
declared protocol; :class:`Specimen` is the record.  Assembling the rows into a study is
:mod:`ligfit.io.study`'s job.
"""

from __future__ import annotations

import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ..core.errors import InputFileError
from ..core.findings import relative_text
from .curve import Curve, curve_from_raw
from .readers import read_curve
from .sheet import (
    KNOWN_COLUMNS,
    SHEET_RATE_UNITS,
    exclusion_reason,
    id_key,
    missing_group,
    sheet_number,
)

if TYPE_CHECKING:  # annotations only (issue 38: the import chain)
    from ..core.settings import ImportSettings
    from .raw import RawCurve

AGREEMENT = 0.01  # sheet and export values further apart than this (relative) are flagged
#: the sheet's ``protocol`` values (case-insensitive; empty: detected from the record)
PROTOCOLS = ("", "ramp", "failure", "subfailure", "sub-failure", "load-unload", "cyclic",
             "ramps", "relaxation", "creep")


@dataclass(frozen=True)
class Specimen:
    """A bone-ligament-bone specimen: its curve, geometry, rate and metadata."""

    id: str
    curve: Curve
    length_mm: float
    area_mm2: float
    strain_rate_per_s: float
    crosshead_mm_per_s: float
    group: str
    rupture_site: str = ""
    linear_range_mm: tuple[float, float] | None = None
    metadata: Mapping[str, Any] = field(default_factory=dict)
    geometry_source: str = "sheet"  # where length, area and rate came from
    #: why the specimen is left out of statistics, average curves and fits ("" = kept)
    exclude_reason: str = ""
    #: manual load-bearing zero, elongation on the export's own axis (mm)
    zero_mm: float | None = None
    #: manual failure point, elongation on the export's own axis (mm)
    failure_mm: float | None = None
    #: names of the values set by an overrides file (e.g. ``("linear_start_mm", ...)``)
    overridden: tuple[str, ...] = ()

    @property
    def excluded(self) -> bool:
        """True when the specimen is shown but left out of statistics and fits."""
        return bool(self.exclude_reason)


#: the sheet's crosshead speed and the record's own may differ by this factor before a note
#: (nominal rates are rounded, e.g. 0.83 mm/s over 32 mm is "0.03 1/s": 15 % apart)
SPEED_FACTOR = 1.5


def _recorded_speed_note(curve: Curve, rate: float, v: float) -> str:
    """A warning when the record's own crosshead speed (from its time and elongation columns,
    over the middle of the loading ramp) and the sheet's differ by more than
    :data:`SPEED_FACTOR`: a typo in the sheet's rate (0.3 for 0.03) regroups a specimen."""
    t, x, f = curve.time_s, curve.elongation_mm, curve.force_N
    if t is None or len(x) < 10 or not (v > 0):
        return ""
    k = int(np.argmax(f))  # the loading ramp: up to the peak force
    xs, ts = x[:k + 1], t[:k + 1]
    if xs.size < 10 or not np.ptp(xs) > 0:
        return ""
    lo, hi = xs.min() + 0.1 * np.ptp(xs), xs.min() + 0.9 * np.ptp(xs)
    i, j = int(np.argmax(xs >= lo)), int(np.argmax(xs >= hi))
    if not (j > i and ts[j] > ts[i]):
        return ""
    measured = float((xs[j] - xs[i]) / (ts[j] - ts[i]))
    if not (measured > 0) or max(measured / v, v / measured) <= SPEED_FACTOR:
        return ""
    return (f"strain_rate_per_s {rate:g} (crosshead {v:.4g} mm/s) and the record's own "
            f"crosshead speed {measured:.4g} mm/s (from its time and elongation) disagree by a "
            f"factor {max(measured / v, v / measured):.3g}: a typo in the sheet? (the sheet's "
            "value groups the specimen; fits use the measured history)")


def _lab_rates(sheet: Path, row: int, r: Any) -> tuple[Any, dict[str, str], list[str]]:
    """The row with rates as labs write them (``strain_rate_percent_per_min``,
    ``crosshead_mm_per_min``) converted to ligfit's columns where those are empty.

    Returns the (copied when changed) row, how each converted column came about, and notes
    where both are given and disagree by more than :data:`AGREEMENT` (ligfit's is used).
    """
    notes: list[str] = []
    converted: dict[str, str] = {}  # ligfit column -> how it came from a lab's unit
    for col, target, f in SHEET_RATE_UNITS:
        if str(r.get(col, "")).strip() == "":
            continue
        v_lab = sheet_number(sheet, row, col, r[col])
        if str(r.get(target, "")).strip() != "":
            if abs(float(r[target]) - v_lab * f) > AGREEMENT * abs(v_lab * f):
                notes.append(f"{target} {float(r[target]):.4g} and {col} {v_lab:g} "
                             f"(= {v_lab * f:.4g}) in the sheet disagree ({target} is used)")
            continue
        r = r.copy()
        r[target] = repr(v_lab * f)
        converted[target] = f"sheet {col} {v_lab:g} x {f:.4g}"
    return r, converted, notes


@dataclass
class _Resolution:
    """One row's geometry being resolved: where each value came from, and the notes."""

    sheet: Path
    row: int
    r: Any
    columns: list[str]
    notes: list[str]
    src: dict[str, str] = field(default_factory=dict)

    def given(self, col: str) -> bool:
        """Whether the row has a value in ``col``."""
        return str(self.r.get(col, "")).strip() != ""

    def number(self, col: str) -> float:
        """The row's positive number in ``col`` (its unit, see :data:`~.sheet.COLUMN_UNITS`)."""
        return sheet_number(self.sheet, self.row, col, self.r[col])

    def need(self, col: str, what: str) -> InputFileError:
        """The error for a value neither the sheet nor the export gives."""
        absent = "" if col in self.columns else f" (no {col} column; found " \
            f"{', '.join(self.columns)})"
        return InputFileError(self.sheet, f"{col} is missing{absent} and the export states "
                              f"{what}", f"fill in {col}", f"row {self.row}")

    def compare(self, col: str, sheet_v: float, export_v: float, key: str) -> None:
        """Note a sheet value and an export value further apart than :data:`AGREEMENT`."""
        if abs(sheet_v - export_v) > AGREEMENT * abs(sheet_v):
            self.notes.append(f"{col} {sheet_v:.4g} in the sheet and {export_v:.4g} from the "
                              f"export ({key}) disagree by {abs(export_v / sheet_v - 1):.1%} "
                              "(the sheet's value is used)")


def _length(res: _Resolution, geo: Mapping[str, float], mv: Mapping[str, Any]) -> float:
    """The resting length L0 (mm): the sheet's, else the export's."""
    if res.given("length_mm"):
        L = res.number("length_mm")
        res.src["length_mm"] = "sheet"
        if "length_mm" in geo:
            res.compare("length_mm", L, geo["length_mm"], f"'{mv['length_mm_key']}'")
        return L
    if "length_mm" in geo:
        res.src["length_mm"] = f"export '{mv['length_mm_key']}'"
        return geo["length_mm"]
    raise res.need("length_mm", "no length")


def _area(res: _Resolution, geo: Mapping[str, float], mv: Mapping[str, Any]) -> float:
    """The cross-section area A (mm²): the sheet's, else the export's (stated, from a
    diameter, or width x thickness)."""
    if "area_mm2" in mv:
        how = f"'{mv['area_mm2_key']}'"
    elif "diameter_mm" in mv:
        how = f"'{mv['diameter_mm_key']}' (pi d^2/4)"
    else:
        how = f"'{mv.get('width_mm_key')}' x '{mv.get('thickness_mm_key')}'"
    if res.given("area_mm2"):
        A = res.number("area_mm2")
        res.src["area_mm2"] = "sheet"
        if "area_mm2" in geo:
            res.compare("area_mm2", A, geo["area_mm2"], how)
        return A
    if "area_mm2" in geo:
        res.src["area_mm2"] = f"export {how}"
        return geo["area_mm2"]
    raise res.need("area_mm2", "no area, diameter, or width and thickness")


def _rate_and_speed(res: _Resolution, mv: Mapping[str, Any], L: float) -> tuple[float, float]:
    """The strain rate (1/s) and crosshead speed (mm/s): the sheet's rate (speed = rate x
    L0 unless given), else the sheet's speed / L0, else the export's speed / L0."""
    v_export = mv.get("crosshead_mm_per_s")
    v_key = f"'{mv.get('crosshead_mm_per_s_key')}'"
    if res.given("strain_rate_per_s"):
        rate = res.number("strain_rate_per_s")
        v = res.number("crosshead_mm_per_s") if res.given("crosshead_mm_per_s") else rate * L
        res.src["strain_rate_per_s"] = "sheet"
    elif res.given("crosshead_mm_per_s"):
        v = res.number("crosshead_mm_per_s")
        rate = v / L
        res.src["strain_rate_per_s"] = "sheet crosshead_mm_per_s / L0"
    elif v_export is not None:
        v = float(v_export)
        res.src["strain_rate_per_s"] = f"export {v_key} / L0"
        return v / L, v
    else:
        raise res.need("strain_rate_per_s", "no crosshead rate (or give crosshead_mm_per_s)")
    if v_export is not None:
        res.compare("crosshead_mm_per_s", v, float(v_export), v_key)
    return rate, v


def _source_text(src: dict[str, str], converted: Mapping[str, str]) -> str:
    """Where length, area and rate came from, in words (``geometry_source``), with the
    lab-unit conversions of :func:`_lab_rates` named."""
    for target, how in converted.items():
        if target == "crosshead_mm_per_s" and src.get("strain_rate_per_s", "").startswith(
                "sheet crosshead_mm_per_s"):
            src["strain_rate_per_s"] = f"{how} = crosshead_mm_per_s / L0"
        elif src.get(target) == "sheet":
            src[target] = how
        elif target == "crosshead_mm_per_s":
            src[target] = how
    return "; ".join(f"{k}: {v_}" for k, v_ in src.items())


def resolve_geometry(sheet: Path, row: int, r: Any, raw: RawCurve,
                     columns: list[str]) -> tuple[float, float, float, float, str, list[str]]:
    """Length, area, strain rate and crosshead speed from the sheet, else the export.

    Parameters
    ----------
    sheet : Path
        The specimen sheet (for messages).
    row : int
        The row's number as a spreadsheet shows it (header = 1).
    r : pandas.Series
        The row's cells (strings).
    raw : RawCurve
        The row's export, for the geometry and rate in its metadata.
    columns : list of str
        The sheet's columns (to say which one is absent).

    Returns
    -------
    tuple
        ``(L, A, rate, v, geometry_source, notes)``: mm, mm², 1/s, mm/s, where each came
        from, and notes where a value given in both places differs by more than
        :data:`AGREEMENT` (the sheet's value is used).
    """
    mv = raw.metadata_values()
    r, converted, notes = _lab_rates(sheet, row, r)
    res = _Resolution(sheet, row, r, columns, notes)
    geo = raw.geometry_from_metadata()
    L = _length(res, geo, mv)
    A = _area(res, geo, mv)
    rate, v = _rate_and_speed(res, mv, L)
    return L, A, rate, v, _source_text(res.src, converted), res.notes


_SYNTHETIC_WORD = re.compile(r"\bSYNTHETIC\b")


def marked_synthetic(texts: Sequence[object]) -> bool:
    """Whether any text carries the upper-case word SYNTHETIC (the label ligfit's generators
    write into sheets and curve headers; lower-case "synthetic", as in a synthetic graft, is
    a material, not a label)."""
    return any(_SYNTHETIC_WORD.search(str(t)) for t in texts)


def _linear_range(sheet: Path, row: int, r: Any) -> tuple[float, float] | None:
    """The manual linear range of a row (mm from the load-bearing zero), None when unset."""
    if r.get("linear_start_mm", "") == "" and r.get("linear_end_mm", "") == "":
        return None
    a = sheet_number(sheet, row, "linear_start_mm", r.get("linear_start_mm", ""), False)
    b = sheet_number(sheet, row, "linear_end_mm", r.get("linear_end_mm", ""), False)
    if not b > a:
        raise InputFileError(sheet, "linear_end_mm must exceed linear_start_mm",
                             "correct the manual linear range", f"row {row}")
    return a, b


def _group_of(r: Any, group_by: str, rate: float, v: float) -> str:
    """The row's group label: its strain rate (``%g``), the export's crosshead speed for an
    empty ``crosshead_mm_per_s`` cell, else the cell's text."""
    if group_by == "strain_rate_per_s":
        return f"{rate:g}"
    if group_by == "crosshead_mm_per_s" and missing_group(r[group_by]):
        return f"{v:g}"  # the export's crosshead rate
    return "" if missing_group(r[group_by]) else r[group_by].strip()


def _declared_protocol(meta: dict[str, Any], sheet: Path, row: int) -> str:
    """The row's ``protocol`` cell, lower-cased (and so written back into ``meta``).

    Raises
    ------
    InputFileError
        For a value that is not one of :data:`PROTOCOLS`.
    """
    proto = str(meta.get("protocol", "") or "").strip().lower()
    if proto not in PROTOCOLS:
        raise InputFileError(sheet, f"protocol '{meta['protocol']}' is not known",
                             "write failure (or ramp: one ramp to failure), subfailure, "
                             "load-unload, cyclic, ramps (several loading ramps, "
                             "failure from the last), relaxation (ramp and hold), "
                             "creep (force held), or leave it empty to detect it",
                             f"row {row}, column protocol")
    if "protocol" in meta:
        meta["protocol"] = proto  # empty: detected from the record
    return proto


@dataclass
class RowFlags:
    """What the rows read so far say about the study (set as soon as a row shows it, also
    by a row that fails later)."""

    #: a strain rate came from a crosshead speed over the specimen's length
    rate_from_length: bool = False
    #: a sheet cell or an export's header says SYNTHETIC
    marked: bool = False


def specimen_from_row(sheet: Path, idx: Any, r: Any, columns: list[str],
                      imp: ImportSettings, group_by: str, flags: RowFlags) -> Specimen:
    """Read one sheet row: its curve, geometry, rate, linear range, group and metadata.

    Parameters
    ----------
    sheet : Path
        The specimen sheet; curve files are relative to its folder.
    idx : int
        The row's index in the sheet (0 = the first row under the header).
    r : pandas.Series
        The row's cells (strings).
    columns : list of str
        The sheet's columns; those not in :data:`~.sheet.KNOWN_COLUMNS` are metadata.
    imp : ImportSettings
        The manifest's ``[import]`` (reader options, sign).
    group_by : str
        The grouping column.
    flags : RowFlags
        Updated with what this row shows.

    Raises
    ------
    LigfitError
        Naming the sheet, row and column (or the curve file) for anything unreadable.
    """
    row = int(idx) + 2  # 1-based, after the header line
    sid = id_key(r["specimen"])
    if not sid:
        raise InputFileError(sheet, "the specimen id is empty", "give it an id", f"row {row}")
    fname = r["file"].strip()
    if not fname:
        raise InputFileError(sheet, "the curve file is empty",
                             "give the path of the export", f"row {row}, column file")
    fmt = (r.get("format", "") or "").strip() or imp.format
    raw = read_curve(sheet.parent / fname, fmt, **imp.reader_options())
    L, A, rate, v, geo_source, geo_notes = resolve_geometry(sheet, row, r, raw, columns)
    flags.rate_from_length = flags.rate_from_length or "/ L0" in geo_source
    curve = curve_from_raw(raw, L, A, sign=imp.sign)
    if geo_notes:
        curve = replace(curve, notes=curve.notes + tuple(geo_notes))
    lin = _linear_range(sheet, row, r)
    group = _group_of(r, group_by, rate, v)
    meta = {k: r[k] for k in columns if k not in KNOWN_COLUMNS}
    flags.marked = flags.marked or marked_synthetic(
        [*meta.values(), *raw.metadata.keys(), *raw.metadata.values()])
    proto = _declared_protocol(meta, sheet, row)
    if proto in ("", "ramp", "failure", "subfailure", "sub-failure"):
        speed_note = _recorded_speed_note(curve, rate, v)
        if speed_note:
            curve = replace(curve, notes=curve.notes + (speed_note,))
    return Specimen(
        id=sid, curve=curve, length_mm=L, area_mm2=A, strain_rate_per_s=rate,
        crosshead_mm_per_s=v, group=group, rupture_site=r.get("rupture_site", "").strip(),
        linear_range_mm=lin, metadata=meta, geometry_source=geo_source,
        exclude_reason=exclusion_reason(r.get("exclude", "")))


def unreadable(sid: str, r: Any, sheet: Path, group_by: str, problem: str) -> Specimen:
    """An excluded placeholder for a sheet row whose curve or cells cannot be read."""
    nan = float("nan")

    def num(col: str) -> float:
        try:
            return float(str(r.get(col, "")).strip() or "nan")
        except ValueError:
            return nan

    rate = num("strain_rate_per_s")
    cell = "" if missing_group(r.get(group_by, "")) else str(r.get(group_by, "")).strip()
    group = cell or (f"{rate:g}" if group_by == "strain_rate_per_s" and rate == rate else "")
    fname = str(r.get("file", "")).strip()
    curve = Curve(np.array([nan]), np.array([nan]), None,
                  source=str(sheet.parent / fname) if fname else "")
    return Specimen(id=sid, curve=curve, length_mm=num("length_mm"), area_mm2=num("area_mm2"),
                    strain_rate_per_s=rate, crosshead_mm_per_s=num("crosshead_mm_per_s"),
                    group=group, rupture_site=str(r.get("rupture_site", "")).strip(),
                    geometry_source="not read",  # the outputs name files from the study
                    exclude_reason=f"could not be read: {relative_text(problem, sheet.parent)}")
