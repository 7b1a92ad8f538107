"""Hypothesis fuzzing of every reader: any text in any layout raises only ligfit errors."""

from __future__ import annotations

import warnings

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from ligfit.core.errors import LigfitError
from ligfit.io import READERS, curve_from_raw, inspect, read_curve

from .conftest import FIXTURES

MARKERS = ["Text Inputs : Specimen label,\"x\"", "Specimen properties : Length,\"18.5\",mm",
           "Bluehill Universal", "testXpert", "MTS793|MPT|DEU|1|2|,|.|:|", "Datenerfassung",
           "Maschine;Instron 8800", "Trapezium", "Tinius Olsen Horizon", "Bediener Information"]
WORDS = ["Time", "Extension", "Load", "Kraft", "Sollwert", "ｽﾄﾛｰｸ", "試験力", "(mm)", "(N)",
         "kN", "MN", "mn", "µm", "d", "s", "[mm]", "Maschine [mm]", "Clip-Gauge [mm]",
         "Tensile strain (Extension)", "Durchmesser :", "Länge :", "nan", "inf", "-", ""]
cell = st.one_of(st.floats(allow_nan=True, allow_infinity=True).map(repr),
                 st.integers(-10**6, 10**6).map(str), st.sampled_from(WORDS),
                 st.text(max_size=6))
row = st.lists(cell, min_size=1, max_size=6)
FILES = sorted(p.name for p in FIXTURES.iterdir() if p.is_file() and p.suffix in {".csv", ".txt"})
FILES += sorted(f"long_tail/{p.name}" for p in (FIXTURES / "long_tail").iterdir())


def _read_all(p, fmt):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            raw = read_curve(p, fmt)
            curve_from_raw(raw, 30, 50)
            curve_from_raw(raw, sign={"force": "flip"})
            inspect(p, fmt).text()
        except LigfitError:
            pass


@pytest.mark.slow
@pytest.mark.parametrize("fmt", list(READERS))
@settings(max_examples=30, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
@given(head=st.lists(st.sampled_from(MARKERS), max_size=3), rows=st.lists(row, max_size=25),
       delim=st.sampled_from([",", ";", "\t", " ", "|"]), encoding=st.sampled_from(
           ["utf-8", "shift_jis", "cp1252", "utf-8-sig"]))
def test_generated_exports_raise_only_ligfit_errors(tmp_path, fmt, head, rows, delim, encoding):
    text = "\n".join(head + [delim.join(r) for r in rows])
    p = tmp_path / "x.txt"
    p.write_bytes(text.encode(encoding, errors="replace"))
    _read_all(p, fmt)


@pytest.mark.parametrize("name", FILES)
@settings(max_examples=20, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
@given(data=st.data())
def test_damaged_fixture_files_raise_only_ligfit_errors(tmp_path, name, data):
    raw = bytearray((FIXTURES / name).read_bytes())
    for _ in range(data.draw(st.integers(1, 4))):
        i = data.draw(st.integers(0, len(raw)))
        j = data.draw(st.integers(i, min(len(raw), i + 200)))
        raw[i:j] = data.draw(st.binary(max_size=20))
    p = tmp_path / name.replace("/", "_")
    p.write_bytes(bytes(raw))
    _read_all(p, None)


num = st.one_of(st.floats(-1e6, 1e6, allow_nan=False).map(lambda v: f"{v:.6g}"),
                st.sampled_from(["nan", "", "-", "inf", "1,5", "-.5", "1e400"]))


@pytest.mark.parametrize("fmt", list(READERS))
@settings(max_examples=30, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
@given(names=st.lists(st.sampled_from(WORDS), min_size=2, max_size=5), data=st.data(),
       delim=st.sampled_from([",", ";", "\t"]), head=st.lists(st.sampled_from(MARKERS),
                                                               max_size=2))
def test_named_numeric_tables_raise_only_ligfit_errors(tmp_path, fmt, names, data, delim, head):
    n = data.draw(st.integers(0, 40))
    body = [[data.draw(num) for _ in names] for _ in range(n)]
    units = data.draw(st.lists(st.sampled_from(WORDS), min_size=len(names), max_size=len(names)))
    lines = head + [delim.join(names)] + ([delim.join(units)] if data.draw(st.booleans())
                                          else []) + [delim.join(r) for r in body]
    p = tmp_path / "x.csv"
    p.write_text("\n".join(lines), encoding="utf-8")
    _read_all(p, fmt)
