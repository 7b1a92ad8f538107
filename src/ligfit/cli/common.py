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

from ..core.errors import LigfitError
from ..core.findings import display_path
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
    first = next((x for x in _inputs(a) if x), None)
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


def _inputs(a: argparse.Namespace) -> list[Any]:
    return [getattr(a, k, None) for k in ("study", "table", "export", "fit", "history",
                                          "overrides")]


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
    from ..core.findings import counts_text, grouped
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
    """Refuse an ``--out`` that is one of the run's input files (it would be overwritten),
    whose settings file beside it (predict's ``CURVE.csv.json``) is one, or, for an output
    folder, the folder of one."""
    out = getattr(a, "out", None)
    if not out:
        return
    inputs = [*_inputs(a), *extra]
    sidecar = f"{out}.json" if getattr(a, "command", "") == "predict" else None
    for src in inputs:
        if src and _same_file(Path(out), Path(src)):
            raise LigfitError(f"--out {out}: is the input file {src}; writing there would "
                              "destroy it: give another output name")
        if src and sidecar and _same_file(Path(sidecar), Path(src)):
            raise LigfitError(f"--out {out}: its settings file {sidecar} would replace the "
                              f"input file {src}: give another output name (e.g. --out "
                              f"{out}.csv)")
    if getattr(a, "command", "") in ("analyze", "demo", "stats", "validate"):
        _folder.refuse_input_folder(out, inputs)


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
