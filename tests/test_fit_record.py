"""A fit's conditions are one typed record (FitConditions), read and written by io/fitfile.

The FIT.json files under tests/fixtures were written by earlier ligfit versions (0.1.x and
the format of the previous release); each must load into typed fields and be written back
with the same ``settings`` object.
"""

from __future__ import annotations

import ast
import json
from pathlib import Path

import pytest

from ligfit.core.errors import InputFileError
from ligfit.core.settings import FitSettings, Origin
from ligfit.fitting import FitResult
from ligfit.fitting.conditions import BootstrapRecord, FitConditions
from ligfit.io.fitfile import check_fit, fit_json_text
from ligfit.report import fit_report

FIXTURES = Path(__file__).parent / "fixtures"
OLD_FILES = [FIXTURES / "fit-json" / "fit-0.1-tiny.json",
             FIXTURES / "fit_json" / "demo_fit_v0.json",
             FIXTURES / "fit_json" / "demo_population_fit_v0.json"]
SRC = Path(__file__).resolve().parents[1] / "src" / "ligfit"


@pytest.mark.parametrize("path", OLD_FILES, ids=lambda p: p.name)
def test_an_older_fit_json_loads_into_typed_fields_and_writes_back_its_settings(path):
    raw = json.loads(path.read_text())
    res = FitResult.from_json(path)
    s = res.settings
    assert isinstance(s, FitConditions) and isinstance(s.origin, Origin)
    assert s.reference_area_mm2 == raw["settings"]["reference_area_mm2"]
    assert s.reference_length_mm == raw["settings"]["reference_length_mm"]
    assert s.fitted_rates_per_s == sorted(raw["settings"]["rates_per_s"])
    assert s.synthetic == (raw["settings"].get("data") == "SYNTHETIC")
    # the settings object survives a rewrite key for key (none added, none dropped)
    again = json.loads(res.to_json())
    assert again["settings"] == raw["settings"]


def test_a_fit_written_today_round_trips_its_options_as_fit_settings(tmp_path):
    d = json.loads(OLD_FILES[0].read_text())
    opts = FitSettings(model="devita-slaughter", max_strain=0.2, mode="paper",
                       origin=Origin("preload", 2.0))
    d["settings"]["options"] = opts.to_dict()
    d["settings"]["bootstrap"] = {"resamples": 40, "converged": 39, "seed": 7,
                                  "scheme": "specimens resampled within each (group, rate)"}
    d["settings"]["strain_reached_by_rate"] = [[0.01, 0.25], [0.1, 0.3]]
    p = tmp_path / "fit.json"
    p.write_text(json.dumps(d))
    res = FitResult.from_json(p)
    assert res.settings.options == opts
    assert res.settings.bootstrap == BootstrapRecord(40, 39, 7,
                                                     "specimens resampled within each "
                                                     "(group, rate)")
    assert res.settings.strain_reached_by_rate == ((0.01, 0.25), (0.1, 0.3))
    assert json.loads(res.to_json())["settings"] == d["settings"]


@pytest.mark.parametrize("change, field", [
    (lambda s: s.update(options={"max_strain": 50}), "settings.options"),  # above 10
    (lambda s: s.update(options={"colour": "red"}), "settings.options"),
    (lambda s: s.update(bootstrap={"resamples": "40", "converged": 1, "seed": 0,
                                   "scheme": "x"}), "settings.bootstrap.resamples"),
    (lambda s: s.update(bootstrap={"resamples": 40, "converged": 1, "seed": 0.5,
                                   "scheme": "x"}), "settings.bootstrap.seed"),
    (lambda s: s.update(strain_reached_by_rate=[[0.01]]), "settings.strain_reached_by_rate[0]"),
    (lambda s: s.update(strain_reached_by_rate=[[0.01, -0.2]]),
     "settings.strain_reached_by_rate[0][1]"),
])
def test_a_tampered_setting_is_refused_naming_its_field(change, field):
    d = json.loads(OLD_FILES[0].read_text())
    change(d["settings"])
    with pytest.raises(InputFileError, match=field.replace("[", r"\[").replace("]", r"\]")):
        check_fit(d, "fit.json")


def test_a_hand_made_record_takes_one_normal_form():
    s = FitConditions.coerce({"reference_area_mm2": 60.0, "reference_length_mm": 30.0,
                              "origin": "preload:2.0", "rates_per_s": [0.3, 0.003, 0.3],
                              "fixed": ["beta"], "from_a_newer_ligfit": 1})
    assert s.origin == Origin("preload", 2.0) and str(s.origin) == "preload:2"
    assert s.rates_per_s == (0.003, 0.3) and s.fixed == ("beta",)
    assert s.to_dict()["from_a_newer_ligfit"] == 1  # kept, not dropped
    assert s.replace(data="SYNTHETIC").synthetic and not s.synthetic
    with pytest.raises(TypeError, match="no field colour"):
        s.replace(colour="red")


def test_fit_json_text_writes_null_for_a_number_that_is_not_finite():
    # a fragment, not a whole FIT.json: the writer's reader check (check=True) is off
    text = fit_json_text({"aic": float("nan"), "bic": float("-inf"), "n": 3}, check=False)
    assert json.loads(text) == {"aic": None, "bic": None, "n": 3}


def test_no_module_reads_a_fit_s_settings_by_string_key():
    """``result.settings["max_strain"]`` or ``.settings.get("data")`` would bypass the typed
    record (and fail at run time): none is left in the package."""
    found = []
    for p in SRC.rglob("*.py"):
        for node in ast.walk(ast.parse(p.read_text())):
            if isinstance(node, ast.Subscript) and isinstance(node.value, ast.Attribute) \
                    and node.value.attr == "settings" and isinstance(node.slice, ast.Constant):
                found.append(f"{p.name}:{node.lineno}")
            if isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute) \
                    and node.func.attr == "get" and isinstance(node.func.value, ast.Attribute) \
                    and node.func.value.attr == "settings":
                found.append(f"{p.name}:{node.lineno}")
    # the pipeline's own effective-settings mapping (one section per record) is not a fit's
    assert [f for f in found if not f.startswith("analyze.py")] == []


def test_an_option_this_ligfit_does_not_know_is_refused_with_the_upgrade_hint():
    d = json.loads(OLD_FILES[0].read_text())
    d["settings"]["options"] = {**FitSettings().to_dict(), "from_a_newer_ligfit": 1}
    with pytest.raises(InputFileError, match=r"from_a_newer_ligfit.*upgrade ligfit"):
        check_fit(d, "fit.json")


def test_the_report_of_a_loaded_fit_says_n_a_for_a_number_saved_as_null(tmp_path):
    """JSON has no NaN: a number that was not finite is saved as null; the report of the
    loaded file says 'n/a' there (it crashed formatting None)."""
    d = json.loads((FIXTURES / "fit_json" / "demo_population_fit_v0.json").read_text())
    d["curves"][0]["rmse_N"] = d["curves"][0]["nrmse"] = None
    name = next(iter(d["population"]["parameters"]))
    d["population"]["parameters"][name]["observed_log_sd"] = None
    d["well_determined"] = [{"expression": "K_MPa", "value": 1000.0, "stderr": None,
                             "relative_stderr": None}]
    p = tmp_path / "fit.json"
    p.write_text(json.dumps(d))
    text = fit_report(FitResult.from_json(p))
    assert "RMSE n/a N  NRMSE n/a" in text
    assert "K_MPa = 1000 ± n/a (n/a)" in text
    assert "(observed n/a, estimation" in text
