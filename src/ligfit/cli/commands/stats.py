"""``ligfit stats``: argv to settings, one call of the API, what is printed."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from ...core.constants import figure_formats
from ...core.errors import LigfitError
from ...core.settings import StatsSettings
from ...output import folder as _folder
from ...output.folder import check_out_set
from ..common import (
    _command,
    _input_paths,
    _label,
    _print_specimen_warnings,
    _unit,
)


def cmd_stats(a: argparse.Namespace) -> int:
    if a.no_figures and a.figures is not None:
        raise LigfitError(f"--figures {a.figures} chooses the formats of the figures that "
                          "--no-figures leaves out: give one of the two")
    # before the table is read
    check_out_set(a.out, inputs=_input_paths(a), names=_folder.STATS_NAMES, force=a.force)
    formats = figure_formats(a.figures)
    from ...output.tables import format_table2
    from ...output.write import stats_files, write_set
    from ...stats.step import read_table, run_stats, stats_table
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
