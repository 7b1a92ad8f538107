"""``ligfit analyze``: argv to settings, one call of the API, what is printed."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path
from typing import Any

from ...core.constants import figure_formats
from ...core.findings import relative_record
from ...core.settings import StatsSettings
from ...output import folder as _folder
from ...output.folder import check_out_set
from .. import common
from ..common import (
    _command,
    _input_paths,
    _load,
    _log,
    _print_checks,
    _print_kept_going,
    _print_specimen_warnings,
    _unit,
)


def cmd_analyze(a: argparse.Namespace, study: Any = None) -> int:
    # before any data is read or heavy module loaded
    check_out_set(a.out, inputs=_input_paths(a), names=_folder.ANALYSIS_NAMES, force=a.force)
    formats = figure_formats(a.figures) if a.figures is not None else None
    # the workers start first: their imports run on the other cores beside ours
    with common.run_pool(a) as p:
        return _analyze(a, study() if callable(study) else study, formats, p)


def _analyze(a: argparse.Namespace, study: Any, formats: Any, pool: Any) -> int:
    from ...core.parallel import freeze_imported_objects
    from ...output.tables import format_table2
    from ...output.write import analysis_files, write_set
    from ...pipeline import run

    if common.one_command_process:  # the process ends with this command (not main() in Python)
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
              pool=pool, keep_going=a.keep_going, independent=a.independent)
    if not a.quiet and len(out.study) > 100:  # a minute or more: said before, not only after
        say(f"drawing the figures ({len(out.study)} QA figures), the tables and the report ...")
    rendered = analysis_files(out, xlsx=not a.no_xlsx, figure_formats=formats, pool=pool)
    if not a.quiet:
        say(f"rendered {sum(k.startswith('figures/') for k in rendered)} figures, the tables "
            "and the report")
    asked = formats or out.study.report_settings.figures  # --figures wins over [report]
    report = out.settings.report or out.study.report_settings
    used = out.settings.replace(
        report=report.replace(figures=tuple(dict.fromkeys(("png", *asked)))),
        statistics=StatsSettings(mwu=a.mwu, correction=a.correction))
    base = Path(out.study.source).resolve().parent if out.study.source else None
    files = write_set(rendered, a.out, _command(a), force=a.force,
                      settings=relative_record(used.to_dict(), base))
    if a.quiet:  # the serious warnings, even when quiet (else every warning, below)
        _print_specimen_warnings(out.properties)
    else:
        print(format_table2(out.summary, out.kruskal, _unit(out.study.group_column)))
        if out.friedman is not None:
            from ...stats.repeated import format_repeated

            print(format_repeated(out.friedman, out.mixed_model))
        if out.study.synthetic:
            print("NOTE: SYNTHETIC data — not measurements.", file=sys.stderr)
        _print_checks(out.study, out.analyses, out.findings, verbose=a.verbose)
        print(f"wrote {len(files)} files to {Path(a.out).resolve()} (open report.html)",
              file=sys.stderr)
    _print_kept_going(out.study)  # --keep-going: a summary naming them, even when quiet
    return 0


def cmd_demo(a: argparse.Namespace) -> int:
    def demo_study() -> Path:  # imported after the workers have started
        from ...datasets.demo import demo_study_path

        return demo_study_path()

    return cmd_analyze(a, study=demo_study)
