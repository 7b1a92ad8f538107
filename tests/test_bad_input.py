"""Bad input: exit code 2, one line on stderr naming file/row/field and the fix, no traceback,
no output written, inputs untouched."""

from __future__ import annotations

import hashlib
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from ligfit.core.errors import LigfitError
from ligfit.io import curve_from_raw, read_curve

from .conftest import run_cli

GOOD = "time_s,elongation_mm,force_N\n" + "".join(
    f"{i * 0.1:.1f},{i * 0.05:.3f},{(0 if i < 5 else (i - 5) ** 2 * 3.0) if i < 60 else 10.0}\n"
    for i in range(70))
HEADER = "specimen,file,strain_rate_per_s,length_mm,area_mm2,rupture_site\n"


def make_study(tmp: Path, curve: str | bytes = GOOD, rows: str | None = None,
               header: str = HEADER) -> Path:
    (tmp / "c").mkdir(exist_ok=True)
    p = tmp / "c" / "S1.csv"
    p.write_bytes(curve if isinstance(curve, bytes) else curve.encode())
    (tmp / "c" / "S2.csv").write_text(GOOD)
    sheet = tmp / "sheet.csv"
    sheet.write_text(header + (rows if rows is not None else
                               "S1,c/S1.csv,0.003,30,50,FI\nS2,c/S2.csv,0.03,31,52,TI\n"))
    return sheet


def digest(folder: Path) -> dict[str, str]:
    return {str(p): hashlib.sha256(p.read_bytes()).hexdigest() for p in folder.rglob("*")
            if p.is_file()}


CASES = {
    "missing curve file": (dict(rows="S1,c/nope.csv,0.003,30,50,FI\n"), "nope.csv",
                           "does not exist"),
    "empty curve file": (dict(curve=""), "S1.csv", "empty"),
    "binary garbage": (dict(curve=bytes(range(256)) * 8), "S1.csv", "binary"),
    "no force column": (dict(curve="a,b,c\n" + "1,2,3\n" * 20), "S1.csv", "no force"),
    "non-numeric cell": (dict(curve=GOOD.replace("\n3.0,1.500,", "\n3.0,abc,", 1)), "line 32",
                         "not a number"),
    "stray text row": (dict(curve=GOOD.replace("\n3.0,", "\n3.0,abc,", 1)), "line 32",
                       "not a number"),
    "all NaN": (dict(curve="time_s,elongation_mm,force_N\n" + "nan,nan,nan\n" * 20), "S1.csv",
                "missing"),
    "infinite value": (dict(curve=GOOD.replace("\n3.0,1.500,", "\n3.0,inf,", 1)), "S1.csv",
                       "infinite"),
    "too few points": (dict(curve="time_s,elongation_mm,force_N\n" + "1,2,3\n" * 5), "S1.csv",
                       "at least"),
    "duplicate ids": (dict(rows="S1,c/S1.csv,0.003,30,50,FI\nS1,c/S2.csv,0.03,31,52,TI\n"),
                      "row 3", "more than once"),
    "zero area": (dict(rows="S1,c/S1.csv,0.003,30,0,FI\n"), "area_mm2", "positive"),
    "negative length": (dict(rows="S1,c/S1.csv,0.003,-30,50,FI\n"), "length_mm", "positive"),
    "zero rate": (dict(rows="S1,c/S1.csv,0,30,50,FI\n"), "strain_rate_per_s", "positive"),
    "non-numeric area": (dict(rows="S1,c/S1.csv,0.003,30,big,FI\n"), "area_mm2", "number"),
    "missing column": (dict(header="specimen,file,strain_rate_per_s,length_mm,rupture_site\n",
                            rows="S1,c/S1.csv,0.003,30,FI\n"), "area_mm2", "missing"),
    "blank group": (dict(header=HEADER.replace("\n", ",group\n"),
                         rows="S1,c/S1.csv,0.003,30,50,FI,a\nS2,c/S2.csv,0.03,31,52,TI,\n"),
                    "row 3, column group", "empty group cell"),
    "unknown unit": (dict(curve="Time (s),Extension (mm),Load (stone)\n" + "1,2,3\n" * 20),
                     "stone", "unit"),
}


@pytest.mark.parametrize("case", list(CASES))
def test_bad_input_gives_one_line_exit_2_and_writes_nothing(case, tmp_path):
    kwargs, must_name, must_say = CASES[case]
    sheet = make_study(tmp_path, **kwargs)
    before = digest(tmp_path)
    out = tmp_path / "out"
    for args in (["properties", str(sheet), "--out", str(out / "p.csv")],
                 ["analyze", str(sheet), "--out", str(out), "--quiet"]):
        code, stdout, stderr = run_cli(*args)
        lines = [ln for ln in stderr.strip().splitlines() if ln.strip()]
        assert code == 2, (case, stderr)
        assert len(lines) == 1, (case, stderr)
        assert "Traceback" not in stderr
        assert must_name in lines[0] and must_say in lines[0], lines[0]
        assert ";" in lines[0]  # "what is wrong; how to fix"
        assert not out.exists()
    assert digest(tmp_path) == before  # inputs never modified


def test_missing_study_and_unknown_model_and_bad_fit_file(tmp_path):
    code, _, err = run_cli("analyze", str(tmp_path / "none.csv"))
    assert code == 2 and "does not exist" in err
    sheet = make_study(tmp_path)
    code, _, err = run_cli("fit", str(sheet), "--model", "devita-slaugter", "--out",
                           str(tmp_path / "f.json"))
    assert code == 2 and "did you mean 'devita-slaughter'" in err
    bad = tmp_path / "bad.json"
    bad.write_text("{not json")
    code, _, err = run_cli("predict", str(bad), "--strain-rate", "0.1")
    assert code == 2 and "bad.json" in err and "not valid JSON" in err
    code, _, err = run_cli("stats", str(sheet), "--group-by", "nope", "--out", str(tmp_path / "s"))
    assert code == 2 and "'nope'" in err and not (tmp_path / "s").exists()


@settings(max_examples=80, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(data=st.binary(max_size=600))
def test_arbitrary_bytes_raise_only_ligfit_errors(tmp_path, data):
    p = tmp_path / "x.csv"
    p.write_bytes(data)
    try:
        curve_from_raw(read_curve(p), 30, 50)
    except LigfitError:
        pass
