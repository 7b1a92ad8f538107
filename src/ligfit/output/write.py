"""Output sets: every file of ``analyze``/``demo``/``stats``/``validate`` rendered in memory,
then put into the output folder as a whole.

How a set is written (:func:`write_set`):

1. The folder is checked (:func:`ligfit.output.folder.check_out_set`): not ``/``, a home,
   a folder holding a mount point or a write-protected one, and no file with the set's
   names that the folder's manifest does not list (unless ``force``).
2. Every file is written into a private staging folder (``.ligfit-staging-*`` inside the
   output folder; ``.NAME.ligfit-staging-*`` beside a folder that does not exist yet), with
   a manifest ``ligfit-outputs.json`` (ligfit version, command, time, files).  The staging
   folder holds a lock while the run lives.
3. A new folder is renamed into place whole.  Into an existing folder the files are moved
   one by one (``rename``: each file is the old or the new one, never half), under a lock
   on the folder and with Ctrl-C held off; then ligfit's files of the previous set that
   the new one lacks are removed.  The folder itself is never replaced: its inode, owner,
   mode and every file ligfit did not write stay as they are.

A failure, Ctrl-C or a kill before step 3 leaves the old set as it was.  The moves of step
3 take milliseconds; a kill -9 inside them leaves files of both sets, every one listed in
the manifest, and the next run replaces them.  Staging folders that killed runs left are
removed by the next run (its user's, older than it, their lock free).  Files follow the
umask (0644 and 0755 under umask 022).
"""

from __future__ import annotations

import datetime as dt
import json
import os
import shutil
import signal
import stat
import tempfile
import time
from collections.abc import Iterator, Mapping, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import TYPE_CHECKING, Any

from ..report.text import fit_report

try:
    import fcntl
except ImportError:  # pragma: no cover - not POSIX
    fcntl = None  # type: ignore[assignment]

from .._version import __version__
from ..core.constants import DEFAULT_FIGURE_FORMATS
from ..core.errors import LigfitError
from ..io.write import dir_mode, file_mode
from .figures import collect_figures, figure_tasks, stats_figures
from .folder import MANIFEST, check_out_set, check_outputs_record, read_manifest, safe_name
from .report import figure_free_context, render_report
from .tables import csv_bytes, findings_table, influence_table
from .workbook import fit_table, workbook_bytes

if TYPE_CHECKING:  # pragma: no cover
    from ..core.parallel import Pool
    from ..pipeline import AnalysisOutput
    from ..stats.step import StatsOutput

__all__ = ["analysis_files", "stats_files", "write_set"]

#: Prefix of a staging folder (inside an existing output folder; ``.NAME`` + it beside a new one).
STAGING = ".ligfit-staging-"
#: Prefix of the old-set folders earlier versions left beside the output folder.
OLD = ".ligfit-old-"
#: The lock file a running write holds in its staging folder.
LOCK = ".lock"
#: New files are created with O_EXCL and, where the system has it, O_NOFOLLOW.
_NOFOLLOW = getattr(os, "O_NOFOLLOW", 0)


def _figure_formats(o: AnalysisOutput, figure_formats: Sequence[str] | None) -> tuple[str, ...]:
    """The figure formats of an analysis' set: PNG first and always (the report embeds the
    PNGs), then those asked (default: the manifest's ``[report] figures``)."""
    asked = figure_formats or o.study.report.get("figures") or DEFAULT_FIGURE_FORMATS
    return ("png", *[f for f in asked if f != "png"])  # the report embeds the PNGs


def _repeated_tables(o: AnalysisOutput) -> dict[str, Any]:
    """The ramps and repeated-measures tables by name (None where there is none)."""
    return {"ramps": o.ramps if o.ramps is not None and len(o.ramps) else None,
            "friedman": o.friedman, "wilcoxon": o.wilcoxon, "mixed_model": o.mixed_model}


def _table_files(o: AnalysisOutput, repeated: Mapping[str, Any]) -> dict[str, bytes]:
    """The tables (CSV) and fits (JSON) of an analysis' set, in file order: those that apply
    only (rupture sites when recorded, cycles for load-unload and cyclic records, ...)."""
    files: dict[str, bytes] = {
        "properties.csv": csv_bytes(o.properties), "group_summary.csv": csv_bytes(o.summary),
        "kruskal_wallis.csv": csv_bytes(o.kruskal), "pairwise.csv": csv_bytes(o.pairwise)}
    if len(o.sites):
        files["rupture_sites.csv"] = csv_bytes(o.sites.reset_index())
    files.update({f"{k}.csv": csv_bytes(v) for k, v in repeated.items() if v is not None})
    files["fit.json"] = (o.fit.to_json() + "\n").encode("utf-8")
    if o.fit_paper is not None:
        files["fit_paper_mode.json"] = (o.fit_paper.to_json() + "\n").encode("utf-8")
    if o.fit.influence:
        files["influence.csv"] = csv_bytes(influence_table(o.fit))
    files["predictions.csv"] = csv_bytes(o.predictions)
    files["findings.csv"] = csv_bytes(findings_table(o.findings))
    cycles = getattr(o, "cycles", None)
    if cycles is not None and len(cycles):  # load-unload and cyclic records
        files["cycles.csv"] = csv_bytes(cycles)
    files["average_curves.csv"] = csv_bytes(o.average)
    if len(o.loro):
        files["leave_one_rate_out.csv"] = csv_bytes(o.loro)
    if len(o.comparison):
        files["model_comparison.csv"] = csv_bytes(o.comparison)
    return files


def _analysis_workbook(o: AnalysisOutput, repeated: Mapping[str, Any]) -> bytes:
    """``results.xlsx`` of an analysis: one worksheet per table, and the fit."""
    sheets = {"properties": o.properties, "group_summary": o.summary,
              "kruskal_wallis": o.kruskal, "pairwise": o.pairwise}
    if len(o.sites):
        sheets["rupture_sites"] = o.sites.reset_index()
    sheets.update({k: v for k, v in repeated.items() if v is not None})
    sheets["fit"] = fit_table(o.fit)
    sheets["findings"] = findings_table(o.findings)
    if o.fit.influence:
        sheets["influence"] = influence_table(o.fit)
    return workbook_bytes(sheets)


def _validation_outputs(o: AnalysisOutput, figures: bool, formats: Sequence[str]
                        ) -> tuple[dict[str, bytes], dict[str, bytes]]:
    """The files of the validation on independent specimens (``[study] validation``): the
    tables by file name, and the figures by name inside ``figures/`` (both empty without
    a validation)."""
    files: dict[str, bytes] = {}
    figs: dict[str, bytes] = {}
    if o.validation is None:
        return files, figs
    from .validation import validation_files

    vfiles = validation_files(o.validation, o.fit.model.name, figures=figures,
                              figure_formats=formats, synthetic=bool(
                                  o.study.synthetic
                                  or o.fit.settings.synthetic))
    for name, data in vfiles.items():
        if name.startswith("figures/"):
            figs[name.removeprefix("figures/")] = data
        else:
            files[name] = data
    return files, figs


def _fit_report_bytes(o: AnalysisOutput) -> bytes:
    """``fit_report.txt``: the fit's text report and the run's notes on validation and
    predictions."""
    notes = [n for n in getattr(o, "fit_notes", ()) if n]
    text = fit_report(o.fit) + ("\n[[Validation and predictions]]\n" + "\n".join(
        f"    {n}" for n in notes) if notes else "")
    return (text + "\n").encode("utf-8")


def analysis_files(o: AnalysisOutput, *, figures: bool = True, xlsx: bool = True,
                   figure_formats: Sequence[str] | None = None,
                   pool: Pool | None = None) -> dict[str, bytes]:
    """Every output of an analysis (ligfit/docs/file-formats.md): relative file name -> bytes.

    ``figure_formats`` (default: the study manifest's ``[report] figures``, else PNG only)
    lists the figure formats; PNG is always written, since the report embeds it.  A worker
    ``pool`` (:func:`ligfit.core.parallel.pool`) draws the figures beside the tables (same
    bytes).
    """
    formats = _figure_formats(o, figure_formats)
    # the pool draws while this process writes the tables
    drawing = figure_tasks(o, formats, pool) if figures else None
    repeated = _repeated_tables(o)
    files = _table_files(o, repeated)
    if xlsx:
        files["results.xlsx"] = _analysis_workbook(o, repeated)
    report = figure_free_context(o)  # while the pool draws
    figs = collect_figures(drawing) if drawing is not None else {}
    if figures and o.friedman is not None:
        from .repeated_figures import repeated_figures

        figs.update(repeated_figures(o, formats))
    vfiles, vfigs = _validation_outputs(o, figures, formats)
    files.update(vfiles)
    figs.update(vfigs)
    files.update({f"figures/{k}": v for k, v in figs.items()})
    files["fit_report.txt"] = _fit_report_bytes(o)
    files["report.html"] = render_report(o, figs, [*files, MANIFEST], report).encode("utf-8")
    return files


def stats_files(s: StatsOutput, *, figures: bool = True, xlsx: bool = True,
                figure_formats: Sequence[str] = DEFAULT_FIGURE_FORMATS) -> dict[str, bytes]:
    """Every output of ``ligfit stats``: relative file name -> bytes."""
    files = {"group_summary.csv": csv_bytes(s.summary), "kruskal_wallis.csv": csv_bytes(s.kruskal),
             "pairwise.csv": csv_bytes(s.pairwise), "dunn.csv": csv_bytes(s.dunn)}
    if s.sites is not None:
        files["rupture_sites.csv"] = csv_bytes(s.sites.reset_index())
    if xlsx:
        sheets = {"properties": s.table, "group_summary": s.summary,
                  "kruskal_wallis": s.kruskal, "pairwise": s.pairwise, "dunn": s.dunn}
        if s.sites is not None:
            sheets["rupture_sites"] = s.sites.reset_index()
        files["results.xlsx"] = workbook_bytes(sheets)
    if figures:
        files.update({f"figures/{k}": v for k, v in stats_figures(s, figure_formats).items()})
    return files


def _stage_dir(parent: Path, prefix: str) -> tuple[Path, int]:
    """A new private staging folder in ``parent`` and an open lock on it (held while this run
    uses it: a staging folder whose lock can be taken is a killed run's leftover)."""
    stage = Path(tempfile.mkdtemp(prefix=prefix, dir=parent))
    fd = os.open(stage / LOCK, os.O_RDWR | os.O_CREAT | os.O_EXCL | _NOFOLLOW, 0o600)
    _lock(fd, blocking=True)
    return stage, fd


def _lock(fd: int, blocking: bool) -> bool:
    """An exclusive ``flock`` on ``fd``; False when another process holds it (non-blocking)."""
    if fcntl is None:  # pragma: no cover - not POSIX
        return True
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | (0 if blocking else fcntl.LOCK_NB))
    except BlockingIOError:
        return False
    return True


@contextmanager
def _sigint_ignored() -> Iterator[None]:
    """Ignore Ctrl-C while the set is moved into place (a few system calls)."""
    try:
        old = signal.signal(signal.SIGINT, signal.SIG_IGN)
    except ValueError:  # not the main thread: signals go to the main thread anyway
        yield
        return
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, old)


@contextmanager
def _folder_locked(target: Path) -> Iterator[None]:
    """Hold an exclusive lock on the output folder itself: two runs into one folder commit
    one after the other, each set whole."""
    fd = os.open(target, os.O_RDONLY | getattr(os, "O_DIRECTORY", 0))
    try:
        _lock(fd, blocking=True)
        yield
    finally:
        os.close(fd)


def _write_stage(stage: Path, files: Mapping[str, bytes], manifest: Mapping[str, Any]) -> None:
    """Every file of the set and its manifest into the (private) staging folder, with the
    modes the umask gives."""
    fmode = file_mode()
    for name in sorted(files):
        p = stage / name
        p.parent.mkdir(parents=True, exist_ok=True)  # mode from the umask
        fd = os.open(p, os.O_WRONLY | os.O_CREAT | os.O_EXCL | _NOFOLLOW, 0o600)
        with os.fdopen(fd, "wb") as fh:
            fh.write(files[name])
            os.fchmod(fh.fileno(), fmode)
    _write_json(stage / MANIFEST, manifest, fmode)


def _write_json(path: Path, data: Mapping[str, Any], mode: int) -> None:
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL | _NOFOLLOW, 0o600)
    with os.fdopen(fd, "w", encoding="utf-8") as fh:
        fh.write(json.dumps(data, indent=2) + "\n")
        os.fchmod(fh.fileno(), mode)


def _commit(stage: Path, target: Path, names: Sequence[str], manifest: Mapping[str, Any],
            old: Sequence[str]) -> None:
    """Move the staged set into ``target`` file by file (the folder itself stays: its inode,
    owner and mode), then remove ligfit's files of the previous set that the new one lacks.

    First the manifest lists both sets, so that whatever a kill in between leaves is listed
    (and replaced by the next run); last it lists the new set alone.
    """
    both = sorted({*old, *manifest["files"]})
    union = stage / (MANIFEST + ".both")
    _write_json(union, {**manifest, "files": both}, file_mode())
    os.replace(union, target / MANIFEST)
    for name in names:
        dst = target / name
        dst.parent.mkdir(parents=True, exist_ok=True)  # mode from the umask
        os.replace(stage / name, dst)
    new = set(manifest["files"])
    for name in old:
        if name in new:
            continue
        p = target / name
        if p.is_symlink() or p.is_file():
            p.unlink(missing_ok=True)
            _prune_empty(p.parent, target)
    os.replace(stage / MANIFEST, target / MANIFEST)


def _prune_empty(folder: Path, top: Path) -> None:
    """Remove ``folder`` and its parents up to ``top`` (kept) while they are empty (a folder
    that held only ligfit's stale files)."""
    while folder != top and top in folder.parents:
        try:
            folder.rmdir()
        except OSError:
            return
        folder = folder.parent


def write_set(files: Mapping[str, bytes], out_dir: str | Path,
              command: Sequence[str] = (), *, force: bool = False,
              settings: Mapping[str, Any] | None = None) -> list[Path]:
    """Put a whole output set (relative name -> bytes) into ``out_dir``; see the module notes.

    Parameters
    ----------
    files : mapping
        Relative file name (``/``-separated) -> content.
    out_dir : str or Path
        The output folder (created if missing).
    command : sequence of str
        The command line, recorded in the manifest.
    force : bool
        Replace files with the set's names that the folder's manifest does not list (else
        refused, :func:`ligfit.output.folder.check_out_set`).
    settings : mapping, optional
        The run's effective settings by section (:func:`ligfit.pipeline.effective_settings`),
        recorded in the manifest under ``settings``.

    Returns
    -------
    list of Path
        The files of the new set in ``out_dir`` (the manifest last).
    """
    started = time.time()
    bad = [n for n in files if not safe_name(n) or n == MANIFEST]
    if bad:
        raise ValueError(f"not a file name of an output set: {bad[0]!r}")
    names = sorted(files)
    # a symlink to a folder: write into the folder it points to, not over the link
    target = _checked_target(out_dir, [*names, MANIFEST], force)
    manifest = {"ligfit_version": __version__, "command": list(command),
                "time": dt.datetime.now(dt.UTC).isoformat(timespec="seconds"),
                "files": [*names, MANIFEST],
                **({"settings": dict(settings)} if settings is not None else {})}
    check_outputs_record(manifest)  # what the reader checks (folder.OUTPUTS_FIELDS)
    if not target.exists():  # a new folder: staged beside it and renamed into place whole
        target.parent.mkdir(parents=True, exist_ok=True)
        stage, fd = _stage_dir(target.parent, f".{target.name}{STAGING}")
        try:
            _write_stage(stage, files, manifest)
            os.unlink(stage / LOCK)
            os.chmod(stage, dir_mode())
            with _sigint_ignored():
                os.rename(stage, target)
        except BaseException:
            shutil.rmtree(stage, ignore_errors=True)
            raise
        finally:
            os.close(fd)
    else:  # the user's folder: staged inside it, then moved in file by file
        stage, fd = _stage_dir(target, STAGING)
        try:
            _write_stage(stage, files, manifest)
            with _folder_locked(target):
                # what another run committed while this one staged: checked again, whole
                check_out_set(target, names=[*names, MANIFEST], force=force)
                old = read_manifest(target).get("files", [])
                with _sigint_ignored():
                    _commit(stage, target, names, manifest, old)
        finally:
            shutil.rmtree(stage, ignore_errors=True)
            os.close(fd)
    _remove_leftovers(target, started)
    return [target / n for n in manifest["files"]]


def _checked_target(out_dir: Path | str, names: list[str], force: bool) -> Path:
    """:func:`check_out_set`; a refusal is looked at again once the folder's lock is free.

    Another run committing into the same folder has moved some of its files in but not yet
    its manifest: for that moment its files look like the user's. Under the folder's lock no
    commit is half done, so only a refusal that holds then is raised.
    """
    try:
        return check_out_set(out_dir, names=names, force=force)
    except LigfitError:
        if not Path(out_dir).is_dir():
            raise
        with _folder_locked(Path(out_dir)):
            return check_out_set(out_dir, names=names, force=force)


def _remove_leftovers(target: Path, started: float) -> None:
    """Staging (or, of earlier versions, old-set) folders that killed earlier runs left in
    ``target`` or beside it: only folders of this user, older than the running one, whose
    lock no running process holds."""
    cands = [*target.glob(f"{STAGING}*"), *target.parent.glob(f".{target.name}{STAGING}*"),
             *target.parent.glob(f".{target.name}{OLD}*")]
    uid = os.getuid() if hasattr(os, "getuid") else None
    for p in cands:
        try:
            st = p.lstat()
        except OSError:
            continue
        if not stat.S_ISDIR(st.st_mode) or (uid is not None and st.st_uid != uid) \
                or st.st_mtime >= started:
            continue
        try:
            fd = os.open(p / LOCK, os.O_RDONLY | _NOFOLLOW)
        except FileNotFoundError:
            fd = None  # an earlier version's, or a run killed before it took its lock
        except OSError:
            continue
        try:
            if fd is None or _lock(fd, blocking=False):
                shutil.rmtree(p, ignore_errors=True)
        finally:
            if fd is not None:
                os.close(fd)
