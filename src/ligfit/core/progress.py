"""When to show progress bars."""

from __future__ import annotations

import sys


def terminal() -> bool:
    """True when standard error is a terminal.

    The progress bars (tqdm with ``disable=None``) are drawn only there; elsewhere (a pipe,
    a log file, a notebook) the caller skips them without importing tqdm (20-40 ms).
    """
    stream = sys.stderr
    try:
        return stream is not None and stream.isatty()
    except (AttributeError, ValueError):  # a replaced or closed stream
        return False
