"""Output sets: every file of ``analyze``/``demo``/``stats`` rendered in memory, then put into
the output folder as a whole.

How a set is written (:func:`write_set`):

1. Every file is written into a staging folder beside the target (``.NAME.ligfit-staging-*``),
   with a manifest ``ligfit-outputs.json`` (ligfit version, command, time, files).
2. Files of the folder that ligfit did not write in its previous run (not in the old
   manifest) are hard-linked into the staging folder, untouched; ligfit's own files of the
   previous run that the new set does not contain (stale files) are left out.
3. The staging folder and the target are swapped in one atomic ``renameat2(RENAME_EXCHANGE)``
   (on systems without it, two renames in quick succession), and the old folder is removed.

A failure, Ctrl-C or a kill before step 3 leaves the old folder as it was; after step 3 the
new set is complete. Files follow the umask (0644 and 0755 under umask 022).
"""

from __future__ import annotations

import ctypes
import ctypes.util
import datetime as dt
import json
import os
import shutil
import signal
import tempfile
import time
from collections.abc import Iterator, Mapping, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import TYPE_CHECKING, Any

from .._version import __version__
from ..constants import DEFAULT_FIGURE_FORMATS
from ..io.write import dir_mode, file_mode
from .figures import collect_figures, figure_tasks, stats_figures
from .folder import check_out_dir
from .report import figure_free_context, render_report
from .tables import csv_bytes
from .workbook import fit_table, workbook_bytes

if TYPE_CHECKING:  # pragma: no cover
    from ..parallel import Helper
    from ..pipeline import AnalysisOutput, StatsOutput

MANIFEST = "ligfit-outputs.json"
STAGING = ".ligfit-staging-"
OLD = ".ligfit-old-"
#: Staging folders older than this (s) are leftovers of a killed run and are removed.
LEFTOVER_AGE_S = 600.0


def analysis_files(o: AnalysisOutput, *, figures: bool = True, xlsx: bool = True,
                   figure_formats: Sequence[str] | None = None,
                   helper: Helper | None = None) -> dict[str, bytes]:
    """Every output of an analysis (docs/file-formats.md): relative file name -> bytes.

    ``figure_formats`` (default: the study manifest's ``[report] figures``, else PNG only)
    lists the figure formats; PNG is always written, since the report embeds it.  A
    ``helper`` process draws the QA figures beside the others (same bytes).
    """
    asked = figure_formats or o.study.report.get("figures") or DEFAULT_FIGURE_FORMATS
    formats = ("png", *[f for f in asked if f != "png"])  # the report embeds the PNGs
    # the helper draws while this process writes the tables
    drawing = figure_tasks(o, formats, helper) if figures else None
    files: dict[str, bytes] = {
        "properties.csv": csv_bytes(o.properties), "group_summary.csv": csv_bytes(o.summary),
        "kruskal_wallis.csv": csv_bytes(o.kruskal), "pairwise.csv": csv_bytes(o.pairwise)}
    if len(o.sites):
        files["rupture_sites.csv"] = csv_bytes(o.sites.reset_index())
    files["fit.json"] = (o.fit.to_json() + "\n").encode("utf-8")
    if o.fit_paper is not None:
        files["fit_paper_mode.json"] = (o.fit_paper.to_json() + "\n").encode("utf-8")
    files["predictions.csv"] = csv_bytes(o.predictions)
    files["average_curves.csv"] = csv_bytes(o.average)
    if len(o.loro):
        files["leave_one_rate_out.csv"] = csv_bytes(o.loro)
    if len(o.comparison):
        files["model_comparison.csv"] = csv_bytes(o.comparison)
    if xlsx:
        sheets = {"properties": o.properties, "group_summary": o.summary,
                  "kruskal_wallis": o.kruskal, "pairwise": o.pairwise}
        if len(o.sites):
            sheets["rupture_sites"] = o.sites.reset_index()
        sheets["fit"] = fit_table(o.fit)
        files["results.xlsx"] = workbook_bytes(sheets)
    report = figure_free_context(o)  # while the helper draws
    figs = collect_figures(drawing) if drawing is not None else {}
    if o.validation is not None:
        from .validation import validation_files

        vfiles = validation_files(o.validation, o.fit.model.name, figures=figures,
                                  figure_formats=formats, synthetic=bool(
                                      o.study.synthetic
                                      or o.fit.settings.get("data") == "SYNTHETIC"))
        for name, data in vfiles.items():
            if name.startswith("figures/"):
                figs[name.removeprefix("figures/")] = data
            else:
                files[name] = data
    files.update({f"figures/{k}": v for k, v in figs.items()})
    notes = [n for n in getattr(o, "fit_notes", ()) if n]
    text = o.fit.report() + ("\n[[Validation and predictions]]\n" + "\n".join(
        f"    {n}" for n in notes) if notes else "")
    files["fit_report.txt"] = (text + "\n").encode("utf-8")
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


def read_manifest(out_dir: str | Path) -> dict[str, Any]:
    """The ``ligfit-outputs.json`` of a folder, or ``{}`` when there is none (or it is broken)."""
    try:
        m = json.loads((Path(out_dir) / MANIFEST).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return {}
    return m if isinstance(m, dict) and isinstance(m.get("files"), list) else {}


@contextmanager
def _sigint_ignored() -> Iterator[None]:
    """Ignore Ctrl-C while the set is swapped into place (a few system calls)."""
    try:
        old = signal.signal(signal.SIGINT, signal.SIG_IGN)
    except ValueError:  # not the main thread: signals go to the main thread anyway
        yield
        return
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, old)


_RENAME_EXCHANGE = 2
_AT_FDCWD = -100


def _exchange(a: Path, b: Path) -> bool:
    """Swap two paths atomically (Linux renameat2); False when the system cannot."""
    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c"), use_errno=True)
        fn = libc.renameat2
    except (OSError, AttributeError, TypeError):
        return False
    fn.argtypes = [ctypes.c_int, ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p, ctypes.c_uint]
    if fn(_AT_FDCWD, os.fsencode(a), _AT_FDCWD, os.fsencode(b), _RENAME_EXCHANGE) == 0:
        return True
    err = ctypes.get_errno()
    if err in (22, 38, 95):  # EINVAL, ENOSYS, EOPNOTSUPP: file system cannot exchange
        return False
    raise OSError(err, os.strerror(err), str(b))


def _raise(exc: OSError) -> None:
    raise exc  # an unreadable folder of the user's: stop rather than lose it


def _keep_foreign(target: Path, stage: Path, ours: set[str]) -> None:
    """Hard-link every file of ``target`` that ligfit does not own into ``stage``.

    Where the file system refuses hard links, the file is copied with its metadata.
    """
    for root, dirs, names in os.walk(target, onerror=_raise):
        rel = Path(root).relative_to(target)
        if not dirs and not names and rel != Path("."):  # an empty folder of the user's
            (stage / rel).mkdir(parents=True, exist_ok=True)
        links = [d for d in dirs if (Path(root) / d).is_symlink()]
        dirs[:] = [d for d in dirs if d not in links]
        for name in [*names, *links]:
            r = (rel / name).as_posix()
            src, dst = Path(root) / name, stage / rel / name
            if r in ours or dst.exists() or dst.is_symlink():  # ligfit's, or replaced by new
                continue
            dst.parent.mkdir(parents=True, exist_ok=True)
            if src.is_symlink():
                os.symlink(os.readlink(src), dst)
                continue
            try:
                os.link(src, dst)
            except OSError:
                shutil.copy2(src, dst)


def _rescue(old: Path, target: Path, ours: set[str]) -> None:
    """Move back any foreign file that appeared in the old folder while the set was staged."""
    for root, _dirs, names in os.walk(old):
        rel = Path(root).relative_to(old)
        for name in names:
            r = (rel / name).as_posix()
            if r not in ours and not (target / rel / name).exists():
                (target / rel).mkdir(parents=True, exist_ok=True)
                os.rename(Path(root) / name, target / rel / name)


def write_set(files: Mapping[str, bytes], out_dir: str | Path,
              command: Sequence[str] = (), settings: Mapping[str, Any] | None = None
              ) -> list[Path]:
    """Put a whole output set (relative name -> bytes) into ``out_dir``; see the module notes.

    Parameters
    ----------
    files : mapping
        Relative file name (``/``-separated) -> content.
    out_dir : str or Path
        The output folder (created if missing).
    command : sequence of str
        The command line, recorded in the manifest.
    settings : mapping, optional
        The run's effective settings by section (:func:`ligfit.pipeline.effective_settings`),
        recorded in the manifest under ``settings``.

    Returns
    -------
    list of Path
        The files of the new set in ``out_dir`` (the manifest last).
    """
    # a symlink to a folder: write into the folder it points to, not over the link
    target = check_out_dir(out_dir).resolve()
    target.parent.mkdir(parents=True, exist_ok=True)
    names = sorted(files)
    manifest = {"ligfit_version": __version__, "command": list(command),
                "time": dt.datetime.now(dt.UTC).isoformat(timespec="seconds"),
                "files": [*names, MANIFEST],
                **({"settings": dict(settings)} if settings is not None else {})}
    stage = Path(tempfile.mkdtemp(prefix=f".{target.name}{STAGING}", dir=target.parent))
    try:
        fmode, dmode = file_mode(), dir_mode()
        for name in names:
            p = stage / name
            p.parent.mkdir(parents=True, exist_ok=True)
            p.write_bytes(files[name])
        (stage / MANIFEST).write_text(json.dumps(manifest, indent=2) + "\n", encoding="utf-8")
        for root, dirs, fnames in os.walk(stage):
            for f in fnames:
                os.chmod(Path(root) / f, fmode)
            for dname in dirs:
                os.chmod(Path(root) / dname, dmode)
        if target.exists():
            os.chmod(stage, target.stat().st_mode & 0o7777)
            ours = set(read_manifest(target).get("files", []))
            _keep_foreign(target, stage, ours)
            with _sigint_ignored():
                if _exchange(stage, target):
                    old = stage  # now holds the previous set
                else:
                    old = Path(tempfile.mkdtemp(prefix=f".{target.name}{OLD}",
                                                dir=target.parent)) / "set"
                    os.rename(target, old)
                    os.rename(stage, target)
                stage = target  # committed: nothing to clean up on failure
                _rescue(old, target, ours)
            shutil.rmtree(old if old.name != "set" else old.parent, ignore_errors=True)
        else:
            os.chmod(stage, dmode)
            with _sigint_ignored():
                os.rename(stage, target)
                stage = target
    except BaseException:
        if stage != target:
            shutil.rmtree(stage, ignore_errors=True)
        raise
    _remove_leftovers(target)
    return [target / n for n in manifest["files"]]


def _remove_leftovers(target: Path) -> None:
    """Staging or old folders a killed earlier run left beside ``target``."""
    now = time.time()
    for p in target.parent.glob(f".{target.name}.ligfit-*"):
        if (p.is_dir() and p.name.startswith((f".{target.name}{STAGING}",
                                              f".{target.name}{OLD}"))
                and now - p.stat().st_mtime > LEFTOVER_AGE_S):  # not a concurrent run's
            shutil.rmtree(p, ignore_errors=True)
