"""Studies: the specimen sheet, the optional TOML manifest, and the curves they point to."""

from __future__ import annotations

import io
import os
import re
import tomllib
import unicodedata
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from ..constants import figure_formats
from ..errors import InputFileError, LigfitError
from ..progress import terminal
from ..settings import (
    SECTIONS,
    AnalysisSettings,
    FitSettings,
    ImportSettings,
    ReportSettings,
    StudySettings,
)
from . import guard
from .protocol import Protocol, detect_protocol
from .readers import RawCurve, read_curve

REQUIRED = ("specimen", "file")
#: May be left empty (or left out) where the export's metadata states them.
FROM_EXPORT = ("length_mm", "area_mm2", "strain_rate_per_s")
NUMERIC = FROM_EXPORT + ("crosshead_mm_per_s", "linear_start_mm", "linear_end_mm")
KNOWN_COLUMNS = REQUIRED + FROM_EXPORT + ("crosshead_mm_per_s", "rupture_site", "group",
                                          "format", "linear_start_mm", "linear_end_mm",
                                          "exclude", "strain_rate_percent_per_min",
                                          "crosshead_mm_per_min")
#: rates as labs write them in a sheet: (column, ligfit column, factor to ligfit's unit)
SHEET_RATE_UNITS = (("strain_rate_percent_per_min", "strain_rate_per_s", 1 / 6000),
                    ("crosshead_mm_per_min", "crosshead_mm_per_s", 1 / 60))
AGREEMENT = 0.01  # sheet and export values further apart than this (relative) are flagged
MIN_POINTS = 10
#: the sheet's ``protocol`` values (case-insensitive; empty: detected from the record)
PROTOCOLS = ("", "ramp", "failure", "subfailure", "sub-failure", "load-unload", "cyclic",
             "ramps", "relaxation", "creep")
#: values of the sheet's ``exclude`` column (case-insensitive) that mean "keep the specimen"
KEEP_VALUES = frozenset({"", "no", "n", "false", "0", "keep"})
#: columns of an overrides file (``ligfit review`` writes it; ligfit/docs/file-formats.md,
#: "overrides.csv")
OVERRIDE_COLUMNS = ("specimen", "linear_start_mm", "linear_end_mm", "zero_mm", "failure_mm",
                    "exclude")


def missing_group(value: object) -> bool:
    """Whether a grouping cell is empty: blank, or ``nan`` as pandas and R write a missing
    value (a nameless group would enter the statistics as a group of its own)."""
    text = str(value if value is not None else "").strip()
    return not text or text.lower() == "nan"


def _refuse_groupless(specimens: Sequence[Specimen], group_column: str, source: str,
                      path: Path | str | None = None,
                      rows: Mapping[str, int] | None = None) -> None:
    """Refuse when a specimen the statistics would see (not excluded) has no group.

    Raises
    ------
    InputFileError or LigfitError
        Naming the specimen (and ``path``/row when the change came from a file).
    """
    bad = [s for s in specimens if not s.excluded and missing_group(s.group)]
    if not bad:
        return
    sid = bad[0].id
    problem = (f"specimen '{sid}' is included but has no {group_column} in the sheet {source} "
               "(excluded there, so its empty cell was accepted)")
    fix = f"give its {group_column} in the sheet, or keep it excluded"
    if path is not None:
        row = (rows or {}).get(sid)
        raise InputFileError(path, problem, fix, f"row {row}" if row else None)
    raise LigfitError(f"{problem}; {fix}")


def exclusion_reason(value: object) -> str:
    """The reason of an ``exclude`` cell: ``""`` when the specimen is kept.

    Empty, ``no``, ``n``, ``false``, ``0`` and ``keep`` keep the specimen; any other text is
    the reason (``yes`` or ``x`` become "excluded in the sheet (no reason given)").
    """
    text = str(value if value is not None else "").strip()
    if text.lower() in KEEP_VALUES or text.lower() == "nan":
        return ""
    if text.lower() in {"yes", "y", "true", "1", "x"}:
        return "excluded (no reason given)"
    return text


@dataclass(frozen=True)
class Curve:
    """One force-elongation record in ligfit units (read-only arrays).

    Attributes
    ----------
    elongation_mm, force_N : ndarray
        As recorded (the load-bearing zero is found later by :mod:`ligfit.properties`).
    time_s : ndarray or None
        Test time, when the export has it.
    """

    elongation_mm: np.ndarray
    force_N: np.ndarray
    time_s: np.ndarray | None = None
    source: str = ""
    reader: str = ""
    units_as_read: Mapping[str, str] = field(default_factory=dict)
    notes: tuple[str, ...] = ()
    protocol: Protocol | None = None  # detected from the history (ligfit.io.protocol)

    def __post_init__(self) -> None:
        for name in ("elongation_mm", "force_N", "time_s"):
            a = getattr(self, name)
            if a is not None:
                a = np.array(a, dtype=float)
                a.setflags(write=False)
                object.__setattr__(self, name, a)

    def __len__(self) -> int:
        return len(self.force_N)


SIGNS = ("auto", "flip", "none")


def _sign_setting(sign: str | Mapping[str, str]) -> dict[str, str]:
    """``"auto"`` or ``{force = "flip", elongation = "auto"}`` -> per-channel setting."""
    if isinstance(sign, str):
        per = {"force": sign, "elongation": sign}
    elif isinstance(sign, Mapping):
        bad = set(sign) - {"force", "elongation"}
        if bad:
            raise LigfitError(f"sign takes the channels force and elongation; found "
                              f"{sorted(bad)}; fix [import] sign, e.g. sign = {{force = \"flip\"}}")
        per = {"force": "auto", "elongation": "auto", **{k: str(v) for k, v in sign.items()}}
    else:
        raise LigfitError(f"sign must be 'auto', 'flip', 'none' or a table per channel; found "
                          f"{sign!r}; fix [import] sign")
    for k, v in per.items():
        if v not in SIGNS:
            raise LigfitError(f"sign of {k} must be 'auto', 'flip' or 'none'; found '{v}'; fix "
                              "the manifest ([import] sign) or --sign")
    return per


def sign_decisions(force: np.ndarray, elong: np.ndarray, sign: str | Mapping[str, str] = "auto"
                   ) -> tuple[bool, bool]:
    """Whether :func:`apply_sign` flips (force, elongation) for this setting."""
    per = _sign_setting(sign)
    f_flip = per["force"] == "flip" or (per["force"] == "auto" and -force.min() > force.max())
    k = int(np.argmax(np.abs(force)))
    e_flip = per["elongation"] == "flip" or (per["elongation"] == "auto"
                                             and elong[k] - elong[0] < 0)
    return bool(f_flip), bool(e_flip)


def apply_sign(force: np.ndarray, elong: np.ndarray, sign: str | Mapping[str, str] = "auto"
               ) -> tuple[np.ndarray, np.ndarray, list[str]]:
    """Make tension positive, per channel.

    ``auto`` decides each channel on its own: force is flipped when its most
    negative value exceeds its largest positive one (compression-positive load
    cell); elongation is flipped when it decreases from the start to the force
    extreme (the actuator moves in negative coordinates while pulling).
    ``flip`` always flips that channel, ``none`` never does.
    """
    f_flip, e_flip = sign_decisions(force, elong, sign)
    notes: list[str] = []
    if f_flip:
        force = -force
    if e_flip:
        elong = -elong
    how = {(True, True): "force and elongation were negative (compression-positive or "
                         "negative-tension export): signs flipped",
           (True, False): "force was negative while elongation increased (load cell wired in "
                          "compression): force sign flipped",
           (False, True): "elongation decreased while force rose (actuator pulling in negative "
                          "coordinates): elongation sign flipped"}
    if f_flip or e_flip:
        notes.append(how[(f_flip, e_flip)])
    return force, elong, notes


def curve_from_raw(raw: RawCurve, length_mm: float | None = None,
                   area_mm2: float | None = None, sign: str | Mapping[str, str] = "auto",
                   where: str | None = None) -> Curve:
    """Turn a :class:`RawCurve` into a validated :class:`Curve`.

    Stress-strain exports are converted with the specimen's area and length
    (from the sheet, else from the export's metadata block).  ``sign`` is
    ``"auto"``, ``"flip"``, ``"none"`` or a mapping per channel
    (``{"force": "flip"}``); see :func:`apply_sign`.
    """
    ch = raw.channels
    notes = list(raw.notes)
    src = raw.source
    if "force" in ch and "elongation" in ch:
        force, elong = ch["force"], ch["elongation"]
    elif "force" in ch and "strain" in ch:
        L = length_mm if length_mm is not None else \
            raw.geometry_from_metadata().get("length_mm")
        if L is None:
            raise InputFileError(src, "the export has force and strain but no elongation, and "
                                 "no resting length to convert the strain",
                                 "give length_mm in the specimen sheet", where)
        force, elong = ch["force"], ch["strain"] * L
        notes.append(f"elongation computed from strain with L0 = {L:g} mm")
    else:
        geo = raw.geometry_from_metadata()
        L = length_mm if length_mm is not None else geo.get("length_mm")
        A = area_mm2 if area_mm2 is not None else geo.get("area_mm2")
        if L is None or A is None:
            raise InputFileError(src, "the export has stress and strain but no force and "
                                 "elongation, and no area or length to convert them",
                                 "give length_mm and area_mm2 in the specimen sheet", where)
        force, elong = ch["stress"] * A, ch["strain"] * L
        notes.append(f"force and elongation computed from stress and strain with "
                     f"A = {A:g} mm², L0 = {L:g} mm")
    t = ch.get("time")
    cols = [force, elong] + ([t] if t is not None else [])
    # column by column, not np.column_stack: no n x 3 copy of a large record (memory)
    inf = np.zeros(len(force), dtype=bool)
    nan = np.zeros(len(force), dtype=bool)
    for col in cols:
        inf |= np.isinf(col)
        nan |= np.isnan(col)
    if inf.any():
        row = int(np.argmax(inf))
        raise InputFileError(src, "an infinite value is in the data",
                             "remove or fix that row in the export", where or f"data row {row + 1}")
    ok = ~nan
    del inf, nan
    if not ok.any():
        raise InputFileError(src, "every force or elongation value is missing (NaN)",
                             "export the curve again with its data", where)
    if not ok.all():
        notes.append(f"{int((~ok).sum())} rows with missing values were dropped")
        force, elong = force[ok], elong[ok]
        t = t[ok] if t is not None else None
    if len(force) < MIN_POINTS:
        raise InputFileError(src, f"only {len(force)} data points; at least {MIN_POINTS} are "
                             "needed", "export the full test record", where)
    force, elong, sign_notes = apply_sign(force, elong, sign)
    notes += sign_notes
    proto = detect_protocol(t, elong, force)
    if not proto.is_failure_test:
        notes.append(f"{proto.kind} record ({proto.reason}): not a failure test, so failure "
                     "properties are not reported")
    return Curve(elongation_mm=elong, force_N=force, time_s=t, source=src, reader=raw.reader,
                 units_as_read=raw.units_as_read, notes=tuple(notes), protocol=proto)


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


@dataclass(frozen=True)
class Study:
    """Ordered specimens plus the study-level options read from the manifest."""

    specimens: tuple[Specimen, ...]
    source: str = ""
    group_column: str = "strain_rate_per_s"
    name: str = ""
    tissue: str = ""
    synthetic: bool = False
    analysis: Mapping[str, Any] = field(default_factory=dict)
    fit: Mapping[str, Any] = field(default_factory=dict)
    report: Mapping[str, Any] = field(default_factory=dict)
    validation: str = ""  # an independent study to validate the fit on ([study] validation)
    #: study-level remarks for the user (e.g. how the groups were formed)
    notes: tuple[str, ...] = ()
    #: (specimen id, problem) of specimens that could not be read or analysed (kept going)
    failures: tuple[tuple[str, str], ...] = ()
    #: the manifest's [import] and [study] as read (the other sections: the properties below)
    import_settings: ImportSettings = field(default_factory=ImportSettings)
    study_settings: StudySettings = field(default_factory=StudySettings)

    @property
    def fit_settings(self) -> FitSettings:
        """The manifest's ``[fit]`` over the built-in defaults (no command line)."""
        return FitSettings.from_mapping(self.fit, f"{self.source} [fit]")

    @property
    def report_settings(self) -> ReportSettings:
        """The manifest's ``[report]`` over the built-in defaults (paths resolved)."""
        return ReportSettings.from_mapping(self.report, f"{self.source} [report]")

    @property
    def analysis_settings(self) -> AnalysisSettings:
        """The manifest's ``[analysis]`` over the built-in defaults."""
        return AnalysisSettings.from_mapping(self.analysis, f"{self.source} [analysis]")

    def __iter__(self) -> Iterator[Specimen]:
        return iter(self.specimens)

    def __repr__(self) -> str:
        """One line for the study, then one line per specimen (no raw arrays)."""
        head = (f"Study({self.name or self.source!r}: {len(self.specimens)} specimens, "
                f"grouped by {self.group_column}"
                + (", SYNTHETIC" if self.synthetic else "") + ")")
        lines = [f"  {s.id}: group {s.group}, {s.strain_rate_per_s:g} 1/s, "
                 f"L0 {s.length_mm:g} mm, A {s.area_mm2:g} mm², {len(s.curve.force_N)} samples"
                 + (f", site {s.rupture_site}" if s.rupture_site else "")
                 for s in self.specimens]
        return "\n".join([head, *lines])

    def __len__(self) -> int:
        return len(self.specimens)

    @property
    def groups(self) -> list[str]:
        """Group labels in study order, numeric ones sorted by value."""
        labels = list(dict.fromkeys(s.group for s in self.specimens))
        try:
            return sorted(labels, key=float)
        except ValueError:
            return labels

    def included(self) -> Study:
        """The study without its excluded specimens (what statistics and fits see)."""
        return replace(self, specimens=tuple(s for s in self.specimens if not s.excluded))

    @property
    def excluded_specimens(self) -> tuple[Specimen, ...]:
        """Specimens left out of statistics and fits, in sheet order."""
        return tuple(s for s in self.specimens if s.excluded)

    def with_exclusions(self, reasons: Mapping[str, str]) -> Study:
        """A copy with the given specimens excluded (id -> reason; ``""`` re-includes).

        Raises
        ------
        LigfitError
            When an id is not a specimen of the study.
        """
        ids = {s.id for s in self.specimens}
        unknown = [k for k in reasons if k not in ids]
        if unknown:
            raise LigfitError(f"cannot exclude '{unknown[0]}': no such specimen in "
                              f"{self.source}; use one of {', '.join(sorted(ids))}")
        specs = tuple(replace(s, exclude_reason=reasons[s.id]) if s.id in reasons else s
                      for s in self.specimens)
        _refuse_groupless(specs, self.group_column, self.source)
        return replace(self, specimens=specs)

    def with_overrides(self, path: Path | str) -> Study:
        """A copy with the manual values of an overrides file (:func:`read_overrides`) applied."""
        table = read_overrides(path)
        ids = {s.id for s in self.specimens}
        for sid, (row, _) in table.items():
            if sid not in ids:
                raise InputFileError(path, f"specimen '{sid}' is not in the study {self.source}",
                                     "remove the row or fix the id", f"row {row}")
        specs = []
        for s in self.specimens:
            if s.id not in table:
                specs.append(s)
                continue
            _, vals = table[s.id]
            changes: dict[str, Any] = {}
            if "linear_start_mm" in vals:
                changes["linear_range_mm"] = (vals["linear_start_mm"], vals["linear_end_mm"])
            if "zero_mm" in vals:
                changes["zero_mm"] = vals["zero_mm"]
            if "failure_mm" in vals:
                changes["failure_mm"] = vals["failure_mm"]
            if "exclude" in vals:
                changes["exclude_reason"] = vals["exclude"]
            specs.append(replace(s, overridden=tuple(vals), **changes))
        _refuse_groupless(specs, self.group_column, self.source, path,
                          {sid: row for sid, (row, _) in table.items()})
        return replace(self, specimens=tuple(specs),
                       notes=self.notes + (f"manual values from {path} applied to "
                                           f"{len(table)} specimen(s)",))


def read_overrides(path: Path | str) -> dict[str, tuple[int, dict[str, Any]]]:
    """Read an overrides file: specimen id -> (sheet row, {column: value}).

    Columns (all but ``specimen`` optional, empty cells = no override):
    ``linear_start_mm``, ``linear_end_mm`` (from the load-bearing zero, mm; both or neither),
    ``zero_mm``, ``failure_mm`` (on the export's own elongation axis, mm) and ``exclude``
    (``no`` = include, any other text = the reason for excluding).
    """
    p = Path(path)
    raw = guard.read_bytes(p, "overrides file", text=True)
    guard.check_columns(raw, p)
    try:
        df = pd.read_csv(io.BytesIO(raw), dtype=str, keep_default_na=False, skipinitialspace=True,
                         encoding="utf-8-sig")
    except (pd.errors.ParserError, pd.errors.EmptyDataError, UnicodeDecodeError) as exc:
        raise InputFileError(p, f"is not a readable CSV ({exc.__class__.__name__})",
                             "save it as UTF-8 CSV with the header "
                             + ",".join(OVERRIDE_COLUMNS)) from None
    df.columns = [c.strip() for c in df.columns]
    bad = [c for c in df.columns if c not in OVERRIDE_COLUMNS]
    if "specimen" not in df.columns or bad:
        raise InputFileError(p, f"unexpected header ({', '.join(bad) or 'no specimen column'})",
                             "use the columns " + ", ".join(OVERRIDE_COLUMNS))
    out: dict[str, tuple[int, dict[str, Any]]] = {}
    for idx, r in df.iterrows():
        row = int(idx) + 2  # type: ignore[call-overload]
        sid = id_key(r["specimen"])
        if not sid:
            raise InputFileError(p, "the specimen id is empty", "give the id", f"row {row}")
        if sid in out:
            raise InputFileError(p, f"specimen '{sid}' appears more than once",
                                 "keep one row per specimen", f"row {row}")
        vals: dict[str, Any] = {}
        for col in ("linear_start_mm", "linear_end_mm", "zero_mm", "failure_mm"):
            if r.get(col, "").strip() != "":
                vals[col] = _number(p, row, col, r[col], positive=False)
        if ("linear_start_mm" in vals) != ("linear_end_mm" in vals):
            raise InputFileError(p, "only one end of the linear region is given",
                                 "give both linear_start_mm and linear_end_mm", f"row {row}")
        if "linear_start_mm" in vals and not vals["linear_end_mm"] > vals["linear_start_mm"]:
            raise InputFileError(p, "linear_end_mm must exceed linear_start_mm",
                                 "correct the linear region", f"row {row}")
        if r.get("exclude", "").strip() != "":
            vals["exclude"] = exclusion_reason(r["exclude"])
        out[sid] = (row, vals)
    return out


def parse_exclude_option(text: str | None) -> dict[str, str]:
    """``--exclude ID[,ID]`` -> {id: reason}."""
    ids = [id_key(t) for t in (text or "").split(",") if id_key(t)]
    return {i: "excluded on the command line (--exclude)" for i in ids}


#: the keys of each manifest section: the fields of its settings record (ligfit.settings)
_MANIFEST_KEYS: dict[str, tuple[str, ...]] = {
    "study": StudySettings.keys(),
    "import": ImportSettings.keys(),
    # overrides: an overrides file applied by load_study (not an analysis parameter)
    "analysis": (*AnalysisSettings.keys(), "overrides"),
    "fit": FitSettings.MANIFEST_KEYS,
    "report": ReportSettings.keys(),
}


def _read_manifest(path: Path) -> dict[str, Any]:
    try:
        data = tomllib.loads(guard.read_bytes(path, "manifest", text=True).decode("utf-8"))
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise InputFileError(path, f"is not valid TOML ({exc})", "fix the manifest syntax") \
            from None
    for section, value in data.items():
        if section not in _MANIFEST_KEYS:
            raise InputFileError(path, f"unknown section [{section}]",
                                 f"use only {', '.join('[' + k + ']' for k in _MANIFEST_KEYS)}")
        for key in value:
            if key not in _MANIFEST_KEYS[section]:
                raise InputFileError(path, f"unknown key '{key}' in [{section}]",
                                     f"use one of {', '.join(sorted(_MANIFEST_KEYS[section]))}")
    if "figures" in data.get("report", {}):
        try:
            figure_formats(data["report"]["figures"], "[report] figures")
        except LigfitError as exc:
            raise InputFileError(path, str(exc), 'write e.g. figures = ["png", "svg"]') \
                from None
    if "sheet" not in data.get("study", {}):
        raise InputFileError(path, "[study] has no 'sheet'",
                             "add sheet = \"specimens.csv\" (relative to the manifest)")
    for section, record in SECTIONS.items():  # types and ranges, before any curve is read
        values = {k: v for k, v in data.get(section, {}).items() if k != "overrides"}
        record.from_mapping(values, f"{path} [{section}]")
    fit = data.get("fit", {})
    if "band" in fit and fit.get("population") is not True:
        raise InputFileError(path, f"[fit] band = {fit['band']!r} is the prediction band of a "
                             "population fit, and there is none (it would be ignored)",
                             "add population = true, or drop band")
    return data


#: Units of the sheet's numeric columns, as messages write them.
COLUMN_UNITS = {"strain_rate_per_s": "1/s", "crosshead_mm_per_s": "mm/s", "area_mm2": "mm²",
                "length_mm": "mm", "linear_start_mm": "mm", "linear_end_mm": "mm"}


def _number(path: Path, row: int, col: str, value: Any, positive: bool = True) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise InputFileError(path, f"'{value}' is not a number", f"give {col} as a number",
                             f"row {row}, column {col}") from None
    if np.isnan(v):
        raise InputFileError(path, f"{col} is missing", f"fill in {col}", f"row {row}")
    if not np.isfinite(v):  # 'inf', '1e309': a number, but not a finite one
        raise InputFileError(path, f"{col} = '{str(value).strip()}' is not a finite number",
                             f"give {col} as a finite number", f"row {row}, column {col}")
    if positive and v <= 0:
        unit = COLUMN_UNITS.get(col, col.rsplit("_", 1)[-1])
        raise InputFileError(path, f"{col} must be positive; found {v:g}",
                             f"correct {col} (units: {unit})", f"row {row}, column {col}")
    return v


def id_key(value: object) -> str:
    """A specimen id as ids are compared: NFKC-normalised, leading and trailing white space
    stripped (``'X1 '``, ``' X1'`` and the full-width ``'Ｘ1'`` are all ``'X1'``)."""
    return unicodedata.normalize("NFKC", str(value)).strip()


def refuse_duplicate_ids(ids: pd.Series, sheet: Path | str) -> None:
    """Refuse two rows whose ids are the same after :func:`id_key`, naming both rows
    (row numbers as a spreadsheet shows them: the header is row 1)."""
    seen: dict[str, tuple[int, str]] = {}
    for idx, value in ids.items():
        key, row = id_key(value), int(idx) + 2  # type: ignore[call-overload]
        if key and key in seen:
            first_row, first = seen[key]
            same = "" if first == str(value) else (
                f" (as {first!r} and {str(value)!r}: the same after white space is stripped "
                "and Unicode is normalised, NFKC)")
            raise InputFileError(sheet, f"specimen id '{key}' appears more than once{same}",
                                 "give every specimen a unique id",
                                 f"row {first_row} and row {row}")
        seen.setdefault(key, (row, str(value)))


def read_sheet(sheet: Path, sheet_name: str | None = None) -> pd.DataFrame:
    """Read a specimen sheet as strings: ``.xlsx`` or ``,``/``;`` CSV (decimal commas).

    A ``;``-separated CSV (German and French Excel) may write numbers with decimal
    commas; they are read as decimal points in the numeric columns.  ``.xlsx``:
    the first worksheet, or ``sheet_name``.
    """
    if sheet.suffix.lower() in {".xlsx", ".xlsm"}:
        guard.check_xlsx(sheet, "specimen sheet")
        try:
            import openpyxl

            wb = openpyxl.load_workbook(sheet, read_only=True, data_only=True)
        except Exception as exc:  # openpyxl raises many types for a broken file
            raise InputFileError(sheet, f"is not a readable .xlsx workbook "
                                 f"({exc.__class__.__name__})", "save the sheet again as "
                                 ".xlsx or as CSV") from None
        try:
            names = wb.sheetnames
            if sheet_name is not None and sheet_name not in names:
                raise InputFileError(sheet, f"has no worksheet '{sheet_name}' (it has "
                                     f"{', '.join(names)})", "fix [study] sheet_name")
            ws = wb[sheet_name] if sheet_name is not None else wb.worksheets[0]
            rows = [["" if v is None else repr(v) if isinstance(v, float) else str(v)
                     for v in row] for row in guard.capped_rows(ws.iter_rows(values_only=True),
                                                                sheet, "specimen sheet")]
        finally:
            wb.close()
        rows = [r for r in rows if any(c.strip() for c in r)]
        if not rows:
            raise InputFileError(sheet, "has no rows", "add a header row and one row per "
                                 "specimen")
        header = [c.strip() for c in rows[0]]
        width = len(header)
        while width and not header[width - 1]:
            width -= 1
        df = pd.DataFrame([(r + [""] * width)[:width] for r in rows[1:]],
                          columns=header[:width], dtype=str)
        df.columns = [c.strip() for c in df.columns]
        return df
    try:
        raw = guard.read_bytes(sheet, "specimen sheet", text=True)
        guard.check_columns(raw, sheet)
        guard.check_rows(raw.count(b"\n"), sheet, "specimen sheet")
        head = raw[:4096].decode("utf-8-sig", errors="replace").splitlines()
        first = head[0] if head else ""
        # the separator the header line uses most: "," ";" or TAB (Excel's "Text (Tab
        # delimited)"); a header of one column (no separator) is read as ","
        sep = max((",", ";", "\t"), key=lambda c: (first.count(c), c == ","))
        df = pd.read_csv(io.BytesIO(raw), dtype=str, keep_default_na=False,
                         skipinitialspace=True, encoding="utf-8-sig", sep=sep)
    except (pd.errors.ParserError, pd.errors.EmptyDataError, UnicodeDecodeError) as exc:
        raise InputFileError(sheet, f"is not a readable CSV sheet ({exc.__class__.__name__})",
                             "save the specimen sheet as UTF-8 CSV with a header row") from None
    df.columns = [c.strip() for c in df.columns]
    # rows with every cell blank (",,,,," at the end of an Excel export) are no specimens;
    # the index (hence the row numbers in messages) is kept
    df = df[df.apply(lambda r: any(str(v).strip() for v in r), axis=1)] if len(df) else df
    if sep == ";":
        for c in NUMERIC:
            if c in df.columns:
                df[c] = df[c].str.replace(r"^\s*([+-]?\d*),(\d+)\s*$", r"\1.\2", regex=True)
    return df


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


def _resolve_geometry(sheet: Path, row: int, r: Any, raw: RawCurve,
                      columns: list[str]) -> tuple[float, float, float, float, str, list[str]]:
    """Length, area, strain rate and crosshead speed from the sheet, else the export.

    Returns ``(L, A, rate, v, geometry_source, notes)``; a value given in both places
    that differs by more than :data:`AGREEMENT` is noted (the sheet's value is used).
    """
    mv = raw.metadata_values()
    notes: list[str] = []
    src: dict[str, str] = {}
    converted: dict[str, str] = {}  # ligfit column -> how it came from a lab's unit
    for col, target, f in SHEET_RATE_UNITS:
        if str(r.get(col, "")).strip() == "":
            continue
        v_lab = _number(sheet, row, col, r[col])
        if str(r.get(target, "")).strip() != "":
            if abs(float(r[target]) - v_lab * f) > AGREEMENT * abs(v_lab * f):
                notes.append(f"{target} {float(r[target]):.4g} and {col} {v_lab:g} "
                             f"(= {v_lab * f:.4g}) in the sheet disagree ({target} is used)")
            continue
        r = r.copy()
        r[target] = repr(v_lab * f)
        converted[target] = f"sheet {col} {v_lab:g} x {f:.4g}"

    def given(col: str) -> bool:
        return str(r.get(col, "")).strip() != ""

    def need(col: str, what: str) -> InputFileError:
        absent = "" if col in columns else f" (no {col} column; found " \
            f"{', '.join(columns)})"
        return InputFileError(sheet, f"{col} is missing{absent} and the export states "
                              f"{what}", f"fill in {col}", f"row {row}")

    def compare(col: str, sheet_v: float, export_v: float, key: str) -> None:
        if abs(sheet_v - export_v) > AGREEMENT * abs(sheet_v):
            notes.append(f"{col} {sheet_v:.4g} in the sheet and {export_v:.4g} from the export "
                         f"({key}) disagree by {abs(export_v / sheet_v - 1):.1%} (the sheet's "
                         "value is used)")

    geo = raw.geometry_from_metadata()
    if given("length_mm"):
        L = _number(sheet, row, "length_mm", r["length_mm"])
        src["length_mm"] = "sheet"
        if "length_mm" in geo:
            compare("length_mm", L, geo["length_mm"], f"'{mv['length_mm_key']}'")
    elif "length_mm" in geo:
        L = geo["length_mm"]
        src["length_mm"] = f"export '{mv['length_mm_key']}'"
    else:
        raise need("length_mm", "no length")
    if "area_mm2" in mv:
        how = f"'{mv['area_mm2_key']}'"
    elif "diameter_mm" in mv:
        how = f"'{mv['diameter_mm_key']}' (pi d^2/4)"
    else:
        how = f"'{mv.get('width_mm_key')}' x '{mv.get('thickness_mm_key')}'"
    if given("area_mm2"):
        A = _number(sheet, row, "area_mm2", r["area_mm2"])
        src["area_mm2"] = "sheet"
        if "area_mm2" in geo:
            compare("area_mm2", A, geo["area_mm2"], how)
    elif "area_mm2" in geo:
        A = geo["area_mm2"]
        src["area_mm2"] = f"export {how}"
    else:
        raise need("area_mm2", "no area, diameter, or width and thickness")
    v_export = mv.get("crosshead_mm_per_s")
    v_key = f"'{mv.get('crosshead_mm_per_s_key')}'"
    if given("strain_rate_per_s"):
        rate = _number(sheet, row, "strain_rate_per_s", r["strain_rate_per_s"])
        v = (_number(sheet, row, "crosshead_mm_per_s", r["crosshead_mm_per_s"])
             if given("crosshead_mm_per_s") else rate * L)
        src["strain_rate_per_s"] = "sheet"
        if v_export is not None:
            compare("crosshead_mm_per_s", v, float(v_export), v_key)
    elif given("crosshead_mm_per_s"):
        v = _number(sheet, row, "crosshead_mm_per_s", r["crosshead_mm_per_s"])
        rate = v / L
        src["strain_rate_per_s"] = "sheet crosshead_mm_per_s / L0"
        if v_export is not None:
            compare("crosshead_mm_per_s", v, float(v_export), v_key)
    elif v_export is not None:
        v = float(v_export)
        rate = v / L
        src["strain_rate_per_s"] = f"export {v_key} / L0"
    else:
        raise need("strain_rate_per_s", "no crosshead rate (or give crosshead_mm_per_s)")
    for target, how in converted.items():
        if target == "crosshead_mm_per_s" and src.get("strain_rate_per_s", "").startswith(
                "sheet crosshead_mm_per_s"):
            src["strain_rate_per_s"] = f"{how} = crosshead_mm_per_s / L0"
        elif src.get(target) == "sheet":
            src[target] = how
        elif target == "crosshead_mm_per_s":
            src[target] = how
    source = "; ".join(f"{k}: {v_}" for k, v_ in src.items())
    return L, A, rate, v, source, notes


_SYNTHETIC_WORD = re.compile(r"\bSYNTHETIC\b")


def marked_synthetic(texts: Sequence[object]) -> bool:
    """Whether any text carries the upper-case word SYNTHETIC (the label ligfit's generators
    write into sheets and curve headers; lower-case "synthetic", as in a synthetic graft, is
    a material, not a label)."""
    return any(_SYNTHETIC_WORD.search(str(t)) for t in texts)


def load_study(path: Path | str, progress: bool = False, keep_going: bool = False) -> Study:
    """Load a study from a CSV specimen sheet or a TOML manifest (ligfit/docs/file-formats.md).

    Parameters
    ----------
    path : path-like
        ``*.csv`` sheet, or ``*.toml`` manifest pointing to one.
    progress : bool
        Show a progress bar while reading curves.
    keep_going : bool
        A specimen whose curve or row cannot be read does not stop the study: it is kept
        as an excluded specimen with an empty curve, its problem in ``exclude_reason`` and
        in :attr:`Study.failures` (``ligfit analyze --keep-going``).  Default: every row
        is read, then all problems are raised together (:class:`SpecimenProblemError`).

    Raises
    ------
    LigfitError
        Naming the file, row or field and the fix, for any problem with the input.
    """
    with guard.scope():  # the manifest's [import] read limits hold for this study only
        return _load_study(Path(path), progress, keep_going)


def _load_study(p: Path, progress: bool, keep_going: bool) -> Study:
    guard.check_path(p, "study file")
    manifest: dict[str, Any] = {}
    sheet = p
    if p.suffix.lower() == ".toml":
        manifest = _read_manifest(p)
        guard.configure(manifest.get("import", {}), p)
        sheet = (p.parent / manifest["study"]["sheet"]).resolve()
        if not os.path.lexists(sheet):  # (a FIFO or a link loop: read_sheet says what it is)
            raise InputFileError(p, f"the sheet '{manifest['study']['sheet']}' does not exist",
                                 "fix [study] sheet (relative to the manifest)")
    sheet_name = manifest.get("study", {}).get("sheet_name")
    if sheet_name is not None and sheet.suffix.lower() not in {".xlsx", ".xlsm"}:
        raise InputFileError(p, f"[study] sheet_name = '{sheet_name}' names a worksheet, but "
                             f"the sheet {sheet.name} is not a workbook (it would be ignored)",
                             "drop sheet_name, or point sheet to the .xlsx workbook")
    df = read_sheet(sheet, sheet_name)
    missing = [c for c in REQUIRED if c not in df.columns]
    if missing:
        raise InputFileError(sheet, f"required column(s) {', '.join(missing)} missing (found "
                             f"columns: {', '.join(map(str, df.columns)) or 'none'})",
                             "add them; the header is specimen,file,strain_rate_per_s,"
                             "length_mm,area_mm2,rupture_site")
    if df.empty:
        raise InputFileError(sheet, "has no specimen rows", "add one row per specimen")
    refuse_duplicate_ids(df["specimen"], sheet)
    imp = ImportSettings.from_mapping(manifest.get("import"), f"{p} [import]")
    study_opts = manifest.get("study", {})
    group_by = study_opts.get("group_by", "group" if "group" in df.columns else
                              "strain_rate_per_s")
    default_grouping = "group_by" not in study_opts and "group" not in df.columns
    if group_by not in df.columns and group_by != "strain_rate_per_s":
        raise InputFileError(p, f"group_by column '{group_by}' is not in the sheet",
                             "name an existing column")
    if group_by not in ("strain_rate_per_s", "crosshead_mm_per_s"):  # (those two come from
        # the export when the cell is empty) a blank group would be a nameless group of its
        # own in every statistic: refused, before any curve is read.  An excluded specimen
        # may leave it blank: it is read and shown but is in no statistic, average or fit
        # (re-including it by overrides or with_exclusions is refused, _refuse_groupless).
        blank = [(int(i) + 2, str(r["specimen"]).strip()) for i, r in df.iterrows()
                 if missing_group(r[group_by]) and not exclusion_reason(r.get("exclude", ""))]
        if blank:
            (row, sid), more = blank[0], [str(b[0]) for b in blank[1:]]
            fix = (f"give the specimen's {group_by}, exclude it (column exclude), or "
                   + ("drop the group column to group by strain rate" if "group_by" not in
                      study_opts else "set [study] group_by to another column"))
            raise InputFileError(sheet, f"specimen '{sid}' has an empty {group_by} cell "
                                 "(every specimen in the statistics needs a group"
                                 + (f"; rows {', '.join(more)} are empty too" if more else "")
                                 + ")", fix, f"row {row}, column {group_by}")
    rate_from_length = False
    specimens: list[Specimen] = []
    rows = list(df.iterrows())
    iterator: Any = rows
    if progress and len(rows) > 1 and terminal():
        from tqdm import tqdm

        iterator = tqdm(rows, desc="reading curves", unit="specimen", leave=False, disable=None)
    any_marked = False  # a sheet cell or an export's header says SYNTHETIC
    failures: list[tuple[str, str]] = []  # (specimen, problem) of rows that cannot be read
    first_error: LigfitError | None = None
    for idx, r in iterator:
        try:
            row = int(idx) + 2  # 1-based, after the header line
            sid = id_key(r["specimen"])
            if not sid:
                raise InputFileError(sheet, "the specimen id is empty", "give it an id",
                                     f"row {row}")
            fname = r["file"].strip()
            if not fname:
                raise InputFileError(sheet, "the curve file is empty",
                                     "give the path of the export", f"row {row}, column file")
            fmt = (r.get("format", "") or "").strip() or imp.format
            raw = read_curve(sheet.parent / fname, fmt, **imp.reader_options())
            L, A, rate, v, geo_source, geo_notes = _resolve_geometry(sheet, row, r, raw,
                                                                     list(df.columns))
            rate_from_length = rate_from_length or "/ L0" in geo_source
            curve = curve_from_raw(raw, L, A, sign=imp.sign)
            if geo_notes:
                curve = replace(curve, notes=curve.notes + tuple(geo_notes))
            lin = None
            if r.get("linear_start_mm", "") != "" or r.get("linear_end_mm", "") != "":
                a = _number(sheet, row, "linear_start_mm", r.get("linear_start_mm", ""), False)
                b = _number(sheet, row, "linear_end_mm", r.get("linear_end_mm", ""), False)
                if not b > a:
                    raise InputFileError(sheet, "linear_end_mm must exceed linear_start_mm",
                                         "correct the manual linear range", f"row {row}")
                lin = (a, b)
            if group_by == "strain_rate_per_s":
                group = f"{rate:g}"
            elif group_by == "crosshead_mm_per_s" and missing_group(r[group_by]):
                group = f"{v:g}"  # the export's crosshead rate
            else:
                group = "" if missing_group(r[group_by]) else r[group_by].strip()
            meta = {k: r[k] for k in df.columns if k not in KNOWN_COLUMNS}
            any_marked = any_marked or marked_synthetic(
                [*meta.values(), *raw.metadata.keys(), *raw.metadata.values()])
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
            if proto in ("", "ramp", "failure", "subfailure", "sub-failure"):
                speed_note = _recorded_speed_note(curve, rate, v)
                if speed_note:
                    curve = replace(curve, notes=curve.notes + (speed_note,))
            specimens.append(Specimen(
                id=sid, curve=curve, length_mm=L, area_mm2=A, strain_rate_per_s=rate,
                crosshead_mm_per_s=v, group=group, rupture_site=r.get("rupture_site", "").strip(),
                linear_range_mm=lin, metadata=meta, geometry_source=geo_source,
                exclude_reason=exclusion_reason(r.get("exclude", ""))))
        except LigfitError as exc:  # every row is read before any problem is reported
            sid = id_key(r.get("specimen", "")) or f"row {int(idx) + 2}"
            failures.append((sid, str(exc)))
            first_error = first_error or exc
            specimens.append(_unreadable(sid, r, sheet, group_by, str(exc)))
    if failures and not keep_going:
        if len(failures) == 1 and first_error is not None:
            raise first_error
        raise SpecimenProblemError(sheet, failures)

    notes: list[str] = []
    by_file: dict[str, list[str]] = {}
    for s in specimens:
        if s.curve.source:
            by_file.setdefault(str(Path(s.curve.source).resolve()), []).append(s.id)
    for f, ids in by_file.items():
        if len(ids) > 1:  # a copy-paste slip counts one test as several specimens
            notes.append(f"specimens {', '.join(ids)} read the same curve file "
                         f"({Path(f).name}): each row counts as a specimen in the statistics; "
                         "a copy-paste slip in the sheet's file column?")
    n_rates = len({s.strain_rate_per_s for s in specimens})
    n_speeds = len({s.crosshead_mm_per_s for s in specimens})
    if default_grouping and rate_from_length and n_rates > n_speeds:
        # one crosshead speed over specimens of different lengths gives one rate per
        # specimen: grouping by rate would make groups of one
        specimens = [replace(s, group=f"{s.crosshead_mm_per_s:g}") for s in specimens]
        group_by = "crosshead_mm_per_s"
        notes.append(f"no group column: the strain rates come from each specimen's length "
                     f"({n_rates} different rates at {n_speeds} crosshead speed(s)), so the "
                     "specimens are grouped by crosshead_mm_per_s; add a group column to "
                     "group otherwise")
    analysis = dict(manifest.get("analysis", {}))
    overrides = analysis.pop("overrides", None)
    if overrides is not None and not isinstance(overrides, str):
        raise InputFileError(p, f"[analysis] overrides must be the path of an overrides file "
                             f"(text); found {overrides!r}", 'write e.g. overrides = '
                             '"overrides.csv"', "[analysis] overrides")
    st = Study(specimens=tuple(specimens), source=str(p), group_column=group_by,
               name=study_opts.get("name", p.stem), tissue=study_opts.get("tissue", ""),
               synthetic=bool(study_opts.get("synthetic", False)) or any_marked,
               analysis=analysis, fit=manifest.get("fit", {}),
               report=_report_options(p, manifest.get("report", {})), notes=tuple(notes),
               validation=_validation_path(p, study_opts.get("validation")),
               failures=tuple(failures), import_settings=imp,
               study_settings=StudySettings.from_mapping(study_opts, f"{p} [study]"))
    if overrides:
        st = st.with_overrides((p.parent / str(overrides)).resolve())
    return st


class SpecimenProblemError(InputFileError):
    """Specimens that cannot be read or analysed, all listed: ``lines`` holds one line each
    (the command line prints them so); a single problem is its own one-line message."""

    def __init__(self, source: object, problems: Sequence[tuple[str, str]],
                 analysed: bool = False):
        self.problems = list(problems)
        n = len(self.problems)
        them = "them" if n > 1 else "it"
        self.path, self.where = str(source), None
        if n == 1:  # one problem: its own one-line message
            self.lines = [self.problems[0][1]]
        else:
            self.lines = [
                f"{source}: {n} specimens cannot be used (every specimen was read"
                f"{' and analysed' if analysed else ''} first):",
                *(f"{sid}: {msg}" for sid, msg in self.problems),
                f"fix {them}, exclude {them} (column exclude), or run ligfit analyze with "
                f"--keep-going to analyse the rest and mark {them} excluded"]
        LigfitError.__init__(self, "\n".join(self.lines))


def _unreadable(sid: str, r: Any, sheet: Path, group_by: str, problem: str) -> Specimen:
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
                    geometry_source="not read", exclude_reason=f"could not be read: {problem}")


def _validation_path(manifest: Path, value: Any) -> str:
    """``[study] validation``: a sheet or manifest of independent specimens, relative to
    the manifest; checked to exist here, read when the analysis validates the fit."""
    if value in (None, ""):
        return ""
    path = (manifest.parent / str(value)).resolve()
    if path == manifest.resolve():
        raise InputFileError(manifest, "[study] validation names this study itself",
                             "give a study of other, independent specimens")
    if not path.is_file():
        raise InputFileError(manifest, f"[study] validation study '{value}' does not exist",
                             "fix the path (relative to the manifest)")
    return str(path)


def _report_options(manifest: Path, opts: dict[str, Any]) -> dict[str, Any]:
    out = dict(opts)
    if "figures" in out:  # checked by _read_manifest, before any curve was read
        out["figures"] = figure_formats(out["figures"])
    if "literature" in out:  # extra literature rows, relative to the manifest
        lit = (manifest.parent / str(out["literature"])).resolve()
        if not lit.is_file():
            raise InputFileError(manifest, f"[report] literature file '{out['literature']}' "
                                 "does not exist", "fix the path (relative to the manifest)")
        out["literature"] = str(lit)
    return out
