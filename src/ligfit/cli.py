"""Command line: parses arguments, calls the Python API, maps errors to exit codes."""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path
from typing import Any

from . import __version__
from .errors import LigfitError

EXIT_BAD_INPUT = 2


def _log(start: float) -> Any:
    def say(msg: str) -> None:
        print(f"[{time.perf_counter() - start:5.1f} s] {msg}", file=sys.stderr, flush=True)
    return say


def _load(a: argparse.Namespace, path: Any) -> Any:
    """The study with the run's ``--overrides`` and ``--exclude`` applied (in that order)."""
    from .io import load_study
    from .io.study import parse_exclude_option

    st = load_study(path, progress=not getattr(a, "quiet", False))
    if getattr(a, "overrides", None):
        st = st.with_overrides(a.overrides)
    if getattr(a, "exclude", None):
        st = st.with_exclusions(parse_exclude_option(a.exclude))
    return st


def _print_checks(study: Any, analyses: Any) -> None:
    """After a run: the study's notes, then one line per specimen that has warnings."""
    from .pipeline import specimen_warnings
    from .stats import group_sanity

    for note in list(study.notes) + group_sanity(
            [s.group for s in study.included().specimens], study.group_column):
        print(f"check: {note}", file=sys.stderr)
    for sid, ws in specimen_warnings(study, analyses).items():
        print(f"check: {sid}: {'; '.join(ws)}", file=sys.stderr)


def cmd_analyze(a: argparse.Namespace, study: Any = None) -> int:
    from .output.write import analysis_files, write_set
    from .pipeline import run

    t0 = time.perf_counter()
    say = _log(t0)
    if study is not None:
        say("running the full pipeline on the bundled SYNTHETIC demo study "
            "(curves generated to match Marieswaran et al. 2021; not measured data)")
    st = _load(a, study or a.study)
    rates = tuple(a.predict_rates) if a.predict_rates else None
    out = run(st, mwu=a.mwu, correction=a.correction, model=a.model, max_strain=a.max_strain,
              prediction_rates=rates, progress=not a.quiet, log=None if a.quiet else say)
    files = write_set(analysis_files(out), a.out)
    if not a.quiet:
        _print_table2(out)
        if out.study.synthetic:
            print("NOTE: SYNTHETIC demo data — not measurements.", file=sys.stderr)
    _print_checks(out.study, out.analyses)
    print(f"wrote {len(files)} files to {Path(a.out).resolve()} (open report.html)",
          file=sys.stderr)
    return 0


def _print_table2(out: Any) -> None:
    from .output.tables import format_table2
    from .stats import group_unit

    unit = group_unit(out.study.group_column)
    print(format_table2(out.summary, out.kruskal, f" {unit}" if unit else ""))


def cmd_demo(a: argparse.Namespace) -> int:
    from .datasets.demo import demo_study_path

    return cmd_analyze(a, study=demo_study_path())


def cmd_properties(a: argparse.Namespace) -> int:
    from .io import write_csv_atomic
    from .properties import analyze_study, properties_table

    st = _load(a, a.study)
    analyses = analyze_study(st, progress=not a.quiet)
    df = properties_table(st, analyses=analyses)
    _print_checks(st, analyses)
    if a.out:
        write_csv_atomic(a.out, df)
        print(f"wrote {len(df)} specimens to {a.out}", file=sys.stderr)
    else:
        sys.stdout.write(df.to_csv(index=False))
    return 0


def cmd_review(a: argparse.Namespace) -> int:
    from .io.write import atomic_write_text
    from .output.review import render_review
    from .properties import analyze_study

    st = _load(a, a.study)
    analyses = analyze_study(st, progress=not a.quiet)
    page = render_review(st, analyses)
    path = atomic_write_text(Path(a.out) / "review.html", page)
    _print_checks(st, analyses)
    print(f"wrote {path} ({len(page.encode('utf-8')) / 1e6:.2f} MB, {len(st)} specimens): open "
          "it in a browser, edit, press 'Download overrides', then run ligfit analyze "
          f"{a.study} --overrides overrides.csv", file=sys.stderr)
    return 0


def cmd_stats(a: argparse.Namespace) -> int:
    from .output.tables import format_table2
    from .output.write import stats_files, write_set
    from .pipeline import read_table, run_stats, stats_table
    from .stats import group_unit

    df = read_table(a.table)
    for note in stats_table(df, a.group_by)[1]:
        print(f"check: {note}", file=sys.stderr)
    labels = dict(_label(x) for x in a.label or [])
    res = run_stats(df, a.group_by, mwu=a.mwu, correction=a.correction, labels=labels)
    files = stats_files(res, figures=not a.no_figures)
    out = Path(a.out)
    write_set(files, out)
    unit = group_unit(a.group_by)
    print(format_table2(res.summary, res.kruskal, f" {unit}" if unit and not labels else ""))
    print(f"Mann-Whitney: {a.mwu}; correction {a.correction}. Wrote {len(files)} files to "
          f"{out.resolve()}", file=sys.stderr)
    return 0


def cmd_fit(a: argparse.Namespace) -> int:
    from .fitting import fit

    full = _load(a, a.study)
    st = full.included()
    if not len(st):
        raise LigfitError(f"{a.study}: every specimen is excluded; keep at least one")
    if len(st) < len(full):
        print(f"left out {len(full) - len(st)} excluded specimen(s): "
              + ", ".join(s.id for s in full.excluded_specimens), file=sys.stderr)
    fixed = dict(_kv(x) for x in a.fix or [])
    bounds = dict(_bound(x) for x in a.bound or [])
    weights: Any = dict(_kv(x) for x in a.weight) if a.weight else "curve"
    res = fit(st, a.model, max_strain=a.max_strain, mode=a.mode, rate=a.rate, fixed=fixed,
              bounds=bounds, weights=weights, n_starts=a.starts, bootstrap=a.bootstrap,
              seed=a.seed)
    res.to_json(a.out)
    print(res.report())
    print(f"wrote {a.out}", file=sys.stderr)
    return 0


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


def _kv(text: str) -> tuple[str, float]:
    k, sep, v = text.partition("=")
    try:
        if not sep:
            raise ValueError
        return k.strip(), float(v)
    except ValueError:
        raise LigfitError(f"--fix and --weight take NAME=VALUE (e.g. alpha=1.14); found "
                          f"'{text}'") from None


def cmd_predict(a: argparse.Namespace) -> int:
    import numpy as np
    import pandas as pd

    from .fitting import FitResult
    from .io import write_csv_atomic
    from .simulate import Measured

    res = FitResult.from_json(a.fit)
    proto = None
    if a.history:
        from .io import read_curve

        raw = read_curve(a.history)
        if "time" not in raw.channels or "elongation" not in raw.channels:
            raise LigfitError(f"{a.history}: a history needs time and elongation columns; add "
                              "them (time_s, elongation_mm)")
        proto = Measured(raw.channels["time"], raw.channels["elongation"])
    sim = res.predict(a.strain_rate, a.max_strain, area_mm2=a.area_mm2, length_mm=a.length_mm,
                      protocol=proto, n=a.points)
    df = pd.DataFrame({"strain_rate_per_s": a.strain_rate if a.strain_rate else np.nan,
                       "time_s": sim.time_s, "elongation_mm": sim.elongation_mm,
                       "force_N": sim.force_N, "log_strain_rate_per_s": sim.log_strain_rate_per_s})
    if a.out:
        write_csv_atomic(a.out, df)
        print(f"wrote {len(df)} points ({sim.protocol}, {res.model.name}) to {a.out}",
              file=sys.stderr)
    else:
        sys.stdout.write(df.to_csv(index=False))
    return 0


def cmd_export(a: argparse.Namespace) -> int:
    from .export.opensim import export_opensim
    from .fitting import FitResult

    res = FitResult.from_json(a.fit)
    info = export_opensim(res, a.out, strain_rate_per_s=a.strain_rate, area_mm2=a.area_mm2,
                          length_mm=a.length_mm, max_strain=a.max_strain,
                          forces_only=a.forces_only, blankevoort=not a.no_blankevoort)
    print(f"wrote {a.out}: Ligament ({info['ligament_points']} spline points, pcsa_force "
          f"{info['pcsa_force_N']:.1f} N)" + (
              f" and Blankevoort1991Ligament (fit RMSE {info['blankevoort_rmse_N']:.2f} N, "
              f"{info['blankevoort_nrmse']:.1%} of peak)" if 'blankevoort_rmse_N' in info
              else ""), file=sys.stderr)
    return 0


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="ligfit", description=(
        "Tensile properties, SPSS-identical group statistics and rate-dependent constitutive "
        "fits for bone-ligament-bone tests. Units: N, mm, s, MPa."))
    p.add_argument("--version", action="version", version=f"ligfit {__version__}")
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND")

    def pipeline_opts(q: argparse.ArgumentParser, default_out: str) -> None:
        q.add_argument("--out", default=default_out, help=f"output folder (default {default_out})")
        q.add_argument("--mwu", choices=["exact", "asymptotic"], default="exact")
        q.add_argument("--correction", choices=["none", "bonferroni", "holm"], default="none")
        q.add_argument("--model", default=None, help="model to fit (default devita-slaughter)")
        q.add_argument("--max-strain", type=float, default=None)
        q.add_argument("--predict-rates", type=float, nargs="+", metavar="R",
                       help="rates (1/s) to predict (default 0.1 1)")
        q.add_argument("--quiet", action="store_true")

    def study_opts(q: argparse.ArgumentParser, overrides: bool = True) -> None:
        q.add_argument("--exclude", metavar="ID[,ID]", default=None,
                       help="leave these specimens out of statistics and fits for this run")
        if overrides:
            q.add_argument("--overrides", metavar="CSV", default=None,
                           help="manual linear region, zero, failure point or exclusion per "
                                "specimen (the file ligfit review downloads)")

    d = sub.add_parser("demo", help="full pipeline on the bundled SYNTHETIC demo study")
    study_opts(d)
    pipeline_opts(d, "ligfit-demo")
    d.set_defaults(func=cmd_demo)
    an = sub.add_parser("analyze", help="full pipeline on a study (TOML manifest or CSV sheet)")
    an.add_argument("study")
    pipeline_opts(an, "ligfit-out")
    study_opts(an)
    an.set_defaults(func=cmd_analyze)

    s = sub.add_parser("stats", help="group statistics of any per-specimen table")
    s.add_argument("table")
    s.add_argument("--group-by", required=True)
    s.add_argument("--mwu", choices=["exact", "asymptotic"], default="exact")
    s.add_argument("--correction", choices=["none", "bonferroni", "holm"], default="none")
    s.add_argument("--out", default="ligfit-stats")
    s.add_argument("--no-figures", action="store_true")
    s.add_argument("--label", action="append", metavar="GROUP=LABEL",
                   help="rename a group in the outputs, e.g. --label 0.003=A (repeatable)")
    s.set_defaults(func=cmd_stats)

    pr = sub.add_parser("properties", help="per-specimen properties only")
    pr.add_argument("study")
    pr.add_argument("--out", default=None, help="CSV file (default: standard output)")
    pr.add_argument("--quiet", action="store_true")
    study_opts(pr)
    pr.set_defaults(func=cmd_properties)

    rv = sub.add_parser("review", help="review.html: drag regions and points, exclude "
                        "specimens, download overrides.csv")
    rv.add_argument("study")
    rv.add_argument("--out", default="ligfit-review", help="output folder (default "
                    "ligfit-review)")
    rv.add_argument("--quiet", action="store_true")
    study_opts(rv)
    rv.set_defaults(func=cmd_review)

    f = sub.add_parser("fit", help="global multi-rate fit of a model")
    f.add_argument("study")
    f.add_argument("--model", default="devita-slaughter")
    f.add_argument("--max-strain", type=float, default=0.3)
    f.add_argument("--mode", choices=["specimen", "paper"], default="specimen")
    f.add_argument("--rate", choices=["auto", "measured", "crosshead"], default="auto")
    f.add_argument("--fix", action="append", metavar="NAME=VALUE", help="fix a parameter")
    f.add_argument("--bound", action="append", metavar="NAME=LOW:HIGH",
                   help="bounds of a parameter")
    f.add_argument("--weight", action="append", metavar="KEY=W",
                   help="relative weight of a specimen, group or rate (default: curves equal)")
    f.add_argument("--starts", type=int, default=3, help="multi-start count (default 3)")
    f.add_argument("--bootstrap", type=int, default=0, help="specimen resamples for intervals")
    f.add_argument("--seed", type=int, default=0)
    f.add_argument("--out", default="fit.json")
    f.add_argument("--quiet", action="store_true")
    study_opts(f)
    f.set_defaults(func=cmd_fit)

    pd_ = sub.add_parser("predict", help="force-elongation at a rate or loading history")
    pd_.add_argument("fit")
    pd_.add_argument("--strain-rate", type=float, default=None, help="nominal rate (1/s)")
    pd_.add_argument("--max-strain", type=float, default=0.3)
    pd_.add_argument("--area-mm2", type=float, default=None)
    pd_.add_argument("--length-mm", type=float, default=None)
    pd_.add_argument("--history", default=None, help="CSV with time and elongation columns")
    pd_.add_argument("--points", type=int, default=301)
    pd_.add_argument("--out", default=None)
    pd_.set_defaults(func=cmd_predict)

    ex = sub.add_parser("export", help="export a fitted ligament")
    exs = ex.add_subparsers(dest="target", required=True, metavar="TARGET")
    eo = exs.add_parser("opensim", help="OpenSim .osim bone-ligament-bone model")
    eo.add_argument("fit")
    eo.add_argument("--strain-rate", type=float, required=True)
    eo.add_argument("--area-mm2", type=float, required=True)
    eo.add_argument("--length-mm", type=float, required=True)
    eo.add_argument("--max-strain", type=float, default=0.3)
    eo.add_argument("--forces-only", action="store_true",
                    help="write only the force objects, to paste into an existing model")
    eo.add_argument("--no-blankevoort", action="store_true")
    eo.add_argument("--out", required=True)
    eo.set_defaults(func=cmd_export)
    return p


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    a = parser.parse_args(argv)
    if getattr(a, "predict_rates", None) is not None and any(r <= 0 for r in a.predict_rates):
        print("ligfit: error: --predict-rates must be positive; give rates in 1/s",
              file=sys.stderr)
        return EXIT_BAD_INPUT
    try:
        return int(a.func(a))
    except LigfitError as exc:
        print(f"ligfit: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except (OSError, UnicodeError) as exc:
        print(f"ligfit: error: {exc}; check the path and permissions", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:  # pragma: no cover
        return 130
    except Exception as exc:  # a bug, not bad input: say so in one line
        if os.environ.get("LIGFIT_DEBUG"):
            raise
        print(f"ligfit: internal error ({exc.__class__.__name__}: {exc}); this is a bug in "
              "ligfit, please report it; rerun with LIGFIT_DEBUG=1 for the traceback",
              file=sys.stderr)
        return 1


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
