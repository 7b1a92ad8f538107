"""FIT.json declared once (ligfit.io.fitschema): the writer, the reader's checks and the
JSON Schema come from one declaration, so a value ligfit writes is one it reads.

The fits are of the SYNTHETIC tiny study (tests/tiny_study.py); the JSON Schema is checked
with the reference implementation ``jsonschema`` (an independent validator).
"""

from __future__ import annotations

import copy
import json
import math
import re
from dataclasses import fields
from pathlib import Path

import pytest

from ligfit.core.fields import Field
from ligfit.fitting import FitParameter, FitResult
from ligfit.fitting.uncertainty import interval_scale
from ligfit.io.fitfile import FORMAT_VERSION, check_fit
from ligfit.io.fitschema import (
    CURVE_FIELDS,
    GOODNESS_FIELDS,
    PARAMETER_FIELDS,
    SCALES,
    SETTINGS_FIELDS,
    fit_json_schema,
)
from ligfit.models import REGISTRY

from .conftest import run_cli
from .tiny_study import write_tiny_study

jsonschema = pytest.importorskip("jsonschema")


@pytest.fixture(scope="module")
def qlv_fit(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A QLV fit of the SYNTHETIC tiny study, written by ``ligfit fit``."""
    d = tmp_path_factory.mktemp("qlv")
    study = write_tiny_study(d, n=30)
    out = d / "FIT.json"
    code, _, err = run_cli("fit", str(study), "--model", "qlv", "--starts", "1", "--out",
                           str(out), "--quiet")
    assert code == 0, err
    return out


def test_a_qlv_fit_is_read_back_and_predicts(qlv_fit: Path, tmp_path: Path) -> None:
    """QLV's g1, g2 lie in [0, 1): their intervals are on the logit scale, which the reader
    refused before ("must be 'linear' or 'log'")."""
    d = json.loads(qlv_fit.read_text())
    assert {p["scale"] for p in d["parameters"].values()} >= {"logit"}
    res = FitResult.from_json(qlv_fit)
    assert res.model.name == "qlv"
    for name, p in d["parameters"].items():
        assert res.parameters[name].value == p["value"]
        assert res.parameters[name].scale == p["scale"]
    code, out, err = run_cli("predict", str(qlv_fit), "--strain-rate", "0.05", "--points",
                             "11", "--quiet")
    assert code == 0, err
    assert len(out.strip().splitlines()) == 12  # a header and 11 samples


def test_the_writer_writes_exactly_the_declared_parameter_fields() -> None:
    declared = [f.name for f in PARAMETER_FIELDS]
    assert {f.name for f in fields(FitParameter)} == set(declared)
    p = FitParameter(value=1.0, stderr=0.1, ci95=[0.8, 1.2], unit="MPa")
    assert list(p.to_dict()) == declared


def test_every_scale_a_registered_model_gives_is_declared() -> None:
    """A model added later joins here: its parameters' interval scales must be readable."""
    scales = {interval_scale(q) for m in REGISTRY.values() for q in m.parameter_table}
    assert scales <= set(SCALES)
    assert "logit" in scales  # QLV's weights in [0, 1)


def test_the_writer_refuses_what_the_reader_would(qlv_fit: Path) -> None:
    res = FitResult.from_json(qlv_fit)
    bad = FitResult(**{**{f.name: getattr(res, f.name) for f in fields(FitResult)},
                       "parameters": {**res.parameters, "g1": FitParameter(
                           value=0.2, stderr=-1.0, ci95=[0.1, 0.3], unit="")}})
    from ligfit.core.errors import FitError

    with pytest.raises(FitError, match=r"parameters\.g1\.stderr must not be negative"):
        bad.to_json()


def _schema() -> dict:
    return fit_json_schema(sorted(REGISTRY), FORMAT_VERSION)


def test_the_schema_is_valid_and_holds_a_fit_ligfit_wrote(qlv_fit: Path) -> None:
    schema = _schema()
    jsonschema.Draft202012Validator.check_schema(schema)
    jsonschema.validate(json.loads(qlv_fit.read_text()), schema)


def _bad_values(f: Field) -> list[object]:
    """Values its declaration excludes, derived from the declaration itself."""
    out: list[object] = [{"a": 1}] if f.kind != "flag" else ["yes"]
    if f.kind == "choice":
        out.append("cubic")
    if f.kind in ("number", "whole"):
        out.append("1")
        if f.low != -math.inf:
            out.append(f.low if f.low_open else f.low - 1)
        if f.high != math.inf:
            out.append(f.high * 2 + 1)
    if f.kind == "interval":
        out.append([1.0])
    return out


SECTIONS = [(f, lambda d, f=f, v=None: d["parameters"]["g1"].__setitem__(f.name, v),
             f"parameters.g1.{f.name}") for f in PARAMETER_FIELDS]
SECTIONS += [(f, lambda d, f=f, v=None: d["goodness"].__setitem__(f.name, v),
              f"goodness.{f.name}") for f in GOODNESS_FIELDS]
SECTIONS += [(f, lambda d, f=f, v=None: d["curves"][0].__setitem__(f.name, v),
              f"curves[0].{f.name}") for f in CURVE_FIELDS]
SECTIONS += [(f, lambda d, f=f, v=None: d["settings"].__setitem__(f.name, v),
              f"settings.{f.name}") for f in SETTINGS_FIELDS if f.name != "origin"]


@pytest.mark.parametrize(("f", "put", "where"), SECTIONS, ids=[s[2] for s in SECTIONS])
def test_reader_and_schema_refuse_the_same_values(qlv_fit: Path, f: Field, put, where: str
                                                  ) -> None:
    """For every declared field, each value outside its declaration is refused by the reader
    (naming the field) and by the generated schema (jsonschema)."""
    good = json.loads(qlv_fit.read_text())
    validator = jsonschema.Draft202012Validator(_schema())
    for v in _bad_values(f):
        d = copy.deepcopy(good)
        put(d, v=v)
        with pytest.raises(ValueError, match=re.escape(where)):
            check_fit(d)
        assert not validator.is_valid(d), (where, v)


def test_ligfit_docs_schema_fit_prints_the_declaration() -> None:
    code, out, err = run_cli("docs", "--schema", "fit")
    assert code == 0, err
    assert json.loads(out) == _schema()


# --- the overrides file: declared once (ligfit.io.sheet.OVERRIDE_FIELDS) ---------------------

def test_the_review_page_writes_the_declared_override_columns(tmp_path: Path) -> None:
    """The review page's download (JavaScript) takes its header from the declaration."""
    from ligfit.io.sheet import OVERRIDE_COLUMNS, OVERRIDE_FIELDS

    assert OVERRIDE_COLUMNS == tuple(f.name for f in OVERRIDE_FIELDS)
    study = write_tiny_study(tmp_path, n=20)
    code, _, err = run_cli("review", str(study), "--out", str(tmp_path / "rev"), "--quiet")
    assert code == 0, err
    html = (tmp_path / "rev" / "review.html").read_text()
    m = re.search(r"const COLUMNS = (\[[^\]]*\]);", html)
    assert m and tuple(json.loads(m.group(1))) == OVERRIDE_COLUMNS


def _override_rows(text: str) -> list[dict[str, object]]:
    import csv
    import io

    out = []
    for r in csv.DictReader(io.StringIO(text)):
        out.append({k: (float(v) if k.endswith("_mm") else v) for k, v in r.items() if v})
    return out


@pytest.mark.parametrize(("cell", "ok"), [("1.5", True), ("-2", True), ("20000", False),
                                          ("-1e5", False)])
def test_reader_and_schema_agree_on_an_override_cell(tmp_path: Path, cell: str, ok: bool
                                                     ) -> None:
    from ligfit.io.sheet import overrides_schema, read_overrides

    text = f"specimen,zero_mm\nS1,{cell}\n"
    p = tmp_path / "overrides.csv"
    p.write_text(text)
    validator = jsonschema.Draft202012Validator(overrides_schema())
    assert all(validator.is_valid(r) for r in _override_rows(text)) == ok
    if ok:
        assert read_overrides(p)["S1"][1]["zero_mm"] == float(cell)
    else:
        with pytest.raises(ValueError, match=r"row 2, column zero_mm: zero_mm must be within "
                                             r"\[-10000, 10000\]"):
            read_overrides(p)


# --- ligfit-outputs.json: declared once (ligfit.output.folder.OUTPUTS_FIELDS) ----------------

def test_outputs_record_written_read_and_schema_agree(tmp_path: Path) -> None:
    from ligfit.output.folder import outputs_schema, read_manifest

    study = write_tiny_study(tmp_path, n=20)
    table = tmp_path / "props.csv"
    assert run_cli("properties", str(study), "--out", str(table), "--quiet")[0] == 0
    out = tmp_path / "st"
    code, _, err = run_cli("stats", str(table), "--group-by", "strain_rate_per_s",
                           "--no-figures", "--no-xlsx", "--out", str(out), "--quiet")
    assert code == 0, err
    rec = json.loads((out / "ligfit-outputs.json").read_text())
    validator = jsonschema.Draft202012Validator(outputs_schema())
    assert validator.is_valid(rec)
    assert read_manifest(out)["files"] == rec["files"]
    code, text, _ = run_cli("docs", "--schema", "outputs")
    assert code == 0 and json.loads(text) == outputs_schema()
    for bad in ({"time": 5}, {"command": "ligfit stats"}, {"settings": []},
                {"ligfit_version": None}):
        (out / "ligfit-outputs.json").write_text(json.dumps({**rec, **bad}))
        assert read_manifest(out) == {}, bad
        assert not validator.is_valid({**rec, **bad}), bad
