"""Geometry, rate and label stated in an export's metadata block, in ligfit units.

Exports often state the specimen's length, cross-section (or diameter, or width and
thickness), the crosshead rate and a label above the data (``Gauge length,18.5,mm``).
:func:`metadata_values` finds them by key (:data:`META_KEYS`, several languages) and
converts them to mm, mm² and mm/s; :func:`geometry_from_values` derives the area.
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping
from typing import Any

from ..core.errors import UnitError
from . import units as U  # noqa: N812
from .channels import norm_name, split_name_unit


def _meta_number(value: str, key_unit: str | None, decimal: str = "."
                 ) -> tuple[float, str | None] | None:
    """``'18.5 mm'``, ``'0,354'`` -> (value, unit); None if not a number."""
    v = U.nfkc(value).strip().strip('"')
    m = re.fullmatch(r"([+-]?(?:\d[\d.,]*|[.,]\d+)(?:[eE][+-]?\d+)?)\s*(\S*)", v)
    if not m:
        return None
    num, unit = m.group(1), m.group(2) or key_unit
    if decimal == ",":
        num = num.replace(".", "").replace(",", ".")
    elif "," in num and "." in num:
        num = num.replace(",", "")
    elif "," in num:  # '0,354' is a decimal comma; '5,000' a thousands separator
        thousands = re.fullmatch(r"[+-]?[1-9]\d{0,2}(,\d{3})+", num)
        num = num.replace(",", "") if thousands else num.replace(",", ".")
    try:
        return float(num), unit
    except ValueError:
        return None


#: metadata keys (compared as :func:`ligfit.io.channels.norm_name` compares names) of each
#: value, in order of preference
META_KEYS: dict[str, tuple[str, ...]] = {
    "length_mm": ("specimen length", "gauge length", "gage length", "length", "grip separation",
                  "extensometer gauge length", "l0", "messlänge", "anfangsmesslänge",
                  "resting length", "länge", "probenlänge", "initial length", "試験片長さ",
                  "標点距離", "つかみ具間距離", "grip distance", "einspannlänge", "длина",
                  "расчетная длина", "расчётная длина", "начальная длина"),
    "area_mm2": ("area", "cross-section", "cross section", "cross sectional area",
                 "cross-sectional area", "csa", "section area",
                 "specimen cross-section", "querschnitt", "querschnittsfläche", "断面積",
                 "площадь", "площадь сечения", "площадь поперечного сечения"),
    "diameter_mm": ("diameter", "outer diameter", "durchmesser", "specimen diameter", "直径",
                    "диаметр"),
    "width_mm": ("width", "breite", "specimen width", "幅", "ширина"),
    "thickness_mm": ("thickness", "dicke", "specimen thickness", "厚さ", "толщина"),
    "crosshead_mm_per_s": ("rate", "rate 1", "speed", "test speed", "crosshead speed",
                           "prüfgeschwindigkeit", "geschwindigkeit", "試験速度"),
    "specimen_label": ("specimen label", "specimen", "probe", "probenname", "specimen id",
                       "試験片名"),
}
#: qualifiers vendors put before a key (``Original Length (mm)``, ``Initial Diameter``,
#: ``Nominal Width``, ``Sample thickness``): a key matches with or without them
_KEY_QUALIFIER = re.compile(r"^(?:original|initial|nominal|specimen|sample|measured|"
                            r"anfangs|ursprüngliche?)\s+")
META_QUANTITY = {"length_mm": "length", "area_mm2": "area", "diameter_mm": "length",
                  "width_mm": "length", "thickness_mm": "length",
                  "crosshead_mm_per_s": "velocity"}


def _meta_value(target: str, value: str, unit: str | None, decimal: str) -> Any:
    """One metadata value for ``target`` in ligfit units, or None when it is not usable.

    A label is the stripped text; a number must be finite and positive, and its unit (the
    value's own, else the key's) a known unit of the target's quantity (a bare number is
    taken in the base unit, except a rate: without a unit it could be a strain rate).
    """
    if target == "specimen_label":
        return value.strip() or None
    parsed = _meta_number(value, unit, decimal)
    if parsed is None or not math.isfinite(parsed[0]) or parsed[0] <= 0:
        return None
    q = META_QUANTITY[target]
    if q == "velocity" and not parsed[1]:
        return None  # a rate without a unit could be a strain rate: not guessed
    try:
        f = U.factor(q, parsed[1] or U.BASE_UNIT[q])
    except UnitError:
        return None
    return parsed[0] * f


def metadata_values(metadata: Mapping[str, str], decimal: str = ".") -> dict[str, Any]:
    """Geometry, rate and label stated in ``metadata``, in ligfit units.

    Parameters
    ----------
    metadata : mapping
        Key -> value as read above the data (keys may carry a unit: ``Length (mm)``).
    decimal : str
        The file's decimal mark (``'.'`` or ``','``).

    Returns
    -------
    dict
        Any of ``length_mm``, ``area_mm2``, ``diameter_mm``, ``width_mm``,
        ``thickness_mm`` (mm, mm²), ``crosshead_mm_per_s`` (mm/s) as floats and
        ``specimen_label`` (str); each entry's source key is in ``"<name>_key"``.  The
        first usable key of the file wins.
    """
    out: dict[str, Any] = {}
    for key, value in metadata.items():
        name, unit = split_name_unit(key)
        n = norm_name(name)
        bare = _KEY_QUALIFIER.sub("", n)
        for target, keys in META_KEYS.items():
            if target in out or (n not in keys and bare not in keys):
                continue
            v = _meta_value(target, value, unit, decimal)
            if v is not None:
                out[target], out[target + "_key"] = v, key
    return out


def geometry_from_values(values: Mapping[str, Any]) -> dict[str, float]:
    """Length (mm) and area (mm²) of :func:`metadata_values`' result, if stated.

    The area is taken as stated, else π d²/4 from a diameter, else width × thickness.
    """
    out: dict[str, float] = {}
    if "length_mm" in values:
        out["length_mm"] = float(values["length_mm"])
    if "area_mm2" in values:
        out["area_mm2"] = float(values["area_mm2"])
    elif "diameter_mm" in values:
        out["area_mm2"] = math.pi * float(values["diameter_mm"]) ** 2 / 4
    elif "width_mm" in values and "thickness_mm" in values:
        out["area_mm2"] = float(values["width_mm"]) * float(values["thickness_mm"])
    return out


#: Header keys of the testing software's own results (Instron Bluehill, ZwickRoell
#: testXpert ...), compared as :func:`ligfit.io.channels.norm_name` compares names, per
#: ligfit property; read by :func:`vendor_results` and checked against ligfit's values
#: (:func:`ligfit.properties.table.vendor_checks`).
VENDOR_KEYS: dict[str, tuple[str, ...]] = {
    "failure_stress_MPa": ("tensile strength", "tensile stress at tensile strength",
                           "tensile stress at maximum load", "tensile stress at max load",
                           "maximum tensile stress", "ultimate tensile strength", "uts",
                           "zugfestigkeit"),
    "failure_force_N": ("maximum load", "max load", "load at tensile strength", "maximum force",
                        "max force", "peak load", "höchstkraft", "fmax"),
    "failure_strain": ("tensile strain at tensile strength", "strain at tensile strength",
                       "tensile strain at maximum load", "tensile strain at max load",
                       "strain at maximum load", "strain at max load",
                       "dehnung bei höchstkraft"),
    "youngs_modulus_MPa": ("modulus", "young's modulus", "youngs modulus", "tensile modulus",
                           "modulus (automatic)", "modulus (automatic young's)",
                           "modulus (chord)", "chord modulus", "elastic modulus",
                           "e-modul", "e modulus"),
}
VENDOR_QUANTITY = {"failure_stress_MPa": "stress", "failure_force_N": "force",
                   "failure_strain": "strain", "youngs_modulus_MPa": "stress"}


def vendor_results(metadata: Mapping[str, str], decimal: str = "."
                   ) -> dict[str, tuple[float, str]]:
    """The testing software's own results in the header (:data:`VENDOR_KEYS`), in ligfit
    units: property -> (value, the header key as written).

    A value whose unit is not one of its quantity's is left out; a bare number is taken in
    ligfit's unit (MPa, N, strain fraction).  The first usable key of the file wins.
    """
    out: dict[str, tuple[float, str]] = {}
    for key, value in metadata.items():
        name, unit = split_name_unit(key)
        if unit is not None and not U.is_unit(unit):
            name, unit = key, None  # 'Modulus (Automatic)': a qualifier, not a unit
        n = norm_name(name)
        for target, keys in VENDOR_KEYS.items():
            if target in out or n not in keys:
                continue
            parsed = _meta_number(value, unit, decimal)
            if parsed is None or not math.isfinite(parsed[0]):
                continue
            q = VENDOR_QUANTITY[target]
            try:
                f = U.factor(q, parsed[1] or U.BASE_UNIT[q])
            except UnitError:
                continue
            out[target] = (parsed[0] * f, key)
    return out
