"""The settings layer (ligfit.core.settings): typed records, their checks, and the precedence
built-in default < manifest < command line, through ``ligfit fit`` and ``ligfit analyze``."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from ligfit.cli import main
from ligfit.core.constants import DEFAULT_MAX_STRAIN
from ligfit.core.errors import FitError, LigfitError
from ligfit.core.settings import (
    ANALYZE_FIT_DEFAULTS,
    SECTIONS,
    AnalysisSettings,
    FitSettings,
    ImportSettings,
    Origin,
    ParameterSetting,
    ReportSettings,
    SettingsError,
    StatsSettings,
    StudySettings,
    ValidationSettings,
    layered,
)
from ligfit.predict import predict

from .tiny_study import write_tiny_study

RECORDS = [StudySettings, ImportSettings, AnalysisSettings, FitSettings, ReportSettings,
           StatsSettings, ValidationSettings]

#: one value per field that differs from its default and passes its check
NON_DEFAULT = {
    "sheet": "other.csv", "sheet_name": "Sheet2", "name": "n", "tissue": "ACL",
    "synthetic": True, "group_by": "group", "description": "d", "source": "s",
    "validation": "v.csv", "format": "canonical", "encoding": "latin-1", "block": 2,
    "sign": {"force": "flip"}, "columns": {"force": "Load"}, "units": {"force": "kN"},
    "delimiter": ";", "decimal": ",", "zero_force_fraction": 0.02, "zero_force_N": 1.5,
    "drop_fraction": 0.3, "linear_method": "max-slope", "force_band": [0.1, 0.9],
    "window_fraction": 0.3, "smoothing_points": 5, "yield_tolerance": 0.1,
    "plausible_failure_strain": [0.01, 2.0], "plausible_modulus_MPa": [1.0, 900.0],
    "plausible_failure_stress_MPa": [0.1, 100.0], "min_linear_r2": 0.8,
    "early_failure_fraction": 0.05, "model": "qlv", "max_strain": 0.2, "mode": "paper",
    "rate": "crosshead", "origin": "preload:2", "intervals": "profile",
    "weights": {"S1": 2.0}, "starts": 5, "bootstrap": 40, "seed": 7, "population": False,
    "band": 0.8, "per_specimen": False, "length_mm": 31.0,
    "parameters": {"beta": {"value": 2.0, "fixed": True, "lower": None, "upper": None},
                   "alpha": {"value": 1.0, "fixed": False, "lower": 0.5, "upper": 3.0}},
    "prediction_rates_per_s": [0.5], "literature": "lit.csv", "figures": ["png", "svg"],
    "mwu": "asymptotic", "correction": "holm", "study": "other.toml", "strains": [0.1],
}


@pytest.mark.parametrize("cls", RECORDS, ids=lambda c: c.__name__)
def test_every_record_round_trips_losslessly_through_its_dict_form(cls):
    given = {k: NON_DEFAULT[k] for k in cls.keys() if k in NON_DEFAULT
             and not (cls is FitSettings and k in ("population", "per_specimen"))}
    s = cls.from_mapping(given)
    d = s.to_dict()
    assert json.loads(json.dumps(d)) == d  # JSON-ready
    assert cls.from_dict(d) == s
    # every field given is held, in its dict form, as given
    for k, v in given.items():
        assert d[k] == v, k


@pytest.mark.parametrize("cls", RECORDS, ids=lambda c: c.__name__)
def test_an_unknown_key_is_refused_naming_it_and_the_known_ones(cls):
    with pytest.raises(SettingsError) as e:
        cls.from_mapping({"max_strian": 0.2}, "study.toml [x]")
    msg = str(e.value)
    assert "study.toml [x]" in msg and "'max_strian'" in msg
    assert all(k in msg for k in cls.keys())


@pytest.mark.parametrize(("cls", "key", "value", "must"), [
    (FitSettings, "max_strain", 20, "is above 10: strain is a fraction"),
    (FitSettings, "max_strain", 0, "(0, 10]"),
    (FitSettings, "max_strain", "0.2", "must be a number"),
    (FitSettings, "starts", 0, "[1, 100]"),
    (FitSettings, "starts", 1000, "[1, 100]"),
    (FitSettings, "seed", -1, "[0, 9223372036854775807]"),
    (FitSettings, "starts", 2.5, "whole number"),
    (FitSettings, "bootstrap", 5, "0 or a whole number in [20, 10000]"),
    (FitSettings, "origin", "preload:-1", "preload:N"),
    (FitSettings, "mode", "papers", "'specimen', 'paper'"),
    (FitSettings, "band", 1.0, "(0, 1)"),
    (FitSettings, "population", "yes", "true or false"),
    (FitSettings, "weights", {"S1": -1}, "in [0, 1e6]"),
    (AnalysisSettings, "force_band", [0.8, 0.2], "low < high"),
    (AnalysisSettings, "force_band", [0.2, 1.5], "<= 1"),
    (AnalysisSettings, "zero_force_fraction", 0.7, "(0, 0.5)"),
    (AnalysisSettings, "smoothing_points", -1, "[0, 100000]"),
    (AnalysisSettings, "smoothing_points", 10**9, "[0, 100000]"),
    (ImportSettings, "block", 0, "[1, 10000]"),
    (ImportSettings, "sign", "flipped", "'auto', 'flip', 'none'"),
    (ImportSettings, "decimal", ";", "'.', ','"),
    (ReportSettings, "prediction_rates_per_s", [0.1, -1], "(0, 1e4]"),
    (ReportSettings, "figures", ["gif"], "png, svg, pdf"),
    (StudySettings, "synthetic", "no", "true or false"),
    (StatsSettings, "mwu", "fisher", "'exact', 'asymptotic'"),
])
def test_a_wrong_type_or_range_names_the_key_the_value_and_what_must_hold(cls, key, value,
                                                                         must):
    with pytest.raises(SettingsError) as e:
        cls.from_mapping({key: value}, "study.toml [s]")
    msg = str(e.value)
    assert msg.startswith("study.toml [s]: ")
    assert key in msg and repr(value).strip("'") in msg and must in msg


def test_replace_is_validated_like_construction_and_keeps_the_rest():
    s = FitSettings(model="qlv")
    r = s.replace(max_strain=0.25)
    assert (r.model, r.max_strain) == ("qlv", 0.25) and s.max_strain == DEFAULT_MAX_STRAIN
    assert s.replace(max_strain=1.5).max_strain == 1.5  # 150 %: elastomers, skin (issue 35)
    with pytest.raises(SettingsError, match="max_strain = 15"):
        s.replace(max_strain=15)
    with pytest.raises(SettingsError, match="unknown key 'maxstrain'"):
        s.replace(maxstrain=0.2)
    with pytest.raises(SettingsError, match="needs the specimens' own curves"):
        s.replace(mode="paper", population=True)


def test_defaults_are_declared_once_in_the_records():
    assert FitSettings().max_strain == DEFAULT_MAX_STRAIN
    # analyze differs from ligfit fit only in its declared interval rule
    assert ANALYZE_FIT_DEFAULTS.changed() == {"intervals": "auto"}
    assert FitSettings().intervals_for(4) == "asymptotic"
    assert ANALYZE_FIT_DEFAULTS.intervals_for(4) == "profile"
    assert ANALYZE_FIT_DEFAULTS.intervals_for(7) == "asymptotic"
    # the manifest schema is the records' fields (plus the overrides file of [analysis])
    from ligfit.io.manifest import _MANIFEST_KEYS

    for section, cls in SECTIONS.items():
        keys = set(_MANIFEST_KEYS[section]) - {"overrides"}
        assert keys <= set(cls.keys()), section


@pytest.mark.parametrize(("text", "kind", "newtons", "back"), [
    ("recorded", "recorded", 0.0, "recorded"), (" fit ", "fit", 0.0, "fit"),
    ("preload:2", "preload", 2.0, "preload:2"), ("preload:0.5", "preload", 0.5, "preload:0.5"),
])
def test_origin_language_is_parsed_once_and_written_back(text, kind, newtons, back):
    o = Origin.parse(text)
    assert (o.kind, o.preload_N, str(o)) == (kind, newtons, back)
    assert Origin.parse(str(o)) == o
    from ligfit.fitting import parse_origin

    assert parse_origin(text) == (kind, newtons)  # the old function delegates


@pytest.mark.parametrize("text", ["preload", "preload:0", "preload:x", "Fit", "zero", ""])
def test_a_bad_origin_is_a_fit_error_showing_the_three_forms(text):
    with pytest.raises(FitError, match="'recorded', 'fit' or 'preload:N'"):
        Origin.parse(text)


def test_parameters_are_one_object_each_and_give_the_three_maps_of_fit():
    s = FitSettings.from_mapping({"parameters": {
        "beta": {"value": 2.0, "fixed": True},
        "alpha": {"value": 1.2, "lower": 0.5, "upper": 3.0},
        "K_MPa": {"lower": 10.0, "upper": 5000.0}}})
    assert s.fixed == {"beta": 2.0}
    assert s.initial == {"alpha": 1.2}
    assert s.bounds == {"alpha": (0.5, 3.0), "K_MPa": (10.0, 5000.0)}
    back = FitSettings.from_maps(fixed=s.fixed, initial=s.initial, bounds=s.bounds)
    assert back == s.parameters
    with pytest.raises(SettingsError, match="needs a value"):
        ParameterSetting(fixed=True)
    with pytest.raises(SettingsError, match="outside its own bounds"):
        FitSettings(parameters={"beta": ParameterSetting(5.0, True, 1.0, 3.0)})


def test_precedence_default_then_manifest_then_command_line():
    manifest = {"model": "exponential", "max_strain": 0.2, "mode": "paper"}
    s = layered(FitSettings(), manifest, {"max_strain": 0.25, "model": None})
    # max_strain: the command line wins; model: not given there (None), the manifest's
    # stays; origin: in neither, the built-in default
    assert (s.model, s.max_strain, s.mode, str(s.origin)) == ("exponential", 0.25, "paper",
                                                              "recorded")
    with pytest.raises(SettingsError, match=r"^command line: --max-strain 30 is above 10"):
        layered(FitSettings(), manifest, {"max_strain": 30})
    with pytest.raises(SettingsError, match=r"^s.toml \[fit\]: mode = 'papr'"):
        layered(FitSettings(), {"mode": "papr"}, None, manifest_where="s.toml [fit]")


# --- through the command line: the issue's example --------------------------------------

ISSUE_FIT = '[fit]\nmodel = "exponential"\nmax_strain = 0.2\nmode = "paper"\n'


def _fit_json(tmp_path: Path, *extra: str, manifest: str = ISSUE_FIT) -> dict:
    study = write_tiny_study(tmp_path / "study", manifest=manifest)
    out = tmp_path / "f.json"
    assert main(["fit", str(study), "--out", str(out), "--starts", "1", "--quiet",
                 *extra]) == 0
    return json.loads(out.read_text())


def test_fit_honours_the_manifests_fit_section(tmp_path):
    """[fit] model, max_strain and mode were dropped (devita-slaughter, 0.3, specimen)."""
    d = _fit_json(tmp_path)
    assert d["model"] == "exponential"
    assert d["settings"]["max_strain"] == 0.2
    assert d["settings"]["mode"] == "paper"
    assert d["settings"]["options"]["model"] == "exponential"
    # paper mode: one average curve per rate (2 rates), not one per specimen (4)
    assert len(d["curves"]) == 2


def test_the_command_line_wins_over_the_manifest(tmp_path):
    d = _fit_json(tmp_path, "--model", "blankevoort", "--max-strain", "0.25", "--mode",
                  "specimen")
    assert d["model"] == "blankevoort"
    assert (d["settings"]["max_strain"], d["settings"]["mode"]) == (0.25, "specimen")
    assert len(d["curves"]) == 4


def test_fit_prints_the_effective_settings_in_one_line(tmp_path, capsys):
    study = write_tiny_study(tmp_path / "study", manifest=ISSUE_FIT)
    assert main(["fit", str(study), "--out", str(tmp_path / "f.json"), "--starts", "1",
                 "--max-strain", "0.25"]) == 0
    lines = [x for x in capsys.readouterr().err.splitlines() if x.startswith("fit settings:")]
    assert len(lines) == 1
    assert "model exponential; max_strain 0.25; mode paper" in lines[0]


@pytest.mark.parametrize(("manifest", "words"), [
    ('[fit]\nmax_strain = 30\n', ["[fit]", "max_strain = 30 is above 10", "give 0.3 for 30 %"]),
    ('[fit]\nmode = "papr"\n', ["[fit]", "mode = 'papr'", "'specimen', 'paper'"]),
    ('[fit]\npopulation = "yes"\n', ["population = 'yes'", "true or false"]),
    ('[analysis]\nforce_band = [0.9, 0.1]\n', ["[analysis]", "force_band", "low < high"]),
    ('[import]\nblock = 0\n', ["[import]", "block = 0", "[1, 10000]"]),
    ('[report]\nprediction_rates_per_s = "fast"\n', ["prediction_rates_per_s", "1/s"]),
    ('sheet_name = "Sheet1"\n', ["sheet_name", "not a workbook"]),  # in [study]
    ('[fit]\nband = 0.8\n', ["band = 0.8", "there is none",
                             "add population = true"]),
])
def test_a_bad_manifest_value_exits_2_naming_the_file_key_and_fix(tmp_path, capsys,
                                                                  manifest, words):
    study = write_tiny_study(tmp_path / "study", manifest=manifest)
    assert main(["fit", str(study), "--out", str(tmp_path / "f.json")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err
    assert str(study) in err
    for w in words:
        assert w in err, w
    assert not (tmp_path / "f.json").exists()


def test_analyze_honours_the_manifests_fit_section_and_records_every_setting(tmp_path,
                                                                             monkeypatch):
    from ligfit.output import write

    draw = write.analysis_files  # the figures are not what this test is about (speed)
    monkeypatch.setattr(write, "analysis_files",
                        lambda o, **k: draw(o, **{**k, "figures": False}))
    study = write_tiny_study(tmp_path / "study", manifest=ISSUE_FIT)
    out = tmp_path / "out"
    assert main(["analyze", str(study), "--out", str(out), "--quiet", "--no-xlsx"]) == 0
    fit = json.loads((out / "fit.json").read_text())
    assert fit["model"] == "exponential"
    assert (fit["settings"]["max_strain"], fit["settings"]["mode"]) == (0.2, "paper")
    rec = json.loads((out / "ligfit-outputs.json").read_text())["settings"]
    assert set(rec) == {"study", "import", "analysis", "fit", "report", "statistics"}
    assert rec["fit"] == ANALYZE_FIT_DEFAULTS.replace(model="exponential", max_strain=0.2,
                                                      mode="paper").to_dict()
    assert rec["analysis"] == AnalysisSettings().to_dict()
    assert rec["statistics"] == StatsSettings().to_dict()


def test_settings_errors_are_ligfit_errors():
    assert issubclass(SettingsError, LigfitError)


def test_a_fit_json_written_before_the_settings_layer_still_loads_and_predicts(tmp_path):
    """tests/fixtures/fit-json/fit-0.1-tiny.json: written by 0.1.x (no settings.options)."""
    from ligfit.fitting import FitResult

    path = Path(__file__).parent / "fixtures" / "fit-json" / "fit-0.1-tiny.json"
    raw = json.loads(path.read_text())
    assert "options" not in raw["settings"]
    res = FitResult.from_json(path)
    assert res.model.name == "devita-slaughter" and res.parameters["beta"].fixed
    assert res.parameters["beta"].value == 2.0
    # the reloaded model gives the force the file's parameters give (independent rebuild)
    from ligfit import DeVitaSlaughter

    ref = DeVitaSlaughter(**{k: v["value"] for k, v in raw["parameters"].items()})
    sim = predict(res, 0.01, 0.2, area_mm2=50.0, length_mm=30.0)
    assert np.allclose(sim.force_N, ref.force_N(sim.elongation_mm, sim.log_strain_rate_per_s,
                                                area_mm2=50.0, length_mm=30.0), rtol=1e-12)
    # the same fit today writes every key the old file has, plus the effective options
    new = _fit_json(tmp_path, "--fix", "beta=2", manifest="")
    assert set(raw) <= set(new)
    assert set(raw["settings"]) <= set(new["settings"]) and "options" in new["settings"]
    assert new["settings"]["options"]["parameters"] == {
        "beta": {"value": 2.0, "fixed": True, "lower": None, "upper": None}}


def test_a_paper_length_in_a_specimen_fit_is_said_not_silently_dropped(tmp_path, capsys):
    study = write_tiny_study(tmp_path / "study", manifest="[fit]\nlength_mm = 31\n")
    assert main(["fit", str(study), "--out", str(tmp_path / "f.json"), "--starts", "1"]) == 0
    err = capsys.readouterr().err
    assert "[fit] length_mm = 31 is the length of paper mode" in err


def test_a_run_s_settings_are_one_record_per_section_written_under_manifest_names():
    from ligfit.core.settings import (
        FitSettings,
        ImportSettings,
        ReportSettings,
        RunSettings,
        StatsSettings,
    )

    run = RunSettings(import_=ImportSettings(), fit=FitSettings(max_strain=0.2),
                      report=ReportSettings())
    d = run.replace(statistics=StatsSettings(mwu="asymptotic")).to_dict()
    # 'import' is the manifest's section name; absent sections are left out, not null
    assert list(d) == ["import", "fit", "report", "statistics"]
    assert d["fit"]["max_strain"] == 0.2 and d["statistics"]["mwu"] == "asymptotic"
    assert FitSettings.from_dict(d["fit"]) == run.fit
