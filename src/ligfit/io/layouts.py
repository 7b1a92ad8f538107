"""The named export layouts ligfit knows, and how one is recognised.

A :class:`Reader` is a vendor layout: the marker lines that identify it (searched in
the first 60 lines, after NFKC normalisation) and the channel names it prefers.  The
layouts follow the vendors' documented ASCII/CSV exports (see :mod:`ligfit.io.readers`);
adding a layout is one entry in :data:`READERS`.
"""

from __future__ import annotations

import difflib
import re
from dataclasses import dataclass, field

from ..core.errors import UnknownNameError
from . import units as U  # noqa: N812


@dataclass(frozen=True)
class Reader:
    """A named export layout: marker lines that identify it and options for the table finder."""

    name: str
    description: str
    markers: tuple[str, ...] = ()  # regexes searched in the first lines
    priority: int = 0
    prefer: dict[str, tuple[str, ...]] = field(default_factory=dict)

    def matches(self, head: str) -> bool:
        return self.match(head) is not None

    def match(self, head: str) -> str | None:
        """The first marker found in ``head`` (as text), else None."""
        for m in self.markers:
            hit = re.search(m, head, re.I | re.M)
            if hit:
                return hit.group(0).strip()
        return None


READERS: dict[str, Reader] = {r.name: r for r in (
    Reader("canonical", "ligfit canonical CSV: time_s,elongation_mm,force_N",
           (r"^\ufeff?\s*time_s\s*,\s*elongation_mm\s*,\s*force_n",), priority=10),
    Reader("bluehill", "Instron Bluehill 2/3 RawData CSV (name row + unit row; also the "
           "'Specimen properties' layout)",
           (r"^\s*\"?(Text Inputs|General|Results Table \d*|Specimen properties)\s*:",
            r"^\s*\"?Test\s*:\s*Rate",
            r"^\s*\"?Time\"?,\"?Extension\"?,\"?Load\"?",
            r"^\s*\"?Extension\"?,\"?Load\"?"), priority=5),
    Reader("bluehill-universal", "Instron Bluehill Universal tracking CSV",
           (r"Bluehill Universal", r"^\s*\"?Time \(s\)\"?,\"?(Displacement|Extension) \(mm\)\"?"
            r",\"?Force \(N\)"), priority=6),
    Reader("zwick", "ZwickRoell testXpert ASCII export (German or English channel names)",
           (r"testXpert", r"Standardkraft", r"Standardweg", r"Prüfzeit"), priority=5),
    Reader("mts", "MTS 793 MultiPurpose TestWare / TestSuite text export",
           (r"^\s*Data Acquisition", r"MTS\s*(793|TestSuite|Test\s*Suite)", r"Station Name",
            r"Axial (Force|Displacement)", r"^\s*Datenerfassung"), priority=5,
           prefer={"force": ("axial force",), "elongation": ("axial displacement",)}),
    Reader("instron-hbm", "Instron 8800 frame logged by an HBM amplifier (';' metadata line, "
           "TAB table, German channel names)",
           (r"^\s*Maschine\s*\[", r"\bHBM\b", r"Clip-Gauge\s*\["), priority=5,
           prefer={"elongation": ("maschine",)}),
    Reader("shimadzu", "Shimadzu Trapezium / AG-IS CSV (Japanese or English channel names)",
           (r"Trapezium", r"試験力", r"ストローク", r"Shimadzu"), priority=5),
    Reader("tinius-olsen", "Tinius Olsen Horizon CSV",
           (r"Tinius\s*Olsen", r"Horizon"), priority=5),
    Reader("generic", "any delimited text with a header row", (), priority=0),
)}


def detect_reader(text: str) -> Reader:
    """Pick the reader whose markers appear in the first 60 lines (else ``generic``)."""
    return detect_reader_why(text)[0]


def detect_reader_why(text: str) -> tuple[Reader, str]:
    """:func:`detect_reader` and the reason (the marker found), after NFKC normalisation."""
    head = U.nfkc("\n".join(head_lines(text, 60)))
    hits = [(r, r.match(head)) for r in READERS.values() if r.markers]
    hits = [(r, m) for r, m in hits if m is not None]
    if not hits:
        return READERS["generic"], "no vendor marker in the first 60 lines"
    r, m = max(hits, key=lambda h: h[0].priority)
    return r, f"marker '{m}' in the first 60 lines"


def get_reader(name: str) -> Reader:
    """Look up a reader by name, with a suggestion for a misspelt one."""
    if name in READERS:
        return READERS[name]
    close = difflib.get_close_matches(name, list(READERS), n=1)
    hint = f"did you mean '{close[0]}'? " if close else ""
    raise UnknownNameError(f"reader '{name}' is not known; {hint}known readers: "
                           f"{', '.join(READERS)}")


def head_lines(text: str, k: int) -> list[str]:
    """The first ``k`` lines of ``text`` without splitting all of it (O(k), not O(file))."""
    lines: list[str] = []
    pos = 0
    while len(lines) < k and pos < len(text):
        end = text.find("\n", pos)
        end = len(text) if end < 0 else end + 1
        lines.extend(text[pos:end].splitlines() or [""])
        pos = end
    return lines[:k]
