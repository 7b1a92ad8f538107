"""The output-folder and output-file checks, kept free of heavy imports so that the command
line can refuse a bad ``--out`` before it loads pandas or reads any data."""

from __future__ import annotations

from pathlib import Path

from ..errors import LigfitError


def check_out_dir(out_dir: str | Path) -> Path:
    """Refuse an output folder that cannot be one, before any data is read.

    Raises
    ------
    LigfitError
        When ``out_dir`` (or a parent) is an existing non-folder.
    """
    d = Path(out_dir)
    for p in (d, *d.parents):
        if p.exists():
            if not p.is_dir():
                raise LigfitError(f"--out {d}: {p} is a file, not a folder; give a folder "
                                  "name (it is created if missing)")
            break
    return d


def check_out_file(out: str | Path | None) -> None:
    """Refuse an output file name that is an existing folder, before any data is read.

    Raises
    ------
    LigfitError
        When ``out`` is an existing folder.
    """
    if out and Path(out).is_dir():
        raise LigfitError(f"--out {out}: is a folder; give a file name")
