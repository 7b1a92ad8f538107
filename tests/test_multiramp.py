"""Multi-ramp records in a study (sheet protocol = ramps): failure properties from the final
ramp, every ramp fitted with its own measured rate, per-specimen fits.  SYNTHETIC data."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest

import ligfit
from ligfit.cli import main
from ligfit.core.errors import InputFileError
from ligfit.datasets.synthetic import multi_ramp_record, write_study
from ligfit.properties import analyze_curve

START = dict(alpha=0.1, beta=2.0, K_MPa=100.0, eta_MPa_s=30.0)


@pytest.fixture(scope="module")
def study(tmp_path_factory):
    rng = np.random.default_rng(7)
    specs, truth, recs = [], [], []
    for i in range(6):  # 6 SYNTHETIC specimens, each 3 sub-failure ramps + one to failure
        m = ligfit.DeVitaSlaughter(alpha=0.06, beta=2.5,
                                   K_MPa=150.0 * float(np.exp(rng.normal(0, 0.2))),
                                   eta_MPa_s=50.0 * float(np.exp(rng.normal(0, 0.2))))
        rec = multi_ramp_record(m, length_mm=float(rng.uniform(28, 34)),
                                area_mm2=float(rng.uniform(45, 90)), sample_hz=500.0,
                                noise_N=0.5, seed=i)
        specs.append({"specimen": f"MR{i}", "record": rec, "strain_rate_per_s": 0.03,
                      "protocol": "ramps"})
        truth.append(m)
        recs.append(rec)
    sheet = write_study(tmp_path_factory.mktemp("mr"), specs, "multi-ramp test")
    return sheet, ligfit.load_study(sheet), truth, recs


def test_failure_properties_come_from_the_final_ramp_only(study):
    _, st, _, recs = study
    props = ligfit.properties_table(st)
    for (_, row), rec in zip(props.iterrows(), recs, strict=True):
        s0, _, s1 = rec.ramps[-1]
        alone = analyze_curve(rec.elongation_mm[s0:s1], rec.force_N[s0:s1], rec.length_mm,
                              rec.area_mm2).properties()
        for k, v in alone.items():
            assert row[k] == pytest.approx(v, rel=1e-6), k
        assert "4 ramps" in row["warnings"]


def test_every_ramp_is_fitted_with_its_measured_rate(study):
    _, st, _, _ = study
    curves = ligfit.fitting.prepare_curves(st, max_strain=0.2)
    assert len(curves) == 24
    rates = [c.strain_rate_per_s for c in curves if c.specimen == "MR0"]
    np.testing.assert_allclose(rates, [0.003, 0.03, 0.3, 0.03], rtol=1e-6)
    assert [c.ramp for c in curves if c.specimen == "MR0"] == [0, 1, 2, 3]


def test_per_specimen_parameters_recovered_within_3_percent(study):
    _, st, truth, _ = study
    r = ligfit.fit(st, initial=START, max_strain=0.2, per_specimen=True)
    assert len(r.specimens) == 6
    for s, m in zip(r.specimens, truth, strict=True):
        for k, v in s["parameters"].items():
            assert v["value"] == pytest.approx(getattr(m, k), rel=0.03), (s["specimen"], k)
    spread = r.settings.per_specimen["spread"]["K_MPa"]
    true_k = np.array([m.K_MPa for m in truth])
    assert spread["sd"] == pytest.approx(float(np.std(true_k, ddof=1)), rel=0.03)
    # several rates per specimen: every estimate is its data's, no spread is marked
    assert all(not s["undetermined_specimens"] for s in r.settings.per_specimen["spread"]
               .values())
    assert not [w for w in r.warnings if w.startswith("per-specimen spread")]


@pytest.mark.slow
def test_per_specimen_spread_of_one_rate_specimens_is_marked_not_a_spread():
    """The demo tests each specimen at one rate: its own fit cannot separate η from K, so the
    spread of η (and of any estimate at a limit) is named, not offered as the paper's
    between-specimen variation; paper mode (rate-average curves) is refused."""
    from ligfit.core.errors import LigfitError
    from ligfit.datasets import demo_study_path
    from ligfit.fitting.population import per_specimen_table

    st = ligfit.load_study(demo_study_path())
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        r = ligfit.fit(st.included(), per_specimen=True, n_starts=1)
    spread = r.settings.per_specimen["spread"]
    ids = [s["specimen"] for s in r.specimens]
    assert spread["eta_MPa_s"]["undetermined_specimens"] == ids  # one rate each
    at_limit = {s["specimen"] for s in r.specimens for n, p in s["parameters"].items()
                if p.get("at_bound") and n == "K_MPa"}
    assert set(spread["K_MPa"]["undetermined_specimens"]) == at_limit
    (w,) = [w for w in r.warnings if w.startswith("per-specimen spread of eta_MPa_s")]
    assert "not a between-specimen spread" in w and "several rates" in w
    assert "* at a limit or not determined" in per_specimen_table(r)
    with pytest.raises(LigfitError, match="needs the specimens' own curves"):
        ligfit.fit(st.included(), per_specimen=True, mode="paper")


def test_fit_per_specimen_cli_prints_the_table(study, tmp_path, capsys):
    sheet, _, _, _ = study
    out = tmp_path / "FIT.json"
    assert main(["fit", str(sheet), "--max-strain", "0.2", "--per-specimen", "--starts", "1",
                 "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "[[Per-specimen fits]]" in text and "MR5" in text
    d = json.loads(out.read_text())
    assert [s["specimen"] for s in d["specimens"]] == [f"MR{i}" for i in range(6)]
    assert {c.get("ramp") for c in d["curves"]} == {0, 1, 2, 3}


def test_unknown_protocol_is_refused_with_row_and_fix(study, tmp_path):
    sheet, _, _, _ = study
    df = pd.read_csv(sheet)
    df.loc[2, "protocol"] = "fatigue"
    bad = sheet.parent / "bad.csv"
    df.to_csv(bad, index=False)
    with pytest.raises(InputFileError, match=r"row 4, column protocol.*|protocol 'fatigue'"):
        ligfit.load_study(bad)


def test_qlv_is_fitted_along_the_whole_multi_ramp_history(tmp_path):
    true = ligfit.QLV(A_MPa=2.0, B=10.0, g1=0.3, tau1_s=1.0, g2=0.2, tau2_s=20.0)
    rec = multi_ramp_record(true, sample_hz=200.0, noise_N=0.1, seed=1)  # SYNTHETIC
    st = ligfit.load_study(write_study(tmp_path, [{"specimen": "Q1", "record": rec,
                                                   "strain_rate_per_s": 0.03,
                                                   "protocol": "ramps"}], "QLV multi-ramp"))
    r = ligfit.fit(st, "qlv", initial=dict(A_MPa=1.0, B=8.0, g1=0.2, tau1_s=3.0, g2=0.3,
                                           tau2_s=50.0), max_strain=0.2, n_starts=3)
    assert len(r.data) == 1  # one curve: loading, unloading and rests up to failure
    assert r.data[0].time_s[-1] == pytest.approx(rec.time_s[rec.ramps[-1][0]] - rec.time_s[0]
                                                 + 0.2 * 30.0 / 0.9, rel=1e-3)
    for k, v in true.values().items():
        assert r.values()[k] == pytest.approx(v, rel=0.03), k


def test_checks_and_properties_word_a_declared_protocol_the_same_way(tmp_path):
    """The real Bluehill cyclic export (CC0, tests/fixtures/vendor-samples) is detected as
    cyclic; declared 'ramps' in the sheet, its failure values are reported, and no check may
    still say they are not."""
    from pathlib import Path

    from ligfit.pipeline import specimen_warnings
    from ligfit.properties import analyze_study

    raw = (Path(__file__).parent / "fixtures" / "vendor-samples" / "bluer_bluehill2_cyclic_CC0"
           / "vero_clear.is_ccyclic_RawData" / "Specimen_RawData_6.csv")
    (tmp_path / "sheet.csv").write_text(
        "specimen,file,strain_rate_per_s,length_mm,area_mm2,protocol\n"
        f"B1,{raw.as_posix()},0.01,20,10,ramps\n")
    (tmp_path / "study.toml").write_text('[study]\nsheet = "sheet.csv"\n'
                                         '[import]\nsign = "auto"\n')
    st = ligfit.load_study(tmp_path / "study.toml")
    assert any("not a failure test" in n for n in st.specimens[0].curve.notes)  # detected
    row = ligfit.properties_table(st).iloc[0]
    assert np.isfinite(row["failure_force_N"])
    checks = specimen_warnings(st, analyze_study(st))["B1"]
    assert not any("failure properties are not reported" in w for w in checks)
    assert any("the sheet declares protocol 'ramps'" in w for w in checks)
    assert [w for w in checks if "cyclic record" in w][0] in row["warnings"]
