"""``ligfit review``: argv to settings, one call of the API, what is printed."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from ...output.folder import check_out_dir
from ..common import (
    _analyse,
    _load,
    _print_checks,
    _print_kept_going,
)


def cmd_review(a: argparse.Namespace) -> int:
    check_out_dir(a.out)  # before any data is read or heavy module loaded
    from ...io.write import atomic_write_text
    from ...output.review import render_review
    analyses, st = _analyse(a, _load(a, a.study))
    page = render_review(st, analyses)
    # one file, written on its own: other files in the folder (an analysis) are left alone
    path = atomic_write_text(Path(a.out) / "review.html", page)
    if not a.quiet:
        _print_checks(st, analyses, verbose=a.verbose)
        print(f"wrote {path} ({len(page.encode('utf-8')) / 1e6:.2f} MB, {len(st)} specimens): "
              "open it in a browser, edit, press 'Download overrides', then run ligfit analyze "
              f"{a.study} --overrides overrides.csv", file=sys.stderr)
    _print_kept_going(st)
    return 0
