"""Command line: parses arguments, calls the Python API, prints, maps errors to exit codes.

Command modules are imported inside the command functions (lazy: start-up time) so that
``ligfit --version`` and ``--help`` load no numpy, scipy, pandas, matplotlib, Jinja2 or
openpyxl (checked by tests/test_startup.py).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
import warnings
from pathlib import Path
from typing import Any, NoReturn

from ._version import __version__
from .constants import DEFAULT_MAX_STRAIN, MODEL_NAMES, check_max_strain, figure_formats
from .errors import LigfitError
from .neutral import escaped_terminal, terminal_line, write_data
from .output import folder as _folder
from .output.folder import check_out_dir, check_out_file, check_out_set
from .settings import FitSettings, StatsSettings, ValidationSettings, layered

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
    return ["ligfit", *getattr(a, "argv", [])]


def _load(a: argparse.Namespace, path: Any) -> Any:
    """The study with the run's ``--overrides`` and ``--exclude`` applied (in that order)."""
    from .io import load_study
    from .io.study import parse_exclude_option

    # analyze reads every specimen before reporting a problem (--keep-going: the rest go on)
    st = load_study(path, progress=not getattr(a, "quiet", False),
                    keep_going=hasattr(a, "keep_going"))
    _refuse_out_on_input(a, [sp.curve.source for sp in st.specimens if sp.curve.source])
    if getattr(a, "overrides", None):
        st = st.with_overrides(a.overrides)
    if getattr(a, "exclude", None):
        st = st.with_exclusions(parse_exclude_option(a.exclude))
    return st


def _print_checks(study: Any, analyses: Any) -> None:
    """After a run: the study's notes, then one line per specimen that has warnings."""
    from .pipeline import specimen_warnings, study_checks

    for note in study_checks(study):
        print(f"check: {note}", file=sys.stderr)
    for sid, ws in specimen_warnings(study, analyses).items():
        print(f"check: {sid}: {'; '.join(ws)}", file=sys.stderr)


def _unit(group_by: str) -> str:
    from .stats import group_unit

    u = group_unit(group_by)
    return f" {u}" if u else ""


def _inputs(a: argparse.Namespace) -> list[Any]:
    return [getattr(a, k, None) for k in ("study", "table", "export", "fit", "history",
                                          "overrides")]


def cmd_analyze(a: argparse.Namespace, study: Any = None) -> int:
    # before any data is read or heavy module loaded
    check_out_set(a.out, inputs=_inputs(a), names=_folder.ANALYSIS_NAMES, force=a.force)
    formats = figure_formats(a.figures) if a.figures is not None else None
    from .parallel import helper

    # the helper process starts first: its imports run on the other core beside ours
    with helper() as h:
        return _analyze(a, study() if callable(study) else study, formats, h)


def _analyze(a: argparse.Namespace, study: Any, formats: Any, h: Any) -> int:
    from .output.tables import format_table2
    from .output.write import analysis_files, write_set
    from .parallel import freeze_imported_objects
    from .pipeline import run

    if _ONE_COMMAND_PROCESS:  # the process ends with this command (not main() in Python)
        freeze_imported_objects()  # numpy, pandas, scipy: nothing of theirs becomes garbage
    t0 = time.perf_counter()
    say = _log(t0)
    if study is not None and not a.quiet:
        say("running the full pipeline on the bundled SYNTHETIC demo study "
            "(curves generated to match Marieswaran et al. 2021; not measured data)")
    st = _load(a, study or a.study)
    rates = tuple(a.predict_rates) if a.predict_rates else None
    out = run(st, mwu=a.mwu, correction=a.correction, model=a.model, max_strain=a.max_strain,
              prediction_rates=rates, progress=not a.quiet, log=None if a.quiet else say,
              helper=h, keep_going=a.keep_going, independent=a.independent)
    rendered = analysis_files(out, xlsx=not a.no_xlsx, figure_formats=formats, helper=h)
    if not a.quiet:
        say(f"rendered {sum(k.startswith('figures/') for k in rendered)} figures, the tables "
            "and the report")
    asked = formats or out.study.report_settings.figures  # --figures wins over [report]
    used = {**out.settings, "report": {**out.settings["report"],
                                       "figures": list(dict.fromkeys(("png", *asked)))},
            "statistics": StatsSettings(mwu=a.mwu, correction=a.correction).to_dict()}
    files = write_set(rendered, a.out, _command(a), force=a.force, settings=used)
    if a.quiet:  # the serious warnings, even when quiet (else every warning, below)
        _print_specimen_warnings(out.properties)
    else:
        print(format_table2(out.summary, out.kruskal, _unit(out.study.group_column)))
        if out.friedman is not None:
            from .repeated import format_repeated

            print(format_repeated(out.friedman, out.mixed_model))
        if out.study.synthetic:
            print("NOTE: SYNTHETIC data — not measurements.", file=sys.stderr)
        _print_checks(out.study, out.analyses)
        print(f"wrote {len(files)} files to {Path(a.out).resolve()} (open report.html)",
              file=sys.stderr)
    if out.study.failures:  # --keep-going: a summary naming them, even when quiet
        n_ok = len(out.study) - len(out.study.failures)
        print(f"ligfit: kept going: {n_ok} specimens analysed, {len(out.study.failures)} "
              "excluded because they could not be read or analysed: "
              + "; ".join(f"{sid} ({msg.splitlines()[0][:120]})"
                          for sid, msg in out.study.failures), file=sys.stderr)
    return 0


def cmd_demo(a: argparse.Namespace) -> int:
    def demo_study() -> Path:  # imported after the helper process has started
        from .datasets.demo import demo_study_path

        return demo_study_path()

    return cmd_analyze(a, study=demo_study)


def _print_specimen_warnings(df: Any) -> None:
    """Plausibility, protocol and geometry warnings: one line per specimen on stderr."""
    from .properties import specimen_warnings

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


def cmd_docs(a: argparse.Namespace) -> int:
    """``ligfit docs [NAME]``: list the installed guides, or print one."""
    from .docs import GUIDES, guide_path

    if a.name is None:
        for name, what in GUIDES.items():
            print(f"{name:13s} {what}\n{'':13s} {guide_path(name)}")
        print("ligfit docs NAME prints one (e.g. ligfit docs statistics | less)")
        return 0
    print(guide_path(a.name).read_text(encoding="utf-8"), end="")
    return 0


def cmd_inspect(a: argparse.Namespace) -> int:
    from .io import inspect
    from .io.inspection import import_settings

    imp: dict[str, Any] = import_settings(a.manifest) if a.manifest else {}
    for key, opt in (("format", a.format), ("encoding", a.encoding), ("block", a.block)):
        if opt is not None:
            imp[key] = opt
    for key, opt in (("columns", a.columns), ("units", a.units)):
        if opt:
            imp[key] = {**imp.get(key, {}), **_mapping_arg(opt, f"--{key}")}
    if a.sign is not None or "sign" not in imp:
        imp["sign"] = _sign_arg(a.sign)
    res = inspect(a.export, imp.pop("format", None), **imp)
    print(res.text())
    if a.out:
        res.write_canonical(a.out)
        print(f"wrote {len(res.canonical())} rows (time_s, elongation_mm, force_N) to {a.out}",
              file=sys.stderr)
    return 0


def cmd_properties(a: argparse.Namespace) -> int:
    check_out_file(a.out)  # before any data is read or heavy module loaded
    from .io import write_csv_atomic
    from .io.write import csv_text
    from .properties import analyze_study, properties_table

    st = _load(a, a.study)
    analyses = analyze_study(st, progress=not a.quiet)
    df = properties_table(st, analyses=analyses)
    if a.quiet:  # the serious warnings, even when quiet
        _print_specimen_warnings(df)
    else:  # every warning, one line per specimen
        _print_checks(st, analyses)
    if a.out:
        write_csv_atomic(a.out, df)
        if not a.quiet:
            print(f"wrote {len(df)} specimens to {a.out}", file=sys.stderr)
    else:
        write_data(csv_text(df))
    return 0


def cmd_review(a: argparse.Namespace) -> int:
    check_out_dir(a.out)  # before any data is read or heavy module loaded
    from .io.write import atomic_write_text
    from .output.review import render_review
    from .properties import analyze_study

    st = _load(a, a.study)
    analyses = analyze_study(st, progress=not a.quiet)
    page = render_review(st, analyses)
    # one file, written on its own: other files in the folder (an analysis) are left alone
    path = atomic_write_text(Path(a.out) / "review.html", page)
    if not a.quiet:
        _print_checks(st, analyses)
        print(f"wrote {path} ({len(page.encode('utf-8')) / 1e6:.2f} MB, {len(st)} specimens): "
              "open it in a browser, edit, press 'Download overrides', then run ligfit analyze "
              f"{a.study} --overrides overrides.csv", file=sys.stderr)
    return 0


def cmd_stats(a: argparse.Namespace) -> int:
    if a.no_figures and a.figures is not None:
        raise LigfitError(f"--figures {a.figures} chooses the formats of the figures that "
                          "--no-figures leaves out: give one of the two")
    # before the table is read
    check_out_set(a.out, inputs=_inputs(a), names=_folder.STATS_NAMES, force=a.force)
    formats = figure_formats(a.figures)
    from .output.tables import format_table2
    from .output.write import stats_files, write_set
    from .pipeline import read_table, run_stats, stats_table
    df = read_table(a.table)
    kept, notes = stats_table(df, a.group_by, a.table)
    if not a.quiet:
        for note in notes:
            print(f"check: {note}", file=sys.stderr)
    if "warnings" in kept.columns and "specimen" in kept.columns:
        # a properties table carries each specimen's plausibility warnings (a curve in kN):
        # its values enter these statistics, so say them here too (even when quiet)
        _print_specimen_warnings(kept)
    labels = dict(_label(x) for x in a.label or [])
    res = run_stats(df, a.group_by, mwu=a.mwu, correction=a.correction, labels=labels,
                    source=a.table, independent=a.independent)
    files = write_set(stats_files(res, figures=not a.no_figures, xlsx=not a.no_xlsx,
                                  figure_formats=formats), a.out,
                      _command(a), force=a.force, settings={"statistics": StatsSettings(
                          mwu=a.mwu, correction=a.correction).to_dict(),
                          "group_by": a.group_by, "labels": labels})
    if not a.quiet:
        print(format_table2(res.summary, res.kruskal, "" if labels else _unit(a.group_by)))
        if res.synthetic:
            print("NOTE: SYNTHETIC data — not measurements.", file=sys.stderr)
        print(f"Mann-Whitney: {a.mwu}; correction {a.correction}. Wrote {len(files)} files to "
              f"{Path(a.out).resolve()}", file=sys.stderr)
    return 0


def _fit_options(a: argparse.Namespace) -> dict[str, Any]:
    """The ``ligfit fit`` options as settings keys; ``None``: not given on the command line."""
    fixed = dict(_kv(x) for x in a.fix or [])
    bounds = dict(_bound(x) for x in a.bound or [])
    for k in sorted(set(fixed) & set(bounds)):
        lo, hi = bounds[k]
        if not lo <= fixed[k] <= hi:
            raise LigfitError(f"--fix {k}={fixed[k]:g} lies outside its own --bound {k}={lo:g}:"
                              f"{hi:g}; a fixed parameter is not fitted: drop one of the two")
    weights = dict(_kv(x, "--weight", "S1=2") for x in a.weight) if a.weight else None
    return {"model": a.model, "max_strain": a.max_strain, "mode": a.mode, "rate": a.rate,
            "origin": a.origin, "intervals": a.intervals, "weights": weights,
            "starts": a.starts, "bootstrap": a.bootstrap, "seed": a.seed,
            "population": a.population, "per_specimen": a.per_specimen,
            "length_mm": a.length_mm,
            "parameters": FitSettings.from_maps(fixed=fixed, bounds=bounds) or None}


def cmd_fit(a: argparse.Namespace) -> int:
    check_out_file(a.out)  # before any data is read or heavy module loaded
    options = _fit_options(a)
    layered(FitSettings(), None, options)  # the command line's own values, before any work
    full = _load(a, a.study)
    # built-in default < manifest [fit] < command line
    settings = layered(FitSettings(), full.fit, options, manifest_where=f"{a.study} [fit]")
    if a.length_mm is not None and settings.mode != "paper":
        raise LigfitError(f"--length-mm {a.length_mm:g} sets the reference length of paper mode "
                          "(the rate-average curves); a specimen fit uses each specimen's own "
                          "length_mm from the sheet: add --mode paper or drop --length-mm")
    from .fitting import fit_study
    from .models import get_model

    get_model(settings.model)  # an unknown name: refused before the curves are analysed
    if not a.quiet:
        print(f"fit settings: {settings.summary()}", file=sys.stderr)
        if settings.length_mm is not None and settings.mode != "paper":
            print(f"ligfit: note: [fit] length_mm = {settings.length_mm:g} is the length of "
                  "paper mode (analyze's fit_paper_mode.json); this specimen-mode fit uses "
                  "each specimen's own length_mm", file=sys.stderr)
    st = full.included()  # excluded specimens are not fitted
    if not len(st):
        raise LigfitError(f"{a.study}: every specimen is excluded; keep at least one")
    if len(st) < len(full) and not a.quiet:
        print(f"left out {len(full) - len(st)} excluded specimen(s): "
              + ", ".join(s.id for s in full.excluded_specimens), file=sys.stderr)
    # the properties' plausibility checks (a curve in kN under a force_N header, a rate typo)
    # concern the fit as much as the statistics: say them here too, before the fit
    from .properties import analyze_study, properties_table

    analyses = analyze_study(st, progress=False)
    if a.quiet:
        _print_specimen_warnings(properties_table(st, analyses=analyses))
    else:
        _print_checks(st, analyses)
    res = fit_study(st, settings)  # (no analyses: every sample up to the cut-off, as before)
    res.to_json(a.out)
    if not a.quiet:
        print(res.report())  # with the population or per-specimen table when asked for
    for w in res.warnings:
        print(f"ligfit: warning: {w}", file=sys.stderr)
    if not a.quiet:
        print(f"wrote {a.out}", file=sys.stderr)
    return 0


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


def cmd_predict(a: argparse.Namespace) -> int:
    check_out_file(a.out)  # before any data is read or heavy module loaded

    import numpy as np

    from .fitting import FitResult
    from .io import write_csv_atomic
    from .io.write import atomic_write_text, csv_text
    from .prediction import predict_frame, strain_limits
    from .simulate import Measured

    res = FitResult.from_json(a.fit)
    if a.band is not None and not res.population:
        raise LigfitError(f"{a.fit}: --band needs a population fit (ligfit fit --population); "
                          "this fit has one parameter set and no between-specimen spread")
    proto = None
    if a.history:
        from .io import read_curve

        raw = read_curve(a.history, history=True)  # time and elongation; no force needed
        proto = Measured(raw.channels["time"], raw.channels["elongation"])
    elif a.strain_rate is None:
        raise LigfitError("predict needs --strain-rate R (1/s) or --history FILE")
    area = a.area_mm2 if a.area_mm2 is not None else res.settings["reference_area_mm2"]
    length = a.length_mm if a.length_mm is not None else res.settings["reference_length_mm"]
    defaulted = [n for n, v in (("--area-mm2", a.area_mm2), ("--length-mm", a.length_mm))
                 if v is None]
    if defaulted and not a.quiet:
        print(f"ligfit: note: {' and '.join(defaulted)} not given: using the fit's reference "
              f"geometry (area {area:g} mm², length {length:g} mm, the fitted study's "
              "averages); give them for your specimen", file=sys.stderr)
    # one prediction table for predict and analyze (ligfit.prediction: one extrapolation rule)
    df, sim, pred_notes = predict_frame(res, a.strain_rate, a.max_strain, area_mm2=area,
                                        length_mm=length, protocol=proto, n=a.points,
                                        band=a.band)
    band_notes = [w for w in pred_notes if w.startswith("band: ")]
    first = ["strain_rate_per_s", "time_s", "elongation_mm", "force_N"]  # CURVE.csv's order
    df = df[first + [c for c in df.columns if c not in first]]
    geometry_notes = _geometry_warnings(res, a.area_mm2, a.length_mm)
    if len(sim.elongation_mm) and float(np.max(sim.elongation_mm)) <= 0:
        geometry_notes.append("the history never stretches the specimen beyond its resting "
                              "length (elongation <= 0 throughout): every force is 0 (check "
                              "the sign of the elongation column)")
    for w in list(sim.meta.get("warnings", [])) + geometry_notes + band_notes:
        print(f"ligfit: warning: {w}", file=sys.stderr)
    _, old_fit = strain_limits(res)
    if old_fit:
        print(f"ligfit: note: {old_fit}", file=sys.stderr)
    synthetic = res.settings.get("data") == "SYNTHETIC"
    if synthetic and not a.quiet:
        print(f"ligfit: note: {a.fit} was fitted to SYNTHETIC data: this prediction is not "
              "based on measurements", file=sys.stderr)
    if a.band is not None and not a.quiet:
        print(f"ligfit: note: band: {a.band:.0%} of specimens of this geometry are "
              "predicted between force_low_N and force_high_N (population spread and "
              "parameter uncertainty; geometry scatter not included)", file=sys.stderr)
    if a.out:
        meta = {"ligfit_version": __version__, "command": _command(a), "fit": str(a.fit),
                "model": res.model.name, "protocol": sim.protocol, "area_mm2": area,
                "length_mm": length, "max_strain": a.max_strain,
                "geometry": ("the fit's reference geometry (not given)" if defaulted
                             else "given on the command line"),
                "defaulted": defaulted,
                "extrapolated": bool(df["extrapolated"].any()),
                "warnings": list(sim.meta.get("warnings", [])) + geometry_notes + band_notes,
                **({"band": a.band} if a.band is not None else {}),
                **({"data": "SYNTHETIC"} if synthetic else {})}
        write_csv_atomic(a.out, df)
        atomic_write_text(f"{a.out}.json", json.dumps(meta, indent=2) + "\n")
        if not a.quiet:
            print(f"wrote {len(df)} points ({sim.protocol}, {res.model.name}) to {a.out} "
                  f"(settings in {a.out}.json)", file=sys.stderr)
    else:
        write_data(csv_text(df))
    return 0


def _geometry_warnings(res: Any, area_mm2: float | None, length_mm: float | None) -> list[str]:
    """A given geometry more than 4x off the fitted specimens' averages (the fit's reference
    geometry): metres typed as millimetres, cm² as mm².  Forces scale with the area and the
    rate and strain with the length, so such a prediction looks plausible and is not."""
    from .properties import geometry_off

    out = []
    for opt, v, key, unit in (("--area-mm2", area_mm2, "reference_area_mm2", "mm²"),
                              ("--length-mm", length_mm, "reference_length_mm", "mm")):
        note = geometry_off(opt, v, float(res.settings.get(key) or 0.0), unit,
                            "the fitted specimens' average") if v is not None else None
        if note:
            out.append(f"{note} The prediction scales with it")
    return out


def cmd_export(a: argparse.Namespace) -> int:
    check_out_file(a.out)  # before any data is read or heavy module loaded
    from .export.opensim import export_opensim
    from .fitting import FitResult

    res = FitResult.from_json(a.fit)
    for w in res.extrapolation(a.strain_rate, a.max_strain) + _geometry_warnings(
            res, a.area_mm2, a.length_mm):
        print(f"ligfit: warning: {w}", file=sys.stderr)
    info = export_opensim(res, a.out, strain_rate_per_s=a.strain_rate, area_mm2=a.area_mm2,
                          length_mm=a.length_mm, max_strain=a.max_strain,
                          forces_only=a.forces_only, blankevoort=not a.no_blankevoort,
                          band=a.band, reference_strain=a.reference_strain,
                          reference_force_N=a.reference_force_N)
    if info.get("synthetic") and not a.quiet:
        print(f"ligfit: note: {a.fit} was fitted to SYNTHETIC data: this ligament is not "
              "based on measurements (the .osim file says so in its header comment)",
              file=sys.stderr)
    if not a.quiet:
        print(f"wrote {a.out}: Ligament ({info['ligament_points']} spline points, pcsa_force "
              f"{info['pcsa_force_N']:.1f} N)" + (
                  f" and Blankevoort1991Ligament (fit RMSE {info['blankevoort_rmse_N']:.2f} N, "
                  f"{info['blankevoort_nrmse']:.1%} of peak)" if 'blankevoort_rmse_N' in info
                  else ""), file=sys.stderr)
        if a.reference_strain is not None or a.reference_force_N is not None:
            print(f"slack length {info['slack_length_m'] * 1000:.4g} mm: the ligament is "
                  f"{a.length_mm:g} mm long at strain {info['reference_strain']:.4g} in the "
                  "reference pose (slider coordinate 0)", file=sys.stderr)
    return 0


def cmd_validate(a: argparse.Namespace) -> int:
    # before any data is read or heavy module loaded
    check_out_set(a.out, inputs=_inputs(a), names=_folder.VALIDATION_NAMES, force=a.force)
    from .fitting import FitResult
    from .io import load_study
    from .output.validation import validation_files
    from .output.write import write_set

    res = FitResult.from_json(a.fit)
    st = load_study(a.study, progress=not a.quiet)
    _refuse_out_on_input(a, [sp.curve.source for sp in st.specimens if sp.curve.source])
    vs = ValidationSettings(study=str(a.study))  # cut-off: the fit's own
    v = res.validate(st, max_strain=vs.max_strain, strains=vs.strains)
    for w in v.warnings:
        print(f"ligfit: warning: {w}", file=sys.stderr)
    synthetic = st.synthetic or res.settings.get("data") == "SYNTHETIC"
    # everything rendered before anything written
    files = validation_files(v, res.model.name, synthetic=synthetic)
    write_set(files, a.out, _command(a), force=a.force, settings={"validation": vs.to_dict()})
    if not a.quiet:
        cols = ["strain_rate_per_s", "n_curves", "nrmse_mean", "nrmse_max", "bias_fraction",
                "extrapolated"]
        print(v.per_rate[cols].to_string(index=False))
        print(v.verdict)
        if synthetic:
            print("NOTE: SYNTHETIC data — not measurements.", file=sys.stderr)
        print(f"wrote {len(files)} files to {Path(a.out).resolve()}", file=sys.stderr)
    return 0


def cmd_plan(a: argparse.Namespace) -> int:
    if a.out:
        check_out_file(a.out)
    from .fitting import FitResult
    from .plan import plan

    res = FitResult.from_json(a.fit)
    p = plan(res, a.rates, a.strain, power=a.power, alpha=a.alpha, draws=a.draws, seed=a.seed,
             within_log_sd=a.within_log_sd, area_log_sd=a.area_log_sd)
    for w in res.extrapolation(max(p.rates_per_s), a.strain) + res.extrapolation(
            min(p.rates_per_s)):
        print(f"ligfit: warning: {w}", file=sys.stderr)
    if res.settings.get("data") == "SYNTHETIC":
        print(f"ligfit: note: {a.fit} was fitted to SYNTHETIC data", file=sys.stderr)
    print(p.text())
    if a.out:
        from .io import write_csv_atomic

        write_csv_atomic(a.out, p.table)
        if not a.quiet:
            print(f"wrote the power at every n computed to {a.out}", file=sys.stderr)
    return 0


def _rates(text: str) -> list[float]:
    conv = _positive("1/s")
    return [conv(t.strip()) for t in text.split(",") if t.strip()]


def _log_sd(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"'{text}' is not a number") from None
    if not 0 <= v < 5:
        raise argparse.ArgumentTypeError(f"must be a log-SD in [0, 5), found {text}")
    return v


# ---------------------------------------------------------------------------- argument types

def _strain(text: str) -> float:
    try:
        return check_max_strain(text, "")  # type: ignore[arg-type]
    except LigfitError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def _positive(unit: str) -> Any:
    def conv(text: str) -> float:
        try:
            v = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"'{text}' is not a number; give a value in "
                                             f"{unit}") from None
        if not v > 0 or v != v or v == float("inf"):
            raise argparse.ArgumentTypeError(f"must be a positive number in {unit}, found "
                                             f"{text}")
        return v
    return conv


def _fraction(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"'{text}' is not a number; give a fraction such as "
                                         "0.9") from None
    if not 0 < v < 1:
        raise argparse.ArgumentTypeError(f"must be a fraction between 0 and 1 (0.9 = 90 %), "
                                         f"found {text}")
    return v


def _count(minimum: int, what: str) -> Any:
    def conv(text: str) -> int:
        try:
            v = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"'{text}' is not a whole number") from None
        if v < minimum:
            raise argparse.ArgumentTypeError(f"must be at least {minimum} ({what}), found {v}")
        return v
    return conv


class _Formatter(argparse.ArgumentDefaultsHelpFormatter):
    """Shows each option's default, except where there is none to show."""

    def _get_help_string(self, action: argparse.Action) -> str:
        h = action.help or ""
        if action.default in (None, False, argparse.SUPPRESS) or "%(default)" in h \
                or action.required or not action.option_strings:
            return h
        return h + " (default: %(default)s)"


class _Parser(argparse.ArgumentParser):
    """An argument parser whose usage errors are one line on stderr (exit 2), like every
    other bad input."""

    def error(self, message: str) -> NoReturn:
        self.exit(EXIT_BAD_INPUT, f"{self.prog}: error: {message} (see '{self.prog} -h')\n")


def build_parser() -> argparse.ArgumentParser:
    """The ``ligfit`` argument parser (every argument has a help text with unit and default)."""
    p = _Parser(prog="ligfit", formatter_class=_Formatter, description=(
        "Tensile properties, SPSS-identical group statistics and rate-dependent constitutive "
        "fits for bone-ligament-bone tests. Units: N, mm, s, MPa; strain is a fraction "
        "(0.3 = 30 %). Documentation: `ligfit docs` (model, statistics, file-formats)."))
    p.add_argument("--version", action="version", version=f"ligfit {__version__}",
                   help="print the version and exit")
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND",
                           help="what to do (ligfit COMMAND --help for its options)")
    models = ", ".join(MODEL_NAMES)

    def parser(name: str, help_: str) -> argparse.ArgumentParser:
        # a description is not %-formatted as a help text is: one % where the help says %%
        return sub.add_parser(name, help=help_, description=help_.replace("%%", "%"),
                              formatter_class=_Formatter)

    def quiet(q: argparse.ArgumentParser) -> None:
        q.add_argument("--quiet", action="store_true",
                       help="print nothing but errors (no progress, tables or notes)")

    def strain(q: argparse.ArgumentParser, default: float | None) -> None:
        q.add_argument("--max-strain", type=_strain, default=default, metavar="S",
                       help="engineering-strain cut-off ΔL/L0 of the fit or curve, a fraction "
                            "(0.3 = 30 %%)" + ("" if default is not None else
                                              f"; default: the manifest's [fit] max_strain, "
                                              f"else {DEFAULT_MAX_STRAIN}"))

    def stats_opts(q: argparse.ArgumentParser) -> None:
        q.add_argument("--mwu", choices=["exact", "asymptotic"], default=StatsSettings().mwu,
                       help="pairwise Mann–Whitney p: exact = SPSS 'Exact Sig. [2*(1-tailed "
                            "Sig.)]', asymptotic = normal approximation with tie correction "
                            "(`ligfit docs statistics`)")
        q.add_argument("--independent", action="store_true",
                       help="run Kruskal-Wallis and Mann-Whitney even when one specimen "
                            "(a subject column) appears in several groups")
        q.add_argument("--correction", choices=["none", "bonferroni", "holm"],
                       default=StatsSettings().correction,
                       help="multiple-comparison correction of the pairwise p values")
        q.add_argument("--no-xlsx", action="store_true",
                       help="do not write results.xlsx (the tables as worksheets)")
        q.add_argument("--figures", default=None, metavar="png,svg,pdf",
                       help="figure formats to write, comma-separated (default png; analyze "
                            "and demo always write png, which report.html embeds; default "
                            "there: the manifest's [report] figures)")

    def study_opts(q: argparse.ArgumentParser) -> None:
        q.add_argument("--exclude", metavar="ID[,ID]", default=None,
                       help="leave these specimens out of statistics, average curves and fits "
                            "for this run (they are still analysed and shown)")
        q.add_argument("--overrides", metavar="CSV", default=None,
                       help="manual linear region, zero, failure point or exclusion per "
                            "specimen: the overrides.csv that ligfit review downloads")

    def force(q: argparse.ArgumentParser) -> None:
        q.add_argument("--force", action="store_true",
                       help="replace files in --out that have the names of ligfit's outputs "
                            "but are not listed in its ligfit-outputs.json (else refused)")

    def pipeline_opts(q: argparse.ArgumentParser, default_out: str) -> None:
        q.add_argument("--out", default=default_out, metavar="DIR",
                       help="output folder, created if missing; ligfit's files of an earlier "
                            "run there are replaced, other files are kept")
        force(q)
        stats_opts(q)
        q.add_argument("--model", default=None, metavar="NAME",
                       help=f"model to fit, one of: {models}; default: the manifest's [fit] "
                            "model, else devita-slaughter")
        strain(q, None)
        q.add_argument("--predict-rates", type=_positive("1/s"), nargs="+", metavar="R",
                       help="nominal strain rates (1/s) to predict beside the tested ones; "
                            "default: the manifest's [report] prediction_rates_per_s, else "
                            "the tested rates, their geometric midpoints and a decade above "
                            "the top rate")
        study_opts(q)
        q.add_argument("--keep-going", action="store_true",
                       help="a specimen that cannot be read or analysed is excluded with its "
                            "problem as the reason and the rest are analysed (default: list "
                            "every problem, exit 2, write nothing)")
        quiet(q)

    d = parser("demo", "full pipeline on the bundled SYNTHETIC demo study")
    pipeline_opts(d, "ligfit-demo")
    d.set_defaults(func=cmd_demo)
    an = parser("analyze", "full pipeline on a study: properties, statistics, fit, "
                "predictions, figures, results.xlsx and report.html")
    an.add_argument("study", metavar="STUDY", help=STUDY_HELP)
    pipeline_opts(an, "ligfit-out")
    an.set_defaults(func=cmd_analyze)

    s = parser("stats", "group statistics of any per-specimen table")
    s.add_argument("table", metavar="TABLE.csv",
                   help="per-specimen CSV table with a header row (e.g. properties.csv)")
    s.add_argument("--group-by", required=True, metavar="COLUMN",
                   help="the column whose values form the groups (e.g. strain_rate_per_s)")
    stats_opts(s)
    s.add_argument("--out", default="ligfit-stats", metavar="DIR",
                   help="output folder, created if missing; ligfit's files of an earlier run "
                        "there are replaced, other files are kept")
    force(s)
    s.add_argument("--no-figures", action="store_true", help="do not draw figures")
    s.add_argument("--label", action="append", metavar="GROUP=LABEL",
                   help="rename a group in the outputs, e.g. --label 0.003=A (repeatable)")
    quiet(s)
    s.set_defaults(func=cmd_stats)

    pr = parser("properties", "per-specimen properties only")
    pr.add_argument("study", metavar="STUDY", help=STUDY_HELP)
    pr.add_argument("--out", default=None, metavar="FILE.csv",
                    help="CSV file to write; default: standard output")
    study_opts(pr)
    quiet(pr)
    pr.set_defaults(func=cmd_properties)

    rv = parser("review", "review.html: every specimen's curve with its picked points; drag "
                "the linear region, zero and failure point, exclude specimens, download "
                "overrides.csv")
    rv.add_argument("study", metavar="STUDY", help=STUDY_HELP)
    rv.add_argument("--out", default="ligfit-review", metavar="DIR",
                    help="folder for review.html, created if missing (other files there are "
                         "left alone)")
    study_opts(rv)
    quiet(rv)
    rv.set_defaults(func=cmd_review)

    dc = parser("docs", "the user guides installed with ligfit: list them, or print one")
    dc.add_argument("name", nargs="?", default=None, metavar="NAME",
                    help="model, statistics or file-formats (default: list them with their "
                         "installed paths)")
    dc.set_defaults(func=cmd_docs)

    ins = parser("inspect", "what ligfit reads from one export (reader, encoding, channels, "
                 "units, metadata, protocol)")
    ins.add_argument("export", metavar="EXPORT", help="one testing-machine export (text, CSV "
                     "or .xlsx)")
    ins.add_argument("--format", default=None, metavar="F",
                     help="reader name; default: detected")
    ins.add_argument("--encoding", default=None, metavar="E",
                     help="text encoding; default: detected")
    ins.add_argument("--sign", default=None, metavar="SIGN",
                     help="auto, flip or none (default none: as read), or per channel, "
                     "e.g. force=flip,elongation=none")
    ins.add_argument("--manifest", default=None, metavar="STUDY.toml",
                     help="apply the manifest's [import] settings as analyze would (options "
                     "given here override them)")
    ins.add_argument("--columns", default=None, metavar="MAP",
                     help="channel=column pairs, e.g. force=Kraft,elongation=Weg")
    ins.add_argument("--units", default=None, metavar="MAP",
                     help="channel=unit pairs, e.g. force=kN")
    ins.add_argument("--block", default=None, type=int, metavar="N",
                     help="read data block N (1-based) of a file that holds several")
    ins.add_argument("--out", default=None, metavar="CANONICAL.csv",
                     help="write time_s,elongation_mm,force_N (N, mm, s) atomically")
    ins.set_defaults(func=cmd_inspect)

    f = parser("fit", "global multi-rate fit of a model")
    f.add_argument("study", metavar="STUDY", help=STUDY_HELP)
    fd = FitSettings()  # the built-in defaults, said in the help
    f.add_argument("--model", default=None, metavar="NAME",
                   help=f"model to fit, one of: {models}; default: the manifest's [fit] "
                        f"model, else {fd.model}")
    strain(f, None)
    f.add_argument("--mode", choices=["specimen", "paper"], default=None,
                   help="specimen: every curve with its own area, length and rate; paper: "
                        "average curves per (group, rate), study-average area and length; "
                        f"default: the manifest's [fit] mode, else {fd.mode}")
    f.add_argument("--rate", choices=["auto", "measured", "crosshead"], default=None,
                   help="strain-rate definition: measured from the time column, crosshead "
                        "(nominal, constant crosshead speed), auto = measured where there is "
                        f"a time column (default {fd.rate})")
    f.add_argument("--fix", action="append", metavar="NAME=VALUE",
                   help="hold a parameter at a value in its unit (e.g. beta=2; repeatable)")
    f.add_argument("--bound", action="append", metavar="NAME=LOW:HIGH",
                   help="bounds of a parameter in its unit (e.g. alpha=0.1:5; repeatable); "
                        "default: the model's")
    f.add_argument("--weight", action="append", metavar="KEY=W",
                   help="relative weight of a specimen, group or rate (repeatable); default: "
                        "every curve weighs the same")
    f.add_argument("--origin", default=None, metavar="recorded|preload:N|fit",
                   help="elongation origin: as recorded, the first time the force reaches N "
                        "newtons, or a slack per specimen fitted with the parameters; "
                        f"default: the manifest's [fit] origin, else {fd.origin}")
    f.add_argument("--intervals", choices=["asymptotic", "profile", "auto"], default=None,
                   help="which 95 %% interval ci95 reports: asymptotic (on the domain's "
                        "scale), profile likelihood, or auto (profile for a model of at most "
                        "6 parameters); default: the manifest's [fit] intervals, else "
                        f"{fd.intervals}")
    f.add_argument("--length-mm", type=_positive("mm"), default=None, metavar="L",
                   help="paper mode: resting length (mm) of the average curves; default: the "
                        "manifest's [fit] length_mm, else the study's mean length")
    f.add_argument("--starts", type=_count(1, "least-squares starts"), default=None,
                   help=f"number of least-squares starts (multi-start; default {fd.starts})")
    f.add_argument("--bootstrap", type=_count(0, "0 = off"), default=None, metavar="B",
                   help="specimen resamples for bootstrap intervals; 0 = off (default), else "
                        "at least 20")
    f.add_argument("--seed", type=int, default=None,
                   help=f"random seed of starts and bootstrap (default {fd.seed})")
    f.add_argument("--population", action="store_true", default=None,
                   help="also fit shared shape and per-specimen scale parameters (De "
                        "Vita-Slaughter: alpha, beta shared; K, eta per specimen) and their "
                        "log-normal spread, for predict --band; default: the manifest's "
                        "[fit] population")
    f.add_argument("--per-specimen", action="store_true", default=None,
                   help="also fit every specimen on its own (e.g. multi-ramp records): a "
                        "table of the parameters and their spread")
    f.add_argument("--out", default="fit.json", metavar="FIT.json",
                   help="the fit result (JSON, `ligfit docs file-formats`)")
    study_opts(f)
    quiet(f)
    f.set_defaults(func=cmd_fit)

    pd_ = parser("predict", "force-elongation at a rate or loading history")
    pd_.add_argument("fit", metavar="FIT.json", help="a fit result written by ligfit fit")
    pd_.add_argument("--strain-rate", type=_positive("1/s"), default=None, metavar="R",
                     help="nominal strain rate (1/s) at constant crosshead speed; needed "
                          "unless --history is given")
    strain(pd_, DEFAULT_MAX_STRAIN)
    pd_.add_argument("--area-mm2", type=_positive("mm²"), default=None, metavar="A",
                     help="cross-section area (mm²); default: the fit's reference area "
                          "(said on stderr)")
    pd_.add_argument("--length-mm", type=_positive("mm"), default=None, metavar="L",
                     help="resting length (mm); default: the fit's reference length (said on "
                          "stderr)")
    pd_.add_argument("--history", default=None, metavar="FILE",
                     help="a loading history: CSV with time (s) and elongation (mm) columns; "
                          "replaces --strain-rate")
    pd_.add_argument("--points", type=_count(2, "samples of the predicted curve"),
                     default=301, help="number of samples of the predicted ramp")
    pd_.add_argument("--out", default=None, metavar="CURVE.csv",
                     help="CSV to write (settings beside it in CURVE.csv.json); default: "
                          "standard output")
    pd_.add_argument("--band", type=_fraction, default=None, metavar="F",
                     help="add force_low_N, force_high_N: the band holding fraction F (e.g. "
                          "0.9) of specimens (needs a fit --population)")
    quiet(pd_)
    pd_.set_defaults(func=cmd_predict)

    va = parser("validate", "predicted vs measured curves of independent specimens")
    va.add_argument("fit", metavar="FIT.json", help="a fit result written by ligfit fit")
    va.add_argument("study", metavar="STUDY", help=STUDY_HELP + "; specimens the fit has not "
                    "seen")
    va.add_argument("--out", default="ligfit-validation", metavar="DIR",
                    help="folder for validation.csv, validation.json, figures/validation.png")
    force(va)
    quiet(va)
    va.set_defaults(func=cmd_validate)

    ex = parser("export", "export a fitted ligament")
    exs = ex.add_subparsers(dest="target", required=True, metavar="TARGET",
                            help="export format (ligfit export TARGET --help)")
    eo = exs.add_parser("opensim", help="OpenSim .osim bone-ligament-bone model",
                        description="OpenSim .osim bone-ligament-bone model",
                        formatter_class=_Formatter)
    eo.add_argument("fit", metavar="FIT.json", help="a fit result written by ligfit fit")
    eo.add_argument("--strain-rate", type=_positive("1/s"), required=True, metavar="R",
                    help="nominal strain rate (1/s) of the exported force-length curve")
    eo.add_argument("--area-mm2", type=_positive("mm²"), required=True, metavar="A",
                    help="cross-section area of the ligament (mm²)")
    eo.add_argument("--length-mm", type=_positive("mm"), required=True, metavar="L",
                    help="resting length of the ligament (mm)")
    strain(eo, DEFAULT_MAX_STRAIN)
    eo.add_argument("--forces-only", action="store_true",
                    help="write only the force objects, to paste into an existing model")
    eo.add_argument("--no-blankevoort", action="store_true",
                    help="leave out the Blankevoort1991Ligament fitted to the same curve")
    eo.add_argument("--band", type=_fraction, default=None, metavar="F",
                    help="also write the low and high curves of the band holding fraction F "
                         "of specimens as ligaments ligament_ligfit_low/_high (appliesForce "
                         "off; needs a fit --population)")
    ref = eo.add_mutually_exclusive_group()
    ref.add_argument("--reference-strain", type=float, default=None, metavar="E",
                     help="strain of the ligament in the model's reference pose, where it is "
                          "--length-mm long: slack length = L / (1 + E) (a fraction)")
    ref.add_argument("--reference-force-N", type=_positive("N"), default=None, metavar="F",
                     help="force of the ligament in the reference pose: the slack length "
                          "from the strain at which the prediction carries F")
    eo.add_argument("--out", required=True, metavar="FILE.osim", help="the .osim file to write")
    quiet(eo)
    eo.set_defaults(func=cmd_export)

    pl = parser("plan", "specimens needed to detect a rate effect, from a population fit")
    pl.add_argument("fit", metavar="FIT.json", help="a population fit (ligfit fit --population)")
    pl.add_argument("--rates", type=_rates, required=True, metavar="R1,R2",
                    help="two or more nominal strain rates (1/s), comma-separated")
    pl.add_argument("--strain", type=_fraction, required=True, metavar="E",
                    help="engineering strain (fraction) at which the force is compared")
    pl.add_argument("--power", type=_fraction, default=0.8, help="target power")
    pl.add_argument("--alpha", type=_fraction, default=0.05, help="significance level")
    pl.add_argument("--draws", type=_count(100, "simulated studies per n"), default=2000,
                    help="simulated studies per n")
    pl.add_argument("--seed", type=int, default=0, help="random seed")
    pl.add_argument("--within-log-sd", type=_log_sd, default=0.0, metavar="S",
                    help="test-retest scatter: SD of the log force of one specimen tested "
                         "again at the same rate")
    pl.add_argument("--area-log-sd", type=_log_sd, default=0.0, metavar="S",
                    help="SD of log area between specimens")
    pl.add_argument("--out", default=None, metavar="PLAN.csv",
                    help="also write the power at every n computed")
    quiet(pl)
    pl.set_defaults(func=cmd_plan)
    return p


def main(argv: list[str] | None = None) -> int:
    """Run ``ligfit`` with ``argv`` (default ``sys.argv[1:]``); returns the exit code.

    Every line printed shows control characters escaped (:mod:`ligfit.neutral`).
    """
    with escaped_terminal():
        return _main(argv)


def _main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    parser = build_parser()
    a = parser.parse_args(argv)
    a.argv = argv
    try:
        _refuse_out_on_input(a)
        from .threads import blas_limit_for_command

        # tall thin matrices: a second BLAS thread only costs (see ligfit.threads)
        with blas_limit_for_command(), warnings.catch_warnings():
            if not os.environ.get("LIGFIT_DEBUG"):  # library warnings are not for users
                warnings.filterwarnings("ignore", module=r"(matplotlib|numpy|pandas|scipy)\b")
            return int(a.func(a))
    except LigfitError as exc:
        # several specimens' problems (io.study.SpecimenProblemError): one line each
        lines = getattr(exc, "lines", None) or [exc]
        print(f"ligfit: error: {terminal_line(lines[0])}", file=sys.stderr)
        for line in lines[1:]:
            print(f"  {terminal_line(line)}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except (OSError, UnicodeError) as exc:
        print(f"ligfit: error: {terminal_line(exc)}; check the path and permissions",
              file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        print("ligfit: interrupted; nothing was written", file=sys.stderr)
        return EXIT_INTERRUPTED
    except Exception as exc:  # a bug, not bad input: say so in one line
        if os.environ.get("LIGFIT_DEBUG"):
            raise
        print(f"ligfit: internal error ({exc.__class__.__name__}: {terminal_line(exc)}); this "
              "is a bug in ligfit, please report it; rerun with LIGFIT_DEBUG=1 for the traceback",
              file=sys.stderr)
        return 1


#: True in the ``ligfit`` command's own process (set by :func:`entry`), which ends when the
#: command does: only there may a run freeze the garbage collector's view of its imports.
_ONE_COMMAND_PROCESS = False


def entry() -> None:
    """The ``ligfit`` command (and ``python -m ligfit``): :func:`main`, then the process ends
    at once with its exit code.

    Every output is written, renamed into place and closed, and the helper process ended,
    before :func:`main` returns; what is left is the interpreter's tear-down of each module
    and object, 0.2-0.35 s after a demo run (7 % of it), which changes nothing.  So the
    standard streams are flushed and the process ended (``os._exit``).
    :func:`main` itself, called from Python, returns as usual.
    """
    global _ONE_COMMAND_PROCESS
    _ONE_COMMAND_PROCESS = True
    code = main()
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):  # a closed pipe (ligfit ... | head): nothing to save
            pass
    os._exit(code)


if __name__ == "__main__":  # pragma: no cover
    entry()

