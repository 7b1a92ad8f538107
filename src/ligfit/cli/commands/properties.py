"""``ligfit properties``: argv to settings, one call of the API, what is printed."""

from __future__ import annotations

import argparse
import sys

from ...core.neutral import write_data
from ...output.folder import check_out_file
from ..common import (
    _analyse,
    _load,
    _print_checks,
    _print_kept_going,
    _print_specimen_warnings,
)


def cmd_properties(a: argparse.Namespace) -> int:
    check_out_file(a.out)  # before any data is read or heavy module loaded
    from ...io import write_csv_atomic
    from ...io.write import csv_text
    from ...properties.table import properties_table

    analyses, st = _analyse(a, _load(a, a.study))
    df = properties_table(st, analyses=analyses)
    if a.quiet:  # the serious warnings, even when quiet
        _print_specimen_warnings(df)
    else:  # every warning, one line per specimen
        _print_checks(st, analyses, verbose=a.verbose)
    if a.out:
        write_csv_atomic(a.out, df)
        if not a.quiet:
            print(f"wrote {len(df)} specimens to {a.out}", file=sys.stderr)
    else:
        write_data(csv_text(df))
    _print_kept_going(st)
    return 0
