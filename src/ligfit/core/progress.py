"""When to show progress bars."""

from __future__ import annotations

import sys
from typing import Any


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


#: A progress bar appears once a step has taken this long (s); quicker steps show none.
PROGRESS_DELAY_S = 1.0


def bar(iterable: Any = None, *, total: int | None = None, desc: str = "",
        unit: str = "it") -> Any:
    """A tqdm progress bar on standard error (shown after :data:`PROGRESS_DELAY_S`, cleared
    at its end), or None when standard error is not a terminal or tqdm cannot be imported
    (a progress bar is never worth a failed run)."""
    if not terminal():
        return None
    try:
        from tqdm import tqdm
    except ImportError:
        return None
    return tqdm(iterable, total=total, desc=desc, unit=unit, leave=False,
                delay=PROGRESS_DELAY_S, file=sys.stderr)
