"""Hand-edited FIT.json files: each loads into the typed record, or is refused with one
InputFileError naming the file and the field (exit 2), never another exception.

The base file is tests/fixtures/fit-json/fit-0.1-tiny.json (written by ligfit 0.1.x, a
SYNTHETIC study); each test edits one field of its ``settings``.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from ligfit.cli import main
from ligfit.core.errors import InputFileError
from ligfit.core.settings import Origin
from ligfit.fitting import FitResult

BASE = Path(__file__).parent / "fixtures" / "fit-json" / "fit-0.1-tiny.json"


def _edited(tmp_path: Path, **settings: object) -> Path:
    d = json.loads(BASE.read_text())
    d["settings"].update(settings)
    p = tmp_path / "edited.json"
    p.write_text(json.dumps(d))
    return p


@pytest.mark.parametrize("origin", ["bogus", "preload:0", "preload:x", "preload"])
def test_a_settings_origin_that_is_no_origin_is_refused_naming_settings_origin(tmp_path,
                                                                              origin):
    p = _edited(tmp_path, origin=origin)
    with pytest.raises(InputFileError) as exc:
        FitResult.from_json(p)
    assert exc.value.where == "settings.origin"
    assert str(p) in str(exc.value) and repr(origin) in str(exc.value)


def test_ligfit_predict_names_the_file_and_settings_origin_for_a_bad_origin(tmp_path,
                                                                           capsys):
    p = _edited(tmp_path, origin="bogus")
    assert main(["predict", str(p), "--strain-rate", "0.01", "--points", "5"]) == 2
    err = capsys.readouterr().err
    assert f"{p}, settings.origin:" in err and "internal error" not in err


@pytest.mark.parametrize("origin, parsed", [("preload:2", Origin("preload", 2.0)),
                                            ("fit", Origin("fit")),
                                            (" recorded ", Origin("recorded"))])
def test_a_settings_origin_ligfit_writes_still_loads(tmp_path, origin, parsed):
    assert FitResult.from_json(_edited(tmp_path, origin=origin)).settings.origin == parsed


@pytest.mark.parametrize("options", [[1], "auto", 3])
def test_settings_options_that_are_no_mapping_are_refused_with_one_message(tmp_path,
                                                                          options):
    p = _edited(tmp_path, options=options)
    with pytest.raises(InputFileError) as exc:
        FitResult.from_json(p)
    msg = str(exc.value)
    assert exc.value.where == "settings.options"
    # the file and the field are named once, not a message nested inside another
    assert msg.count(str(p)) == 1 and msg.count("give a FIT.json written by") == 1
    assert "must be a mapping (JSON object)" in msg


def _older_options() -> dict[str, object]:
    """The options a run records, without the keys a later ligfit may have added."""
    from ligfit.core.settings import FitSettings

    opts = FitSettings().to_dict()
    for k in ("band", "per_specimen"):
        del opts[k]
    return opts


@pytest.mark.parametrize("change", [
    {"population": False},
    {"fixed": {"beta": 2.0}},
    {"weights": {"S1": 1.0, "S2": 2.0}},
    {"something_a_newer_ligfit_writes": {"a": 1}},
    {"options": "older"},
], ids=["population-false", "fixed-as-mapping", "weights-as-mapping", "unknown-key",
        "options-of-an-older-run"])
def test_a_hand_edit_of_a_setting_the_model_does_not_use_loads_and_predicts_the_same(
        tmp_path, change):
    if change.get("options") == "older":
        change = {"options": _older_options()}
    base = FitResult.from_json(BASE).predict(0.01, 0.2, n=21)
    res = FitResult.from_json(_edited(tmp_path, **change))
    sim = res.predict(0.01, 0.2, n=21)
    # the fitted parameters and the reference geometry alone give the force
    assert sim.force_N.tolist() == pytest.approx(base.force_N.tolist(), rel=1e-12)


@pytest.mark.parametrize("key", ["max_strain", "mode", "origin", "rate_definition",
                                 "rate_option", "weights", "fixed", "optimizer", "intervals",
                                 "strain_measure", "samples", "data"])
def test_a_fit_json_without_an_optional_setting_loads(tmp_path, key):
    d = json.loads(BASE.read_text())
    del d["settings"][key]
    p = tmp_path / "fit.json"
    p.write_text(json.dumps(d))
    res = FitResult.from_json(p)
    assert res.settings.reference_area_mm2 == d["settings"]["reference_area_mm2"]
    assert res.settings.fitted_rates_per_s == sorted(d["settings"]["rates_per_s"])
