"""Every unit in the table survives NFKC; SI prefixes that differ only in case stay apart."""

from __future__ import annotations

import unicodedata

import pytest

from ligfit.core.errors import UnitError
from ligfit.io import units as U  # noqa: N812
from ligfit.io.readers import split_name_unit

ALL = [(q, u) for q, table in U._FACTORS.items() for u in table if u] + \
      [(q, u) for q, table in U._CASED.items() for u, v in table.items() if v == v]


def fullwidth(s: str) -> str:
    """ASCII -> full-width forms (as some Japanese exports write them); NFKC undoes it."""
    return "".join(chr(ord(c) + 0xFEE0) if "!" <= c <= "~" else c for c in s)


@pytest.mark.parametrize("q, unit", ALL)
def test_unit_round_trips_through_nfkc_fullwidth_brackets_and_case(q, unit):
    f = U.factor(q, unit)
    assert U.factor(q, unicodedata.normalize("NFKC", unit)) == f
    assert U.factor(q, fullwidth(unit)) == f
    assert U.factor(q, f"({unit})") == f and U.factor(q, f"[ {unit} ]") == f
    if unit not in U._CASED.get(q, {}):
        assert U.factor(q, unit.upper()) == f
    assert U.is_unit(unit)


@pytest.mark.parametrize("spelling", ["µm", "μm", "㎛", "um"])  # U+00B5, U+03BC, U+339B
def test_micrometre_in_every_spelling(spelling):
    assert U.factor("length", spelling) == pytest.approx(1e-3)


def test_meganewton_and_millinewton_are_not_confused():
    assert U.factor("force", "MN") == 1e6
    assert U.factor("force", "mN") == 1e-3
    assert U.factor("force", "ｍＮ") == 1e-3  # full-width mN
    assert U.factor("force", "kN") == U.factor("force", "KN") == 1000
    assert U.factor("force", "lbf") == pytest.approx(0.45359237 * 9.80665)  # lb x g_n
    with pytest.raises(UnitError, match="ambiguous"):
        U.factor("force", "mn")


@pytest.mark.parametrize("name, expected", [
    ("Load (kN)", ("Load", "kN")), ("Extension [mm]", ("Extension", "mm")),
    ("Kraft in N", ("Kraft", "N")), ("Tensile strain (Extension)",
                                      ("Tensile strain (Extension)", None)),
    ("Load (stone)", ("Load", "stone")), ("ｽﾄﾛｰｸ (mm)", ("ストローク", "mm")),
])
def test_name_unit_split_keeps_channel_qualifiers(name, expected):
    assert split_name_unit(name) == expected


def test_bracketed_non_unit_is_a_qualifier_when_a_unit_row_exists():
    assert split_name_unit("Strain (Clip)", "(mm/mm)") == ("Strain (Clip)", None)
    assert split_name_unit("Strain (Clip)") == ("Strain", "Clip")  # no unit row: say it
