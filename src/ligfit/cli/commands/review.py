"""``ligfit review``: argv to settings, one call of the API, what is printed."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from ...output.folder import check_out_dir
from ..common import (
    _load,
    _print_checks,
)


def cmd_review(a: argparse.Namespace) -> int:
    check_out_dir(a.out)  # before any data is read or heavy module loaded
    from ...io.write import atomic_write_text
    from ...output.review import render_review
    from ...properties.table import analyze_study

    st = _load(a, a.study)
    analyses = analyze_study(st, progress=not a.quiet)
    page = render_review(st, analyses)
    # one file, written on its own: other files in the folder (an analysis) are left alone
    path = atomic_write_text(Path(a.out) / "review.html", page)
    if not a.quiet:
        _print_checks(st, analyses, verbose=a.verbose)
        print(f"wrote {path} ({len(page.encode('utf-8')) / 1e6:.2f} MB, {len(st)} specimens): "
              "open it in a browser, edit, press 'Download overrides', then run ligfit analyze "
              f"{a.study} --overrides overrides.csv", file=sys.stderr)
    return 0
