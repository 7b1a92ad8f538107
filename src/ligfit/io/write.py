"""Atomic output: write to a temporary file beside the target, then rename over it.

Files are created with the permissions the user's umask gives (0644 under umask 022), not
the 0600 of :func:`tempfile.mkstemp`.
"""

from __future__ import annotations

import csv
import os
import tempfile
from pathlib import Path

import pandas as pd

from ..core.errors import LigfitError
from ..core.neutral import csv_safe_frame, has_carriage_return

#: How floats are written in every CSV ligfit produces: 10 significant digits, enough for
#: any measured or fitted quantity and free of binary noise (0.9 stays 0.9, not
#: 0.8999999999999999). See ligfit/docs/file-formats.md.
CSV_FLOAT_FORMAT = "%.10g"


def file_mode() -> int:
    """Permission bits of a new regular file under the current umask (e.g. 0o644)."""
    mask = os.umask(0)
    os.umask(mask)
    return 0o666 & ~mask


def dir_mode() -> int:
    """Permission bits of a new directory under the current umask (e.g. 0o755)."""
    mask = os.umask(0)
    os.umask(mask)
    return 0o777 & ~mask


def atomic_write_bytes(path: Path | str, data: bytes) -> Path:
    """Write ``data`` to ``path`` so that readers see either the old file or the whole new one.

    The temporary file is created beside the target under a fresh random name with
    ``O_EXCL | O_NOFOLLOW`` (:func:`tempfile.mkstemp`): no existing file or link is opened,
    followed or removed.
    """
    p = Path(path)
    if p.is_dir():
        raise LigfitError(f"{p}: is a directory; give a file name for the output")
    p.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{p.name}.", suffix=".tmp", dir=p.parent)
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            os.fchmod(fh.fileno(), file_mode())
        os.replace(tmp, p)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return p


def atomic_write_text(path: Path | str, text: str) -> Path:
    """Atomic UTF-8 text write (see :func:`atomic_write_bytes`)."""
    return atomic_write_bytes(path, text.encode("utf-8"))


def csv_text(df: pd.DataFrame) -> str:
    """A DataFrame as CSV text: no index, ``\\n`` line ends, floats as :data:`CSV_FLOAT_FORMAT`;
    a text cell that would start a spreadsheet formula gets an apostrophe before it
    (:func:`ligfit.core.neutral.csv_text_cell`)."""
    safe = csv_safe_frame(df)
    # a carriage return in a cell: every text cell quoted, so that it stays in its cell
    quoting = csv.QUOTE_NONNUMERIC if has_carriage_return(safe) else csv.QUOTE_MINIMAL
    return safe.to_csv(index=False, lineterminator="\n", float_format=CSV_FLOAT_FORMAT,
                       quoting=quoting)


def write_csv_atomic(path: Path | str, df: pd.DataFrame) -> Path:
    """Write a DataFrame as CSV (see :func:`csv_text`) atomically."""
    return atomic_write_text(path, csv_text(df))
