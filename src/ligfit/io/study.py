"""Studies: the specimen sheet, the optional TOML manifest, and the curves they point to.

:func:`load_study` runs the steps of loading, each its own function: read the manifest
and locate the sheet (:mod:`ligfit.io.manifest`), read and check the sheet
(:mod:`ligfit.io.sheet`), decide the grouping, read every row into a specimen
(:mod:`ligfit.io.specimen`, every row read before any problem is reported), note files
read twice and regroup when the rates come from the lengths, then assemble the
:class:`Study` and apply an overrides file.  The names of those modules that outside code
imports from here (``ligfit.io.study.Curve``, ``Specimen``, ``read_overrides`` ...) are
re-exported.
"""

from __future__ import annotations

import os
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

import pandas as pd

from ..core.errors import InputFileError, LigfitError, shown
from ..core.progress import terminal
from ..core.settings import (
    AnalysisSettings,
    FitSettings,
    ImportSettings,
    ReportSettings,
    StudySettings,
)
from . import guard
from .manifest import read_manifest, report_options, validation_path
from .sheet import (
    REQUIRED,
    exclusion_reason,
    id_key,
    missing_group,
    read_overrides,
    read_sheet,
    refuse_duplicate_ids,
    sheet_number,
)
from .specimen import RowFlags, resolve_geometry, specimen_from_row, unreadable

if TYPE_CHECKING:  # annotations only (issue 38: the import chain)
    from .specimen import Specimen

__all__ = ["SpecimenProblemError", "Study", "load_study"]

#: the old private names (kept: tests and older code import them from here)
_read_manifest = read_manifest
_number = sheet_number
_unreadable = unreadable
_resolve_geometry = resolve_geometry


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


def _manifest_and_sheet(p: Path) -> tuple[dict[str, Any], Path]:
    """The manifest (empty for a sheet given directly) and the sheet it names.

    A manifest's ``[import]`` read limits are applied (:func:`ligfit.io.guard.configure`).

    Raises
    ------
    InputFileError
        When the sheet does not exist, or ``sheet_name`` names a worksheet of a CSV.
    """
    manifest: dict[str, Any] = {}
    sheet = p
    if p.suffix.lower() == ".toml":
        manifest = read_manifest(p)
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
    return manifest, sheet


def _specimen_sheet(sheet: Path, sheet_name: str | None) -> pd.DataFrame:
    """The sheet, refused without its required columns, without rows, or with an id twice."""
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
    return df


def _grouping(p: Path, sheet: Path, df: pd.DataFrame, study_opts: Mapping[str, Any]
              ) -> tuple[str, bool]:
    """The grouping column (``[study] group_by``, else ``group``, else the strain rate) and
    whether it is the default (neither given).

    Raises
    ------
    InputFileError
        For a ``group_by`` column not in the sheet, and for an included specimen with an
        empty group cell (a nameless group would enter every statistic), before any curve
        is read.
    """
    group_by = study_opts.get("group_by", "group" if "group" in df.columns else
                              "strain_rate_per_s")
    default_grouping = "group_by" not in study_opts and "group" not in df.columns
    if group_by not in df.columns and group_by != "strain_rate_per_s":
        raise InputFileError(p, f"group_by column '{group_by}' is not in the sheet",
                             "name an existing column")
    if group_by not in ("strain_rate_per_s", "crosshead_mm_per_s"):  # (those two come from
        # the export when the cell is empty) an excluded specimen may leave it blank: it is
        # read and shown but is in no statistic, average or fit (re-including it by
        # overrides or with_exclusions is refused, _refuse_groupless).
        _refuse_blank_groups(sheet, df, group_by, "group_by" in study_opts)
    return group_by, default_grouping


def _refuse_blank_groups(sheet: Path, df: pd.DataFrame, group_by: str, named: bool) -> None:
    """Refuse an included specimen whose ``group_by`` cell is empty, naming every such row
    (``named``: the column was named by ``[study] group_by``, which changes the fix)."""
    blank = [(int(i) + 2, str(r["specimen"]).strip()) for i, r in df.iterrows()
             if missing_group(r[group_by]) and not exclusion_reason(r.get("exclude", ""))]
    if not blank:
        return
    (row, sid), more = blank[0], [str(b[0]) for b in blank[1:]]
    fix = (f"give the specimen's {group_by}, exclude it (column exclude), or "
           + ("drop the group column to group by strain rate" if not named
              else "set [study] group_by to another column"))
    raise InputFileError(sheet, f"specimen '{sid}' has an empty {group_by} cell "
                         "(every specimen in the statistics needs a group"
                         + (f"; rows {', '.join(more)} are empty too" if more else "")
                         + ")", fix, f"row {row}, column {group_by}")


@dataclass
class _Rows:
    """Every row of the sheet read: the specimens (an excluded placeholder for a row that
    cannot be read), the problems, and what the rows say about the study."""

    specimens: list[Specimen] = field(default_factory=list)
    failures: list[tuple[str, str]] = field(default_factory=list)  # (specimen, problem)
    first_error: LigfitError | None = None
    flags: RowFlags = field(default_factory=RowFlags)


def _read_rows(sheet: Path, df: pd.DataFrame, imp: ImportSettings, group_by: str,
               progress: bool) -> _Rows:
    """Read every row (:func:`ligfit.io.specimen.specimen_from_row`), collecting problems;
    a progress bar on a terminal when asked."""
    out = _Rows()
    rows = list(df.iterrows())
    iterator: Any = rows
    if progress and len(rows) > 1 and terminal():
        from tqdm import tqdm

        iterator = tqdm(rows, desc="reading curves", unit="specimen", leave=False, disable=None)
    columns = list(df.columns)
    for idx, r in iterator:
        try:
            out.specimens.append(specimen_from_row(sheet, idx, r, columns, imp, group_by,
                                                   out.flags))
        except LigfitError as exc:  # every row is read before any problem is reported
            sid = id_key(r.get("specimen", "")) or f"row {int(idx) + 2}"
            out.failures.append((sid, str(exc)))
            out.first_error = out.first_error or exc
            out.specimens.append(unreadable(sid, r, sheet, group_by, str(exc)))
    return out


def _shared_file_notes(specimens: Sequence[Specimen]) -> list[str]:
    """A note for each curve file that several rows read (a copy-paste slip counts one
    test as several specimens)."""
    notes: list[str] = []
    by_file: dict[str, list[str]] = {}
    for s in specimens:
        if s.curve.source:
            by_file.setdefault(str(Path(s.curve.source).resolve()), []).append(s.id)
    for f, ids in by_file.items():
        if len(ids) > 1:
            notes.append(f"specimens {', '.join(ids)} read the same curve file "
                         f"({Path(f).name}): each row counts as a specimen in the statistics; "
                         "a copy-paste slip in the sheet's file column?")
    return notes


def _by_crosshead_when_rates_vary(specimens: list[Specimen], group_by: str,
                                  default_grouping: bool, rate_from_length: bool
                                  ) -> tuple[list[Specimen], str, list[str]]:
    """Group by crosshead speed when no grouping was asked for and the rates come from each
    specimen's length: one crosshead speed over specimens of different lengths gives one
    rate per specimen, and grouping by rate would make groups of one."""
    n_rates = len({s.strain_rate_per_s for s in specimens})
    n_speeds = len({s.crosshead_mm_per_s for s in specimens})
    if not (default_grouping and rate_from_length and n_rates > n_speeds):
        return specimens, group_by, []
    return ([replace(s, group=f"{s.crosshead_mm_per_s:g}") for s in specimens],
            "crosshead_mm_per_s",
            [f"no group column: the strain rates come from each specimen's length "
             f"({n_rates} different rates at {n_speeds} crosshead speed(s)), so the "
             "specimens are grouped by crosshead_mm_per_s; add a group column to "
             "group otherwise"])


def _analysis_section(p: Path, manifest: Mapping[str, Any]) -> tuple[dict[str, Any], Any]:
    """``[analysis]`` without its ``overrides`` key, and that key (the path of an
    overrides file, or None)."""
    analysis = dict(manifest.get("analysis", {}))
    overrides = analysis.pop("overrides", None)
    if overrides is not None and not isinstance(overrides, str):
        raise InputFileError(p, f"[analysis] overrides must be the path of an overrides file "
                             f"(text); found {shown(overrides)}", 'write e.g. overrides = '
                             '"overrides.csv"', "[analysis] overrides")
    return analysis, overrides


def _load_study(p: Path, progress: bool, keep_going: bool) -> Study:
    guard.check_path(p, "study file")
    manifest, sheet = _manifest_and_sheet(p)
    df = _specimen_sheet(sheet, manifest.get("study", {}).get("sheet_name"))
    imp = ImportSettings.from_mapping(manifest.get("import"), f"{p} [import]")
    study_opts = manifest.get("study", {})
    group_by, default_grouping = _grouping(p, sheet, df, study_opts)
    read = _read_rows(sheet, df, imp, group_by, progress)
    if read.failures and not keep_going:
        if len(read.failures) == 1 and read.first_error is not None:
            raise read.first_error
        raise SpecimenProblemError(sheet, read.failures)
    notes = _shared_file_notes(read.specimens)
    specimens, group_by, regrouped = _by_crosshead_when_rates_vary(
        read.specimens, group_by, default_grouping, read.flags.rate_from_length)
    analysis, overrides = _analysis_section(p, manifest)
    st = Study(specimens=tuple(specimens), source=str(p), group_column=group_by,
               name=study_opts.get("name", p.stem), tissue=study_opts.get("tissue", ""),
               synthetic=bool(study_opts.get("synthetic", False)) or read.flags.marked,
               analysis=analysis, fit=manifest.get("fit", {}),
               report=report_options(p, manifest.get("report", {})),
               notes=tuple(notes + regrouped),
               validation=validation_path(p, study_opts.get("validation")),
               failures=tuple(read.failures), import_settings=imp,
               study_settings=StudySettings.from_mapping(study_opts, f"{p} [study]"))
    if overrides:
        st = st.with_overrides((p.parent / str(overrides)).resolve())
    return st
