"""The output-folder and output-file checks, kept free of heavy imports so that the command
line can refuse a bad ``--out`` before it loads pandas or reads any data.

An output folder is ligfit's only where ``ligfit-outputs.json`` says so (docs/guide/outputs.md):
:func:`check_out_set` refuses, before any work, an ``--out`` that is ``/``, a home folder
(or holds one), the folder of one of the run's inputs, holds a mount point, is
write-protected, or holds files with ligfit's output names that its ``ligfit-outputs.json``
does not list (``--force`` replaces those).
"""

from __future__ import annotations

import json
import os
import re
import stat
from collections.abc import Iterable
from pathlib import Path
from typing import Any

from ..core.errors import LigfitError
from ..core.fields import Field, check_fields, object_schema

MANIFEST = "ligfit-outputs.json"

#: Files ``analyze``/``demo`` may write at the top of the folder (figures/ aside).
ANALYSIS_NAMES = ("properties.csv", "group_summary.csv", "kruskal_wallis.csv", "pairwise.csv",
                  "rupture_sites.csv", "fit.json", "fit_paper_mode.json", "fit_report.txt",
                  "predictions.csv", "findings.csv", "average_curves.csv",
                  "leave_one_rate_out.csv",
                  "model_comparison.csv", "results.xlsx", "report.html", "validation.csv",
                  "validation.json", MANIFEST)
#: Files ``stats`` may write at the top of the folder.
STATS_NAMES = ("group_summary.csv", "kruskal_wallis.csv", "pairwise.csv", "dunn.csv",
               "rupture_sites.csv", "results.xlsx", MANIFEST)
#: Files ``validate`` may write at the top of the folder.
VALIDATION_NAMES = ("validation.csv", "validation.json", MANIFEST)
#: The only subfolders an output set has.
SUBFOLDERS = ("figures",)
#: How many names a refusal lists before "and N more".
_LISTED = 6


def check_out_dir(out_dir: str | Path) -> Path:
    """Refuse an output folder that cannot be one, before any data is read.

    Raises
    ------
    LigfitError
        When ``out_dir`` (or a parent) is an existing non-folder.
    """
    d = Path(out_dir)
    for p in (d, *d.parents):
        if p.exists():
            if not p.is_dir():
                raise LigfitError(f"--out {d}: {p} is a file, not a folder; give a folder "
                                  "name (it is created if missing)")
            break
    return d


def check_out_file(out: str | Path | None) -> None:
    """Refuse an output file name that is an existing folder, before any data is read.

    Raises
    ------
    LigfitError
        When ``out`` is an existing folder.
    """
    if out and Path(out).is_dir():
        raise LigfitError(f"--out {out}: is a folder; give a file name")


#: the fields of ``ligfit-outputs.json``, declared once: :func:`ligfit.output.write.write_set`
#: writes them (and checks its record against them), :func:`read_manifest` checks them, and
#: ``ligfit docs --schema outputs`` prints a JSON Schema of the file
OUTPUTS_FIELDS: tuple[Field, ...] = (
    Field("ligfit_version", "text", "the ligfit that wrote the set", required=True),
    Field("command", "texts", "the command line of the run"),
    Field("time", "text", "when the set was written (UTC, ISO 8601)"),
    Field("files", "texts", "every file of the set, relative to the folder (this one last); "
          "only these are replaced by the next run", required=True),
    Field("settings", "mapping", "every settings record the run used, by manifest section"),
)


class _NotOurs(Exception):  # noqa: N818 (a signal inside read_manifest, never raised out)
    pass


def _not_ours(where: str, problem: str) -> Exception:
    return _NotOurs(f"{where} {problem}")


def check_outputs_record(m: Any) -> None:
    """Raise :class:`ValueError` naming the field if ``m`` is not a ``ligfit-outputs.json``
    record as declared (:data:`OUTPUTS_FIELDS`)."""
    if not isinstance(m, dict):
        raise ValueError(f"{MANIFEST} must be a JSON object")
    try:
        check_fields(m, OUTPUTS_FIELDS, "", _not_ours)
    except _NotOurs as exc:
        raise ValueError(f"{MANIFEST}: {exc}") from None


def outputs_schema() -> dict[str, Any]:
    """A JSON Schema (draft 2020-12) of ``ligfit-outputs.json``, from :data:`OUTPUTS_FIELDS`."""
    return {"$schema": "https://json-schema.org/draft/2020-12/schema",
            "$id": "https://ligfit.invalid/schema/ligfit-outputs.json",
            "title": f"ligfit {MANIFEST}",
            **object_schema(OUTPUTS_FIELDS, "the list of an output set ligfit wrote")}


def read_manifest(out_dir: str | Path) -> dict[str, Any]:
    """The ``ligfit-outputs.json`` of a folder, or ``{}`` when there is none (or it is not
    one ligfit wrote: its fields not as :data:`OUTPUTS_FIELDS` declares them)."""
    p = Path(out_dir) / MANIFEST
    try:
        if not p.is_file() or p.stat().st_size > 10_000_000:
            return {}
        m = json.loads(p.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return {}
    if not (isinstance(m, dict) and "ligfit_version" in m and isinstance(m.get("files"), list)):
        return {}
    try:  # the declared fields; an older list with a stray entry keeps its good names
        check_outputs_record({**m, "files": [f for f in m["files"] if isinstance(f, str)]})
    except ValueError:
        return {}
    return {**m, "files": [f for f in m["files"] if isinstance(f, str) and safe_name(f)]}


def safe_name(name: str) -> bool:
    """True for a name ligfit may write, replace or remove in an output folder: a file at its
    top or under one of :data:`SUBFOLDERS`, ``/``-separated, relative, without ``..``."""
    parts = name.split("/")
    return bool(name) and (len(parts) == 1 or parts[0] in SUBFOLDERS) and all(
        p and p not in (".", "..") and "\\" not in p and "\0" not in p for p in parts)


def _homes() -> set[Path]:
    """The user's home folders: ``$HOME`` and the password database's."""
    out = set()
    for h in (os.path.expanduser("~"), _pw_home()):
        if h and h != "~":
            try:
                out.add(Path(h).resolve())
            except OSError:
                pass
    return out


def _pw_home() -> str:
    try:
        import pwd

        return pwd.getpwuid(os.getuid()).pw_dir
    except (ImportError, AttributeError, KeyError, OSError):  # not POSIX, or no entry
        return ""


def _unescape_mount(path: str) -> str:
    return re.sub(r"\\([0-7]{3})", lambda m: chr(int(m.group(1), 8)), path)


def mounts_inside(folder: Path) -> list[Path]:
    """Mount points strictly inside ``folder`` (a resolved path).

    Read from ``/proc/self/mountinfo`` where there is one, else by walking the folder and
    comparing devices (symbolic links not followed).
    """
    try:
        text = Path("/proc/self/mountinfo").read_text(encoding="utf-8", errors="replace")
    except OSError:
        text = None
    if text is not None:
        found = []
        for line in text.splitlines():
            fields = line.split(" ")
            if len(fields) > 4:
                mp = Path(_unescape_mount(fields[4]))
                if mp != folder and folder in mp.parents:
                    found.append(mp)
        return sorted(set(found))
    dev = folder.stat().st_dev
    found = []
    for root, dirs, _names in os.walk(folder):
        for d in list(dirs):
            p = Path(root) / d
            try:
                if p.lstat().st_dev != dev:
                    found.append(p)
                    dirs.remove(d)
            except OSError:
                dirs.remove(d)
    return found


def _write_protected(p: Path) -> bool:
    """True when ``p`` cannot be written by this user, or carries no write bit at all
    (write-protected on purpose: root could write it, ligfit does not)."""
    try:
        mode = p.lstat().st_mode
    except OSError:
        return False
    if stat.S_ISLNK(mode):
        return False  # a link is replaced, not written through
    want = os.W_OK | (os.X_OK if stat.S_ISDIR(mode) else 0)
    return not (mode & 0o222) or not os.access(p, want)


def _listed(names: list[str]) -> str:
    more = f" and {len(names) - _LISTED} more" if len(names) > _LISTED else ""
    return ", ".join(names[:_LISTED]) + more


def _input_folders(inputs: Iterable[str | Path]) -> dict[Path, str]:
    out: dict[Path, str] = {}
    for src in inputs:
        if not src:
            continue
        p = Path(src)
        try:
            folder = p.resolve() if p.is_dir() else p.resolve().parent
        except OSError:
            continue
        out.setdefault(folder, str(src))
    return out


def refuse_input_folder(out_dir: str | Path, inputs: Iterable[str | Path]) -> None:
    """Refuse an output folder that is the folder of one of the run's inputs (the sheet, the
    manifest, a curve, the table, FIT.json).

    Raises
    ------
    LigfitError
        Naming the input.
    """
    target = Path(out_dir).resolve()
    folders = _input_folders(inputs)
    if target in folders:
        raise LigfitError(f"--out {out_dir}: is the folder of the input {folders[target]}; the "
                          "outputs would mix with (and could replace) the study's own files: "
                          "give a folder of its own (e.g. --out results)")


def _refuse_root_or_home(target: Path, where: str) -> None:
    """Refuse ``/`` (a drive's root), a home folder and a folder holding one."""
    if target == Path(target.anchor):
        raise LigfitError(f"{where}: is the root folder {target}; give a folder of its own "
                          "for the outputs (e.g. --out results)")
    for home in _homes():
        if target == home or target in home.parents:
            what = "your home folder" if target == home else "a folder holding your home"
            raise LigfitError(f"{where}: is {what} ({target}); give a folder of its own "
                              "for the outputs (e.g. --out results)")


def _refuse_unwritable_parent(target: Path, where: str) -> None:
    """Refuse a folder still to be created whose nearest existing parent is
    write-protected."""
    parent = next((p for p in target.parents if p.exists()), Path(target.anchor))
    if _write_protected(parent):
        raise LigfitError(f"{where}: {parent} is write-protected; give a folder you can "
                          "write to")


def _refuse_folder(target: Path, where: str) -> None:
    """Refuse an existing folder that is write-protected or holds a mount point."""
    if _write_protected(target):
        raise LigfitError(f"{where}: the folder is write-protected (mode "
                          f"{stat.S_IMODE(target.stat().st_mode):03o}); make it writable "
                          "(chmod u+w) or give another folder")
    mounts = mounts_inside(target)
    if mounts:
        raise LigfitError(f"{where}: holds the mount point(s) {_listed([str(m) for m in mounts])}; "
                          "ligfit does not write a set into a folder that holds another "
                          "file system: give a folder of its own")


def _refuse_foreign(present: list[str], listed: set[str], where: str, force: bool) -> None:
    """Refuse files with ligfit's output names (``present``) that the folder's
    ``ligfit-outputs.json`` does not list (``listed``): the user's, unless ``force``."""
    foreign = [n for n in present if n not in listed]
    if foreign and not force:
        it = "it" if len(foreign) == 1 else "them"
        raise LigfitError(f"{where}: holds {_listed(foreign)}, with the names of ligfit's "
                          f"outputs but not written by ligfit ({MANIFEST} does not list {it}); "
                          f"move {it} away, give another --out, or add --force to replace "
                          f"{it}")


def _refuse_in_the_way(target: Path, where: str, present: list[str], subs: list[str]) -> None:
    """Refuse what stands where the set goes: a file or symbolic link where a subfolder of
    outputs goes (``subs``), a folder where an output file goes, and write-protected
    outputs or subfolders."""
    for sub in subs:
        p = target / sub
        if p.is_symlink() or (p.exists() and not p.is_dir()):
            what = "a symbolic link" if p.is_symlink() else "a file"
            raise LigfitError(f"{where}: {sub} is {what}, where ligfit writes a folder of "
                              "its outputs; move it away or give another --out")
    folders = [n for n in present if (target / n).is_dir() and not (target / n).is_symlink()]
    if folders:
        what = "is a folder" if len(folders) == 1 else "are folders"
        raise LigfitError(f"{where}: {_listed(folders)} {what}, where ligfit writes a file; "
                          "move it away or give another --out")
    locked = [n for n in present if _write_protected(target / n)]
    locked += [s + "/" for s in subs if (target / s).is_dir() and _write_protected(target / s)]
    if locked:
        raise LigfitError(f"{where}: {_listed(locked)} {'is' if len(locked) == 1 else 'are'} "
                          "write-protected; make them writable (chmod u+w) or give another "
                          "folder")


def check_out_set(out_dir: str | Path, *, inputs: Iterable[str | Path] = (),
                  names: Iterable[str] = (), force: bool = False) -> Path:
    """Refuse, before any work, an ``--out`` folder that is not ligfit's to write a set into.

    Parameters
    ----------
    out_dir : str or Path
        The output folder (created if missing).
    inputs : iterable of path
        The run's input files (sheet, manifest, curves, table, FIT.json): ``--out`` must not
        be the folder of one of them.
    names : iterable of str
        Relative names of the files the run may write; an existing one that the folder's
        ``ligfit-outputs.json`` does not list is the user's, and refused unless ``force``.
    force : bool
        Replace such files (``--force``).

    Returns
    -------
    Path
        The resolved folder (a symbolic link to a folder is written through).

    Raises
    ------
    LigfitError
        Naming the reason and the fix, for ``/``, a home folder or a folder holding one, the
        folder of an input, a folder holding a mount point, a write-protected folder or
        file, and files with ligfit's names not listed by its manifest.
    """
    d = check_out_dir(out_dir)
    target = d.resolve()
    where = f"--out {d}"
    _refuse_root_or_home(target, where)
    refuse_input_folder(d, inputs)
    if not target.exists():
        _refuse_unwritable_parent(target, where)
        return target
    _refuse_folder(target, where)
    listed = set(read_manifest(target).get("files", []))
    names = sorted(set(names))
    present = [n for n in names if safe_name(n) and ((target / n).exists()
                                                     or (target / n).is_symlink())]
    _refuse_foreign(present, listed, where, force)
    subs = sorted({"/".join(n.split("/")[:k]) for n in names
                   for k in range(1, n.count("/") + 1)})
    _refuse_in_the_way(target, where, present, subs)
    return target
