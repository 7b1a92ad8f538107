"""TOML of a study manifest parsed without recursing on hostile nesting (issue 44).

Python's TOML parser recurses once per level of nested arrays or inline tables, so a value
nested hundreds deep is a RecursionError; no manifest key takes more than a few levels.
:func:`parse_manifest_text` refuses such a value before parsing (a one-pass bracket scan
naming the line) and after (tables nested by dotted keys, naming the key).  Standard
library only: the command line checks a manifest's numbers with it before any numerical
library loads (``ligfit.cli.common.precheck_manifest_numbers``), and
:mod:`ligfit.io.manifest` reads every manifest through it.
"""

from __future__ import annotations

import re
import tomllib
from pathlib import Path
from typing import Any

from .errors import InputFileError

#: the deepest nesting of arrays and tables a manifest value may have (below its section);
#: the deepest key ligfit reads, ``[fit] parameters``, takes three
MAX_NESTING = 16


def _deep_bracket_line(text: str, limit: int = MAX_NESTING) -> int | None:
    """The line on which arrays or inline tables (``[``, ``{``, outside strings and
    comments) first nest more than ``limit`` deep, else None.

    One pass over the text, no recursion; a table header (``[a]``, ``[[a]]``) opens and
    closes its brackets on its line.
    """
    depth, i, n = 0, 0, len(text)
    while True:
        m = _SIGNIFICANT.search(text, i)
        if m is None:
            return None
        c, i = m.group(), m.start()
        if c == "#":  # a comment runs to the end of the line
            j = text.find("\n", i)
            i = n if j == -1 else j
        elif c in "\"'":
            quote = text[i:i + 3] if text[i:i + 3] in ('"""', "'''") else c
            end = (_BASIC_END if c == '"' else _LITERAL_END)[len(quote)].search(
                text, i + len(quote))
            i = n if end is None else end.end()  # unclosed: the parser says so
        else:
            depth = depth + 1 if c in "[{" else max(depth - 1, 0)
            if depth > limit:
                return text.count("\n", 0, i) + 1
            i += 1


#: what the bracket scan stops at, and where each kind of TOML string ends (a one-line
#: string also at the end of its line: unclosed, which the parser reports)
_SIGNIFICANT = re.compile(r"[#\"'\[\]{}]")
_BASIC_END = {1: re.compile(r'(?:[^"\\\n]|\\.)*(?:"|\n|$)'),
              3: re.compile(r'(?:[^\\]|\\.)*?"""', re.S)}
_LITERAL_END = {1: re.compile(r"[^'\n]*(?:'|\n|$)"), 3: re.compile(r".*?'''", re.S)}


def _nesting(data: dict[str, Any]) -> tuple[int, str]:
    """The deepest nesting of arrays and tables below a section, and the key it is under
    (``"[section] key"``); iterative, so a value of any depth is measured."""
    deepest, where = 0, ""
    for section, table in data.items():
        if not isinstance(table, dict):
            continue
        for key, value in table.items():
            stack = [(value, 0)]
            while stack:
                v, d = stack.pop()
                if d > deepest:
                    deepest, where = d, f"[{section}] {key}"
                if d > MAX_NESTING:
                    return deepest, where
                if isinstance(v, dict):
                    stack.extend((x, d + 1) for x in v.values())
                elif isinstance(v, list):
                    stack.extend((x, d + 1) for x in v)
    return deepest, where


def parse_manifest_text(text: str, path: Path | str) -> dict[str, Any]:
    """The manifest ``text`` (read from ``path``) parsed, refused as invalid TOML or nested
    more than :data:`MAX_NESTING` deep (an :class:`~ligfit.core.errors.InputFileError`
    naming the line or the key)."""
    path = Path(path)
    deep = "no manifest key takes values nested that deep"
    line = _deep_bracket_line(text)
    if line is not None:
        raise InputFileError(path, f"arrays or inline tables nest more than {MAX_NESTING} "
                             f"levels deep ({deep})", "write the value flat, as the key's row "
                             "in ligfit/docs/file-formats.md shows", f"line {line}")
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise InputFileError(path, f"is not valid TOML ({exc})", "fix the manifest syntax") \
            from None
    except RecursionError:  # a nesting the bracket scan did not see (it has none known)
        raise InputFileError(path, f"nests values too deeply for the TOML parser ({deep})",
                             "write the values flat, as ligfit/docs/file-formats.md shows") \
            from None
    depth, where = _nesting(data)
    if depth > MAX_NESTING:  # e.g. dotted keys a.b.c... = 1: tables without brackets
        raise InputFileError(path, f"{where} nests tables or arrays more than {MAX_NESTING} "
                             f"levels deep ({deep})", "write the value flat, as the key's row "
                             "in ligfit/docs/file-formats.md shows")
    return data


__all__ = ["MAX_NESTING", "parse_manifest_text"]
