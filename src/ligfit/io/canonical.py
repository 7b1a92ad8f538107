"""The fast path for ligfit's canonical CSV (``time_s,elongation_mm,force_N``).

A clean canonical file is handed straight to pandas' C parser, streamed from the decoded
text without a copy; anything unusual returns None and the general reader
(:func:`ligfit.io.read_curve`) reads the file instead.
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import pandas as pd

from .channels import ChannelInfo, is_local_strain_name
from .raw import RawCurve, finite_range


class _TextStream:
    """Read-only file-like view of a str from an offset, handed to pandas piece by piece.

    ``io.StringIO(text)`` would copy the whole text into a 4-byte-per-character buffer
    (about 1.2 GB more for a 300 MB export); this hands out slices as pandas asks.
    """

    def __init__(self, text: str, pos: int = 0) -> None:
        self.text, self.pos = text, pos

    def read(self, size: int | None = -1) -> str:
        end = len(self.text) if size is None or size < 0 else self.pos + size
        out = self.text[self.pos:end]
        self.pos += len(out)
        return out

    def __iter__(self) -> Iterator[str]:  # pandas wants a file-like object to have it
        return iter(self.text[self.pos:].splitlines(keepends=True))


def read_canonical(text: str, p: Path) -> RawCurve | None:
    """Fast path for the canonical CSV (leading '#' comment lines allowed); None if not clean.

    Memory: the text is streamed to pandas' C parser with float64 dtypes and the three
    columns are taken without copies (about 0.9 GB peak for a 10 M-sample, 300 MB file).
    """
    pos = skip = 0  # character offset and count of the leading comment/blank lines
    meta: dict[str, str] = {}
    while pos < len(text):
        end = text.find("\n", pos)
        end = len(text) if end < 0 else end + 1
        line = text[pos:end]
        if not (line.startswith("#") or not line.strip()):
            break
        if line.startswith("#"):
            meta[f"comment {len(meta) + 1}"] = line.lstrip("# ").strip()
        pos, skip = end, skip + 1
    try:
        df = pd.read_csv(_TextStream(text, pos), dtype="float64", engine="c")
    except (ValueError, pd.errors.ParserError):
        return None
    cols = [c.strip().casefold() for c in df.columns]
    if cols[:3] != ["time_s", "elongation_mm", "force_n"] or len(df) < 2:
        return None
    if any(is_local_strain_name(c) for c in cols[3:]):
        return None  # a local strain channel beside them: read by the general reader
    v = [df.iloc[:, i].to_numpy(dtype=float) for i in range(3)]  # views, no copies
    names = [str(c) for c in df.columns]
    rows = len(df)
    del df
    info = [ChannelInfo(i + 1, nm, u, r, "canonical column", *finite_range(v[i]))
            for i, (nm, u, r) in enumerate(zip(names[:3], ("s", "mm", "N"),
                                               ("time", "elongation", "force"), strict=True))]
    info += [ChannelInfo(i + 1, nm, "", "ignored", "not a canonical column")
             for i, nm in enumerate(names) if i >= 3]
    return RawCurve(source=str(p), reader="canonical",
                    channels={"time": v[0], "elongation": v[1], "force": v[2]},
                    columns={"time": names[0], "elongation": names[1], "force": names[2]},
                    units_as_read={"time": "s", "elongation": "mm", "force": "N"}, metadata=meta,
                    details={"delimiter": ",", "decimal": ".", "rows": rows, "blocks": 1,
                             "channels": info, "conversions": [], "declared": {},
                             "first_data_line": skip + 2})

