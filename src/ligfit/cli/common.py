"""What every command shares: loading a study with the run's overrides and exclusions,
printing its checks, option texts of the form NAME=VALUE, exit codes."""

from __future__ import annotations

import argparse
import math
import os
import sys
import time
from pathlib import Path
from typing import Any

from ..core.errors import InputFileError, LigfitError
from ..core.findings import counts_text, display_path, grouped
from ..core.settings import SECTIONS, field_range
from ..core.toml import parse_manifest_text
from ..output import folder as _folder

#: True in the ``ligfit`` command's own process (set by :func:`ligfit.cli.entry`), which
#: ends when the command does: only there may a run freeze the garbage collector's view
#: of its imports.
one_command_process = False


EXIT_BAD_INPUT = 2


EXIT_INTERRUPTED = 130


STUDY_HELP = ("the study: a specimen sheet (CSV or XLSX, one row per specimen, curve paths "
              "relative to the sheet) or a TOML manifest pointing to one (see "
              "`ligfit docs file-formats`)")


def _log(start: float) -> Any:
    def say(msg: str) -> None:
        print(f"[{time.perf_counter() - start:5.1f} s] {msg}", file=sys.stderr, flush=True)
    return say


def _command(a: argparse.Namespace) -> list[str]:
    """The command line as an output records it: each absolute path shown relative to the
    folder of the run's first input (its file name where outside it): an output set is
    shared, the folders of the user's machine are not."""
    named = [getattr(a, k, None) for k in (*_STUDY_ARGS, *_FILE_ARGS)]
    first = next((str(v) for v in named if v), None)
    base = Path(first).resolve().parent if first else None
    return ["ligfit", *(display_path(t, base) if os.path.isabs(t) else t
                        for t in getattr(a, "argv", []))]


def _load(a: argparse.Namespace, path: Any) -> Any:
    """The study with the run's ``--overrides`` and ``--exclude`` applied (in that order)."""
    from ..io import load_study
    from ..io.sheet import parse_exclude_option

    # analyze reads every specimen before reporting a problem (--keep-going: the rest go on)
    st = load_study(path, progress=not getattr(a, "quiet", False),
                    keep_going=hasattr(a, "keep_going"))
    _refuse_out_on_input(a, [sp.curve.source for sp in st.specimens if sp.curve.source])
    if getattr(a, "overrides", None):
        st = st.with_overrides(a.overrides)
    if getattr(a, "exclude", None):
        st = st.with_exclusions(parse_exclude_option(a.exclude))
    return st


def compute_settings(a: argparse.Namespace) -> Any:
    """The run's :class:`~ligfit.core.settings.ComputeSettings`: built-in default < the
    manifest's ``[run]`` (read here, before the study: the workers start first) <
    ``--jobs`` / ``--scheduler``.

    Raises
    ------
    SettingsError
        A ``[run]`` value of the wrong type or out of range (the loader would say the same,
        later).
    """
    from ..core.settings import ComputeSettings, layered

    manifest: dict[str, Any] = {}
    where = ""
    study = getattr(a, "study", None)
    if study and str(study).lower().endswith(".toml") and Path(study).is_file():
        try:  # through the nesting guard: a hostile depth is no RecursionError here
            data = parse_manifest_text(Path(study).read_text(encoding="utf-8"), study)
        except (OSError, UnicodeError, InputFileError):
            data = {}  # the loader says why, with the file's name
        raw = data.get("run")
        if isinstance(raw, dict):
            manifest = {k: v for k, v in raw.items() if k in ComputeSettings.keys()}
            where = f"{study} [run]"
    given = {"jobs": getattr(a, "jobs", None), "scheduler": getattr(a, "scheduler", None)}
    return layered(ComputeSettings(), manifest, given, manifest_where=where)


def run_pool(a: argparse.Namespace, lazy: bool = False) -> Any:
    """The worker pool of a command (:func:`ligfit.core.parallel.pool`) for a ``with``
    block, from :func:`compute_settings`; progress bars unless ``--quiet``; ``lazy``: the
    workers start at the first task given to them."""
    from ..core.parallel import pool

    cs = compute_settings(a)
    return pool(jobs=cs.jobs, scheduler=cs.scheduler, progress=not getattr(a, "quiet", False),
                lazy=lazy)


def _analyse(a: argparse.Namespace, st: Any) -> tuple[list[Any], Any]:
    """Every specimen's curve analysis and the study: with ``--keep-going`` a specimen that
    cannot be read or analysed is excluded with its problem as the reason; without it every
    problem is listed together (exit 2) (:func:`ligfit.pipeline.analyze_keeping_going`)."""
    from ..pipeline import analyze_keeping_going

    return analyze_keeping_going(st, progress=not getattr(a, "quiet", False),
                                 keep_going=bool(getattr(a, "keep_going", False)))


def _print_kept_going(st: Any, total: int | None = None) -> None:
    """``--keep-going``: one line naming the specimens excluded because they could not be
    read or analysed (printed even when quiet); ``total``: the study's specimens when ``st``
    holds only some of them."""
    if not st.failures:
        return
    n_ok = (len(st) if total is None else total) - len(st.failures)
    print(f"ligfit: kept going: {n_ok} specimens analysed, {len(st.failures)} excluded "
          "because they could not be read or analysed: "
          + "; ".join(f"{sid} ({msg.splitlines()[0][:120]})" for sid, msg in st.failures),
          file=sys.stderr)


#: the arguments that name a study (sheet or manifest): every file it reads is an input
_STUDY_ARGS = ("study", "manifest")
#: the arguments that name one input file, and what it is
_FILE_ARGS = {"table": "the table", "export": "the export", "fit": "the fit file",
              "history": "the history file", "overrides": "the overrides file"}
#: the commands whose ``--out`` is a folder
FOLDER_COMMANDS = ("analyze", "demo", "review", "stats", "validate")


def _inputs(a: argparse.Namespace) -> list[tuple[str, str]]:
    """(path, what it is) of every file the command reads, known before any is read: the
    file arguments, and for a study every file it names (:func:`ligfit.io.inputs.
    study_inputs`: manifest, sheet, curves, overrides, literature, validation study)."""
    out: list[tuple[str, str]] = []
    for k, what in _FILE_ARGS.items():
        v = getattr(a, k, None)
        if v:
            out.append((str(v), what))
    for k in _STUDY_ARGS:
        v = getattr(a, k, None)
        if v and Path(v).exists():
            from ..io.inputs import study_inputs

            out += [(str(f), what) for f, what in study_inputs(v)]
        elif v:
            out.append((str(v), "the study"))
    return out


def precheck_manifest_numbers(a: argparse.Namespace) -> None:
    """Check the numeric settings of the run's manifest (type and range) first, before any
    numerical library loads: ``smoothing_points = 1000000000`` is refused at once, with the
    message the loader gives (the loader checks everything else, as before).

    A manifest that cannot be read or parsed is left to the loader, which says why; one
    nested too deep is refused here as the loader would (:mod:`ligfit.core.toml`).
    """
    for k in _STUDY_ARGS:
        v = getattr(a, k, None)
        if not v or not str(v).lower().endswith(".toml"):
            continue
        p = Path(v)
        try:
            if not p.is_file() or p.stat().st_size > 10_000_000:
                continue
            text = p.read_text(encoding="utf-8")
        except (OSError, UnicodeError):
            continue
        try:  # nesting refused before the parser recurses on it (as the loader does)
            data = parse_manifest_text(text, p)
        except InputFileError as exc:
            if "not valid TOML" in str(exc):
                continue  # the loader says why, with the rest of its checks
            raise
        for section, record in SECTIONS.items():
            raw = data.get(section)
            if isinstance(raw, dict):
                numeric = {key: x for key, x in raw.items()
                           if key in record.keys() and field_range(record, key) is not None}
                record.from_mapping(numeric, f"{p} [{section}]")


def _input_paths(a: argparse.Namespace) -> list[str]:
    """The paths of :func:`_inputs`."""
    return [src for src, _ in _inputs(a)]


def _mapping_arg(text: str, option: str) -> dict[str, str]:
    """``force=Kraft,elongation=Weg`` -> {"force": "Kraft", "elongation": "Weg"}."""
    out = {}
    for part in text.split(","):
        k, eq, v = part.partition("=")
        if not eq or not k.strip() or not v.strip():
            raise LigfitError(f"{option} '{text}': write channel=value pairs, e.g. "
                              f"{option} force=Load,elongation=Extension")
        out[k.strip()] = v.strip()
    return out


def _print_checks(study: Any, analyses: Any, findings: Any = None,
                  verbose: bool = False) -> None:
    """After a run: its findings grouped by kind, one line per kind with its specimens,
    problems first (:func:`ligfit.core.findings.grouped`); with ``verbose`` every finding
    under its kind.  ``findings``: the run's (default: those of the study and analyses)."""
    from ..pipeline import run_findings

    found = run_findings(study, analyses) if findings is None else findings
    order = [sp.id for sp in study.specimens]
    # an excluded specimen is named once: by the kept-going line, when it is printed
    failed = {sid for sid, _ in study.failures}
    groups = [g for g in grouped(found, order)
              if not (g.kind.startswith("could-not") and set(g.specimens) <= failed)]
    if not groups:
        return
    print(f"checks: {counts_text(groups)}"
          + ("" if verbose else " (every finding: findings.csv or --verbose)"),
          file=sys.stderr)
    for g in groups:
        print(f"check: {g.severity}: {g.text}", file=sys.stderr)
        if verbose:
            for f in g.findings:
                print(f"check:     {f.line()}", file=sys.stderr)


def _unit(group_by: str) -> str:
    from ..stats.groups import group_unit

    u = group_unit(group_by)
    return f" {u}" if u else ""


def _print_specimen_warnings(df: Any) -> None:
    """Plausibility, protocol and geometry warnings: one line per specimen on stderr."""
    from ..properties.table import specimen_warnings

    for line in specimen_warnings(df):
        print(f"ligfit: warning: {line}", file=sys.stderr)


def _sign_arg(text: str | None) -> Any:
    """``auto``/``flip``/``none`` or ``force=flip,elongation=none``."""
    if text is None:
        return "none"
    if "=" not in text:
        return text
    out = {}
    for part in text.split(","):
        k, _, v = part.partition("=")
        out[k.strip()] = v.strip()
    return out


def _same_file(a: Path, b: Path) -> bool:
    try:
        return a.exists() and b.exists() and os.path.samefile(a, b)
    except OSError:
        return False


def _refuse_out_on_input(a: argparse.Namespace, extra: Any = ()) -> None:
    """Refuse, before any work, an ``--out`` that would replace a file the command reads.

    The inputs are every file of :func:`_inputs` (the sheet the manifest names, every curve,
    the manifest, an overrides file, a FIT.json, a history file, ...) and ``extra`` (the
    curves a loaded study read).  Refused: ``--out`` that is one of them, whose settings file
    beside it (predict's ``CURVE.csv.json``) is one, that is a folder holding one (a file
    cannot replace it), or, for an output folder, the folder of one or a folder holding one
    where ligfit writes (``figures/``).

    Raises
    ------
    LigfitError
        Naming the input and what it is.
    """
    out = getattr(a, "out", None)
    if not out:
        return
    inputs = [*_inputs(a), *((str(e), "a curve") for e in extra if e)]
    sidecar = f"{out}.json" if getattr(a, "command", "") == "predict" else None
    folder_out = getattr(a, "command", "") in FOLDER_COMMANDS
    target = _resolved(Path(out))
    for src, what in inputs:
        if _same_file(Path(out), Path(src)):
            raise LigfitError(f"--out {out}: is the input file {src} ({what}); writing there "
                              "would destroy it: give another output name")
        if sidecar and _same_file(Path(sidecar), Path(src)):
            raise LigfitError(f"--out {out}: its settings file {sidecar} would replace the "
                              f"input file {src} ({what}): give another output name (e.g. "
                              f"--out {out}.csv)")
        held = _resolved(Path(src))
        if target is not None and held is not None and target in held.parents and (
                not folder_out or held.relative_to(target).parts[0] in _folder.SUBFOLDERS):
            why = "the outputs could replace it" if folder_out else "a file cannot replace it"
            raise LigfitError(f"--out {out}: is a folder holding the input file {src} "
                              f"({what}); {why}: give another output name")
    if folder_out:
        _folder.refuse_input_folder(out, [src for src, _ in inputs])


def _resolved(p: Path) -> Path | None:
    try:
        return p.resolve()
    except OSError:
        return None


def _label(text: str) -> tuple[str, str]:
    k, sep, v = text.partition("=")
    if not sep or not k.strip() or not v.strip():
        raise LigfitError(f"--label takes GROUP=LABEL (e.g. 0.003=A); found '{text}'")
    return k.strip(), v.strip()


def _bound(text: str) -> tuple[str, tuple[float, float]]:
    k, sep, v = text.partition("=")
    lo, colon, hi = v.partition(":")
    try:
        if not (sep and colon):
            raise ValueError
        b = (float(lo), float(hi))
        if not b[0] < b[1]:
            raise ValueError
        return k.strip(), b
    except ValueError:
        raise LigfitError(f"--bound takes NAME=LOW:HIGH with LOW < HIGH (e.g. alpha=0.1:5); "
                          f"found '{text}'") from None


def _kv(text: str, option: str = "--fix", example: str = "alpha=1.14") -> tuple[str, float]:
    k, sep, v = text.partition("=")
    try:
        if not sep or not k.strip():
            raise ValueError
        f = float(v)
        if not math.isfinite(f):
            raise ValueError
        return k.strip(), f
    except ValueError:
        raise LigfitError(f"{option} takes NAME=VALUE with a finite number (e.g. {example}); "
                          f"found '{text}'") from None


def _geometry_warnings(res: Any, area_mm2: float | None, length_mm: float | None) -> list[str]:
    """:func:`ligfit.predict.prediction.geometry_warnings`, naming the options ``--area-mm2`` and
    ``--length-mm``."""
    from ..predict.prediction import geometry_warnings

    return geometry_warnings(res, area_mm2, length_mm, names=("--area-mm2", "--length-mm"))
