"""TOML manifests: column mapping, units, thresholds; metadata kept; predict with a history."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

import ligfit
from ligfit.core.errors import LigfitError
from ligfit.predict.prediction import STRAIN_TOLERANCE

from .conftest import FIXTURES, fixture_curve, run_cli


def test_manifest_maps_columns_sets_units_and_thresholds(tmp_path):
    shutil.copy(FIXTURES / "generic_negative.csv", tmp_path / "a.csv")
    (tmp_path / "sheet.csv").write_text(
        "specimen,file,strain_rate_per_s,length_mm,area_mm2,rupture_site,donor_age\n"
        "A1,a.csv,0.003,30,50,MS,64\n")
    (tmp_path / "study.toml").write_text(
        '[study]\nsheet = "sheet.csv"\nname = "mapped"\n'
        '[import]\ncolumns = { force = "Load [N]", elongation = "Extension [mm]" }\n'
        'units = { force = "kN" }\nsign = "flip"\n'
        '[analysis]\nzero_force_N = 2.0\ndrop_fraction = 0.5\n')
    st = ligfit.load_study(tmp_path / "study.toml")
    c = st.specimens[0].curve
    t, x, F = fixture_curve()
    np.testing.assert_allclose(c.force_N, F * 1000)  # the manifest's unit overrides the name's
    df = ligfit.properties_table(st)
    assert df.loc[0, "donor_age"] == "64"  # extra sheet columns are kept
    assert df.loc[0, "failure_force_N"] == pytest.approx(F.max() * 1000)
    # the manifest's zero_force_N (2 N) is the threshold the table used
    a = ligfit.analyze_curve(c.elongation_mm, c.force_N, 30, 50,
                             ligfit.AnalysisSettings(zero_force_N=2.0))
    assert a.failure_elongation_mm == pytest.approx(df.loc[0, "failure_elongation_mm"])


def test_manifest_typos_are_refused_with_the_known_keys(tmp_path):
    (tmp_path / "study.toml").write_text('[study]\nsheet = "s.csv"\n[analysis]\nzero_force = 1\n')
    with pytest.raises(LigfitError, match="unknown key 'zero_force'.*zero_force_N"):
        ligfit.load_study(tmp_path / "study.toml")



def _known_fit(tmp_path, settings=None):
    """A FIT.json of known De Vita–Slaughter parameters (reference geometry 60 mm², 30 mm)."""
    from ligfit.fitting import FitResult

    m = ligfit.DeVitaSlaughter(alpha=0.3, beta=2.0, K_MPa=500.0, eta_MPa_s=40.0)
    res = FitResult(model=m, parameters={k: {"value": v, "stderr": 0, "ci95": [v, v],
                                             "unit": ""} for k, v in m.values().items()},
                    correlation={}, goodness={}, curves=[],
                    settings={"reference_area_mm2": 60.0, "reference_length_mm": 30.0,
                              **(settings or {})})
    fj = tmp_path / "fit.json"
    res.to_json(fj)
    return m, fj

def test_missing_opensim_gives_an_install_hint(monkeypatch):
    import builtins

    from ligfit.export import opensim as ex

    real = builtins.__import__

    def fake(name, *a, **k):
        if name == "opensim":
            raise ImportError("no opensim")
        return real(name, *a, **k)

    monkeypatch.setattr(builtins, "__import__", fake)
    with pytest.raises(LigfitError, match=r"pip install 'ligfit\[opensim\]'"):
        ex._opensim()


def test_plain_parameter_export_has_units(tmp_path):
    from ligfit.export import export_parameters_csv
    from ligfit.fitting import fit

    from .synthetic import synthetic_curves

    r = fit(synthetic_curves(ligfit.Exponential(A_MPa=2.0, B=8.0), noise_N=0.5), "exponential")
    d = pd.read_csv(export_parameters_csv(r, tmp_path / "p.csv"))
    assert list(d["parameter"]) == ["A_MPa", "B"] and d.loc[0, "unit"] == "MPa"


@pytest.mark.parametrize("force_column", [False, True])
def test_predict_along_a_measured_history_names_its_slowing(tmp_path, force_column):
    # the documented history format is time and elongation (the old reader required a
    # force column as well); an export with one is read the same
    m, fj = _known_fit(tmp_path)
    t = np.linspace(0, 2, 401)
    dl = 4.0 * np.sin(np.pi * t / 4)  # a smooth loading history, slowing to rest at t = 2 s
    h = pd.DataFrame({"time_s": t, "elongation_mm": dl})
    if force_column:
        h["force_N"] = 0.0
    h.to_csv(tmp_path / "h.csv", index=False)
    out = tmp_path / "pred.csv"
    code, _, err = run_cli("predict", str(fj), "--history", str(tmp_path / "h.csv"), "--out",
                           str(out))
    assert code == 0, err
    p = pd.read_csv(out)
    rate = (4.0 * np.pi / 4 * np.cos(np.pi * t / 4)) / (30.0 + dl)
    ref = m.force_N(dl, rate, area_mm2=60.0, length_mm=30.0)
    np.testing.assert_allclose(p["force_N"][5:-5], ref[5:-5], rtol=1e-3)
    # where the closed form's force falls (η ε̇ shrinking faster than K's term grows) the
    # warning names the falling rate, not a softening material
    falls = np.diff(ref[5:-5]) < 0
    notes = json.loads(Path(f"{out}.json").read_text())["warnings"]
    decreasing = [n for n in notes if "decreases with elongation" in n]
    assert bool(decreasing) == bool(falls.any())
    assert all("strain rate falls" in n and "softening" not in n for n in decreasing)


def test_predict_names_a_geometry_far_from_the_fitted_specimens_and_a_history_never_stretched(
        tmp_path):
    _, fj = _known_fit(tmp_path)

    def notes(*args: str) -> list[str]:
        out = tmp_path / "p.csv"
        code, _, err = run_cli("predict", str(fj), *args, "--out", str(out))
        assert code == 0, err
        return json.loads(Path(f"{out}.json").read_text())["warnings"]

    assert notes("--strain-rate", "0.03", "--area-mm2", "45", "--length-mm", "35") == []
    (w,) = notes("--strain-rate", "0.03", "--area-mm2", "45", "--length-mm", "0.03")
    assert "--length-mm 0.03 mm is 1/1,000 of" in w and "m typed as mm" in w
    (w,) = notes("--strain-rate", "0.03", "--area-mm2", "0.6", "--length-mm", "30")
    assert "--area-mm2 0.6 mm² is 1/100 of" in w and "cm² typed as mm²" in w
    t = np.linspace(0, 2, 201)
    pd.DataFrame({"time_s": t, "elongation_mm": -2.0 * t}).to_csv(tmp_path / "neg.csv",
                                                                  index=False)
    ws = notes("--history", str(tmp_path / "neg.csv"), "--area-mm2", "60", "--length-mm", "30")
    assert any("never stretches the specimen" in x for x in ws)


def test_predict_flags_as_extrapolated_the_rows_beyond_the_fitted_strain_only(tmp_path):
    _, fj = _known_fit(tmp_path, {"max_strain": 0.3, "rates_per_s": [0.003, 0.3]})
    out = tmp_path / "p.csv"
    for rate, every in (("0.03", False), ("3", True)):  # inside the fitted rates, and not
        code, _, err = run_cli("predict", str(fj), "--strain-rate", rate, "--max-strain",
                               "0.6", "--area-mm2", "60", "--length-mm", "30", "--out",
                               str(out))
        assert code == 0, err
        p = pd.read_csv(out)
        # issue 28: the one rule allows the documented 1 % (a last sample step) beyond
        beyond = p["elongation_mm"] / 30.0 > 0.3 * (1 + STRAIN_TOLERANCE)
        assert beyond.any() and not beyond.all()
        assert (p["extrapolated"] == (True if every else beyond)).all()
