"""Write pip constraints pinning every dependency of pyproject.toml to its declared lower bound.

CI installs with these to prove the lower bounds in pyproject.toml are real: ``numpy>=1.26``
becomes ``numpy==1.26.0``.  Extras are included when named on the command line
(``python .ci/lowest_constraints.py test``); a requirement without a lower bound is left free.
"""

from __future__ import annotations

import re
import sys
import tomllib
from pathlib import Path


def lower_bounds(pyproject: Path, extras: list[str]) -> list[str]:
    meta = tomllib.loads(pyproject.read_text())["project"]
    reqs = list(meta["dependencies"])
    for e in extras:
        reqs += meta["optional-dependencies"][e]
    out = []
    for r in reqs:
        m = re.fullmatch(r"\s*([A-Za-z0-9_.\-]+)(\[[^\]]*\])?\s*>=\s*([0-9][0-9.]*)\s*(,.*)?", r)
        if m:
            out.append(f"{m.group(1)}=={m.group(3)}")  # PEP 440: ==2.1 is ==2.1.0
    return out


if __name__ == "__main__":
    root = Path(__file__).resolve().parent.parent
    print("\n".join(lower_bounds(root / "pyproject.toml", sys.argv[1:])))
