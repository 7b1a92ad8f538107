"""Unit parsing and conversion to ligfit's base units (N, mm, s, MPa, mm²).

Unit strings are matched after normalisation: Unicode NFKC (full-width and
half-width forms, ``㎜``, ``mm²`` -> ``mm2``, micro sign U+00B5 -> Greek mu U+03BC),
brackets, quotes and spaces removed.  One grammar reads every SI unit, written with its
exact case: an SI prefix (``G M k h da d c m µ/μ/u n``) times a base unit (``N``,
``m``, ``Pa``, ``s``, ``m2``/``m^2``), so ``mN``, ``kN``, ``daN``, ``µm``, ``um``,
``nm``, ``mm``, ``kPa``, ``MPa``, ``GPa``, ``ms`` and ``mm2`` each get their factor
from the prefix (squared for an area), wherever the unit is written (a name suffix
``force_mN``, brackets ``Load (mN)``, ``in mN``, a unit row).  Spellings not in SI
case (``KN``, ``MPA``, ``mpa``, ``MM``) and the non-SI units (lbf, kgf, in, psi, %,
min, mm/min ...) are matched case-insensitively from a table, except where an SI
prefix differs only in case (``MN`` = meganewton, ``mN`` = millinewton): those are
refused when the case is ambiguous (``mn``).  Unknown
units raise :class:`~ligfit.core.errors.UnitError` naming the unit and listing the ones
ligfit knows.
"""

from __future__ import annotations

import re
import unicodedata

from ..core.errors import UnitError

# quantity -> {normalised unit: factor to the base unit}
_FACTORS: dict[str, dict[str, float]] = {
    "force": {
        "n": 1.0, "newton": 1.0, "newtons": 1.0, "kn": 1000.0, "dan": 10.0,
        "lbf": 4.4482216152605, "lb": 4.4482216152605, "lbs": 4.4482216152605,
        "kgf": 9.80665, "gf": 9.80665e-3, "kp": 9.80665,
        "н": 1.0, "кн": 1000.0,  # Cyrillic (мН and МН differ in case: _CASED)
    },
    "length": {
        "mm": 1.0, "m": 1000.0, "cm": 10.0, "\u03bcm": 1e-3, "um": 1e-3, "in": 25.4,
        "inch": 25.4, "inches": 25.4, "ft": 304.8, "мм": 1.0, "м": 1000.0, "см": 10.0,
        "мкм": 1e-3,
    },
    "time": {
        "s": 1.0, "sec": 1.0, "secs": 1.0, "second": 1.0, "seconds": 1.0, "ms": 1e-3,
        "msec": 1e-3, "min": 60.0, "h": 3600.0, "hr": 3600.0, "秒": 1.0, "d": 86400.0,
        "分": 60.0, "с": 1.0, "сек": 1.0, "мин": 60.0, "мс": 1e-3,
    },
    "strain": {
        "": 1.0, "mm/mm": 1.0, "m/m": 1.0, "in/in": 1.0, "-": 1.0, "1": 1.0, "%": 0.01,
        "percent": 0.01,
        # a stretch L/L0 (read as strain = stretch - 1 by the reader, with a note)
        "stretch": 1.0, "l/l0": 1.0, "\u03bb": 1.0, "lambda": 1.0, "stretchratio": 1.0,
    },
    "stress": {
        "mpa": 1.0, "n/mm2": 1.0, "n/mm^2": 1.0, "kpa": 1e-3, "pa": 1e-6,
        "gpa": 1000.0, "psi": 6.894757293168e-3, "ksi": 6.894757293168, "мпа": 1.0,
        "кпа": 1e-3, "гпа": 1000.0, "па": 1e-6, "н/мм2": 1.0,
    },
    "area": {
        "mm2": 1.0, "mm^2": 1.0, "cm2": 100.0, "cm^2": 100.0, "m2": 1e6, "m^2": 1e6,
        "in2": 645.16, "in^2": 645.16,
    },
    "velocity": {
        "mm/s": 1.0, "mm/min": 1 / 60, "mm/h": 1 / 3600, "m/s": 1000.0, "m/min": 1000 / 60,
        "cm/min": 10 / 60, "in/min": 25.4 / 60, "in/s": 25.4, "μm/s": 1e-3,
    },
}
# units whose SI prefix differs only in case: matched exactly (after NFKC)
_CASED: dict[str, dict[str, float]] = {
    "force": {"MN": 1e6, "mN": 1e-3, "Mn": float("nan"), "МН": 1e6, "мН": 1e-3},
}

#: SI prefixes, exactly as written (``u`` for micro, as ASCII exports write it).
SI_PREFIX = {"G": 9, "M": 6, "k": 3, "h": 2, "da": 1, "d": -1, "c": -2, "m": -3,
             "\u03bc": -6, "u": -6, "n": -9}  # powers of ten
#: Base units of the grammar: quantity, factor of the unprefixed unit to ligfit's base
#: unit, and the power the prefix is raised to (2 for an area: mm² = (1e-3 m)²).
SI_BASE = {"N": ("force", 1.0, 1), "m": ("length", 1000.0, 1), "Pa": ("stress", 1e-6, 1),
           "s": ("time", 1.0, 1), "m2": ("area", 1e6, 2), "m^2": ("area", 1e6, 2)}
_SI_UNIT = re.compile("^(?P<prefix>" + "|".join(sorted(map(re.escape, SI_PREFIX), key=len,
                                                          reverse=True))
                      + ")?(?P<base>" + "|".join(sorted(map(re.escape, SI_BASE), key=len,
                                                        reverse=True)) + ")$")


def si_unit(unit: str) -> tuple[str, float] | None:
    """``(quantity, factor to ligfit's base unit)`` of an SI unit written with its exact
    case (``mN`` -> ``("force", 1e-3)``, ``µm`` -> ``("length", 1e-3)``, ``kPa`` ->
    ``("stress", 1e-3)``); None when ``unit`` is not prefix × base unit."""
    m = _SI_UNIT.match(_strip(unit))
    if m is None:
        return None
    quantity, f, power = SI_BASE[m.group("base")]
    return quantity, f * 10.0 ** (SI_PREFIX.get(m.group("prefix") or "", 0) * power)


#: Strain "units" that say the column is a stretch L/L0 (strain = stretch - 1).
STRETCH_UNITS = frozenset({"stretch", "l/l0", "\u03bb", "lambda", "stretchratio"})


def is_stretch_unit(unit: str) -> bool:
    """True when ``unit`` says a column holds a stretch L/L0, not a strain."""
    return normalise_unit(unit) in STRETCH_UNITS


BASE_UNIT = {"force": "N", "length": "mm", "time": "s", "strain": "", "stress": "MPa",
             "area": "mm²", "velocity": "mm/s"}


def nfkc(text: str) -> str:
    """Unicode NFKC: half-width katakana and full-width letters to their standard forms."""
    return unicodedata.normalize("NFKC", text)


def _strip(text: str) -> str:
    t = nfkc(text).strip().strip("\"'").strip()
    t = re.sub(r"^[\(\[\{<]\s*|\s*[\)\]\}>]$", "", t)
    return t.replace(" ", "")


def normalise_unit(text: str) -> str:
    """Return ``text`` after NFKC, case-folded, with brackets, quotes and spaces removed."""
    return _strip(text).casefold()


def _lookup(quantity: str, unit: str) -> float | None:
    exact = _strip(unit)
    si = si_unit(exact)
    if si is not None:
        return si[1] if si[0] == quantity else None
    cased = _CASED.get(quantity, {})
    if exact in cased:
        v = cased[exact]
        return None if v != v else v  # NaN marks an ambiguous spelling
    folded = exact.casefold()
    if any(k.casefold() == folded for k in cased):
        return None
    return _FACTORS[quantity].get(folded)


def known_units(quantity: str) -> list[str]:
    """The unit spellings ligfit knows for ``quantity`` (normalised forms)."""
    return sorted([k for k in _FACTORS[quantity] if k]
                  + [k for k, v in _CASED.get(quantity, {}).items() if v == v])


def factor(quantity: str, unit: str) -> float:
    """Factor that converts a value in ``unit`` to ligfit's base unit of ``quantity``.

    Raises
    ------
    UnitError
        If the unit is not known for that quantity.
    """
    f = _lookup(quantity, unit)
    if f is not None:
        return f
    known = ", ".join(known_units(quantity))
    if any(k.casefold() == _strip(unit).casefold() for k in _CASED.get(quantity, {})):
        raise UnitError(f"unit '{unit}' is ambiguous (SI prefixes differ in case: MN is "
                        f"meganewton, mN millinewton); write it with the right case")
    raise UnitError(
        f"unit '{unit}' is not a known {quantity} unit; use one of {known} "
        f"(or set the unit explicitly in the study manifest)"
    )


def knows(quantity: str, unit: str) -> bool:
    """True if ``unit`` is a known unit of ``quantity`` (no exception, unlike :func:`factor`)."""
    return _lookup(quantity, unit) is not None


def is_unit(text: str) -> bool:
    """True if ``text`` looks like a unit of any quantity (used to spot unit rows)."""
    if normalise_unit(text) == "":
        return False
    return any(_lookup(q, text) is not None for q in _FACTORS)
