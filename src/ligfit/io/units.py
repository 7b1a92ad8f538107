"""Unit parsing and conversion to ligfit's base units (N, mm, s, MPa, mm²).

Unit strings are matched after normalisation (case-folded, brackets and spaces
removed, ``µ``/``μ`` unified).  Unknown units raise :class:`~ligfit.errors.UnitError`
naming the unit and listing the ones ligfit knows.
"""

from __future__ import annotations

import re

from ..errors import UnitError

# quantity -> {normalised unit: factor to the base unit}
_FACTORS: dict[str, dict[str, float]] = {
    "force": {
        "n": 1.0, "newton": 1.0, "newtons": 1.0, "kn": 1000.0, "mn": 1e-3, "dan": 10.0,
        "lbf": 4.4482216152605, "lb": 4.4482216152605, "lbs": 4.4482216152605,
        "kgf": 9.80665, "gf": 9.80665e-3, "kp": 9.80665,
    },
    "length": {
        "mm": 1.0, "m": 1000.0, "cm": 10.0, "µm": 1e-3, "um": 1e-3, "in": 25.4,
        "inch": 25.4, "inches": 25.4, "ft": 304.8,
    },
    "time": {
        "s": 1.0, "sec": 1.0, "secs": 1.0, "second": 1.0, "seconds": 1.0, "ms": 1e-3,
        "msec": 1e-3, "min": 60.0, "h": 3600.0, "hr": 3600.0, "秒": 1.0,
    },
    "strain": {
        "": 1.0, "mm/mm": 1.0, "m/m": 1.0, "in/in": 1.0, "-": 1.0, "1": 1.0, "%": 0.01,
        "percent": 0.01,
    },
    "stress": {
        "mpa": 1.0, "n/mm2": 1.0, "n/mm^2": 1.0, "n/mm²": 1.0, "kpa": 1e-3, "pa": 1e-6,
        "gpa": 1000.0, "psi": 6.894757293168e-3, "ksi": 6.894757293168,
    },
    "area": {
        "mm2": 1.0, "mm^2": 1.0, "mm²": 1.0, "cm2": 100.0, "cm^2": 100.0, "cm²": 100.0,
        "m2": 1e6, "m^2": 1e6, "m²": 1e6, "in2": 645.16, "in^2": 645.16, "in²": 645.16,
    },
}

BASE_UNIT = {"force": "N", "length": "mm", "time": "s", "strain": "", "stress": "MPa",
             "area": "mm²"}


def normalise_unit(text: str) -> str:
    """Return ``text`` case-folded with brackets, quotes and spaces removed."""
    t = text.strip().strip("\"'").strip()
    t = re.sub(r"^[\(\[\{<]\s*|\s*[\)\]\}>]$", "", t)
    t = t.replace("μ", "µ").replace(" ", "").casefold()
    return t


def factor(quantity: str, unit: str) -> float:
    """Factor that converts a value in ``unit`` to ligfit's base unit of ``quantity``.

    Raises
    ------
    UnitError
        If the unit is not known for that quantity.
    """
    u = normalise_unit(unit)
    table = _FACTORS[quantity]
    if u in table:
        return table[u]
    known = ", ".join(sorted(k for k in table if k))
    raise UnitError(
        f"unit '{unit}' is not a known {quantity} unit; use one of {known} "
        f"(or set the unit explicitly in the study manifest)"
    )


def is_unit(text: str) -> bool:
    """True if ``text`` looks like a unit of any quantity (used to spot unit rows)."""
    u = normalise_unit(text)
    if u == "":
        return False
    return any(u in table for table in _FACTORS.values())
