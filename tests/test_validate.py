"""Validation on independent SYNTHETIC specimens (the reference study's Fig. 6d)."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest

import ligfit
from ligfit.cli import main
from ligfit.datasets.synthetic import single_ramp_record, write_study

TRUE = ligfit.DeVitaSlaughter(alpha=0.06, beta=2.5, K_MPa=150.0, eta_MPa_s=50.0)
START = dict(alpha=0.1, beta=2.0, K_MPa=100.0, eta_MPa_s=30.0)


def _study(path, rates, per_rate, seed):
    rng = np.random.default_rng(seed)
    specs = []
    for r in rates:
        for k in range(per_rate):
            rec = single_ramp_record(TRUE, rate_per_s=r, failure_strain=0.25,
                                     length_mm=float(rng.uniform(28, 34)),
                                     area_mm2=float(rng.uniform(45, 90)), sample_hz=200.0,
                                     noise_N=0.5, seed=int(rng.integers(1 << 30)))
            specs.append({"specimen": f"SYN-{r:g}-{k}", "record": rec, "strain_rate_per_s": r})
    return write_study(path, specs, "validation test")


@pytest.fixture(scope="module")
def studies(tmp_path_factory):
    base = tmp_path_factory.mktemp("val")
    train = _study(base / "train", (0.003, 0.03, 0.3), 3, seed=1)
    new = _study(base / "new", (0.01, 0.1), 3, seed=2)  # two rates the fit never saw
    return base, ligfit.load_study(train), ligfit.load_study(new), new


def test_right_model_predicts_new_specimens_at_new_rates(studies):
    _, train, new, _ = studies
    r = ligfit.fit(train, initial=START, max_strain=0.2)
    v = r.validate(new)
    assert len(v.table) == 6
    assert (v.table["nrmse"] <= 0.02).all(), v.table[["specimen", "nrmse"]]
    assert not v.table["extrapolated"].any()
    assert v.verdict.startswith("The fit predicts")
    # the force error at 10 % strain is reported (within 2 % of the force there)
    assert v.table["force_error_N_at_strain_0.1"].abs().max() < 0.02 * v.table[
        "mean_force_N"].max()
    assert v.table["force_error_N_at_strain_0.3"].isna().all()  # beyond the 20 % cut-off


def test_fit_without_viscosity_shows_a_rate_dependent_error(studies):
    _, train, new, _ = studies
    wrong = ligfit.fit(train, initial=START, max_strain=0.2, fixed={"eta_MPa_s": 0.0})
    v = wrong.validate(new)
    assert v.table["nrmse"].max() > 0.02
    b = v.per_rate.set_index("strain_rate_per_s")["bias_fraction"]
    # without viscosity the prediction is relatively too low at the fast rate
    assert b[0.01] - b[0.1] > 0.05
    assert "Rate-dependent error" in v.verdict


def test_validate_cli_writes_csv_json_and_figure(studies, tmp_path):
    base, train, _, new_sheet = studies
    fit_json = tmp_path / "FIT.json"
    ligfit.fit(train, initial=START, max_strain=0.2).to_json(fit_json)
    out = tmp_path / "val"
    assert main(["validate", str(fit_json), str(new_sheet), "--out", str(out), "--quiet"]) == 0
    df = pd.read_csv(out / "validation.csv")
    assert list(df.columns[:7]) == ["specimen", "strain_rate_per_s", "n", "r2", "rmse_N",
                                    "nrmse", "extrapolated"]
    d = json.loads((out / "validation.json").read_text())
    assert {p["strain_rate_per_s"] for p in d["per_rate"]} == {0.01, 0.1}
    assert d["verdict"].startswith("The fit predicts")
    assert (out / "figures" / "validation.png").stat().st_size > 10_000


def test_validate_flags_extrapolated_rates(studies, tmp_path):
    _, train, new, _ = studies
    slow = [c for c in ligfit.fitting.prepare_curves(train, max_strain=0.2)
            if c.strain_rate_per_s < 0.1]
    r = ligfit.fit(slow, initial=START, max_strain=0.2)
    v = r.validate(new)
    assert v.table.set_index("specimen")["extrapolated"].to_dict() == {
        s: s.startswith("SYN-0.1-") for s in v.table["specimen"]}
    assert "extrapolation" in v.verdict.lower()


@pytest.mark.slow
def test_analyze_with_a_validation_study_adds_files_and_a_report_section(studies):
    from ligfit.output.write import analysis_files
    from ligfit.pipeline import run

    base, _, _, new_sheet = studies
    manifest = base / "train" / "with_validation.toml"
    manifest.write_text("# SYNTHETIC\n[study]\nsheet = \"specimens.csv\"\nsynthetic = true\n"
                        "validation = \"../new/specimens.csv\"\n\n[fit]\nmax_strain = 0.2\n")
    o = run(manifest, compare=False)
    assert o.validation is not None and len(o.validation.table) == 6
    files = analysis_files(o, xlsx=False)
    assert {"validation.csv", "validation.json", "figures/validation.png"} <= set(files)
    html = files["report.html"].decode()
    assert "Validation on independent specimens" in html
    assert "The fit predicts the independent specimens" in html


def test_a_missing_validation_study_is_refused_at_load(studies):
    from ligfit.core.errors import InputFileError

    base, _, _, _ = studies
    manifest = base / "train" / "bad_validation.toml"
    manifest.write_text("[study]\nsheet = \"specimens.csv\"\nvalidation = \"nowhere.csv\"\n")
    with pytest.raises(InputFileError, match="validation study 'nowhere.csv' does not exist"):
        ligfit.load_study(manifest)


def test_rate_dependence_needs_a_bias_difference_beyond_the_curves_scatter():
    from ligfit.fitting.independent import _rate_dependent

    def table(se):
        return pd.DataFrame({"strain_rate_per_s": [0.03, 0.1], "bias_fraction": [0.0, 0.08],
                             "bias_fraction_se": [se, se]})
    # difference 0.08 > 0.05; 2·√(2)·SE = 0.141 for SE 0.05 (scatter explains it), 0.028 for 0.01
    assert not _rate_dependent(table(0.05))
    assert _rate_dependent(table(0.01))
    small = table(0.0)
    small.loc[1, "bias_fraction"] = 0.04  # below the 5 % spread: never rate-dependent
    assert not _rate_dependent(small)


def test_the_force_error_at_the_default_cut_off_strain_is_reported(studies, tmp_path):
    # curves cut at 30 % end on their last sample below it: the error at 30 % strain is the
    # error there, not a blank column
    _, train, _, _ = studies
    r = ligfit.fit(train, initial=START, max_strain=0.2)
    rng = np.random.default_rng(5)
    specs = [{"specimen": f"LONG-{k}", "strain_rate_per_s": 0.01,
              "record": single_ramp_record(TRUE, rate_per_s=0.01, failure_strain=0.35,
                                           length_mm=float(rng.uniform(28, 34)), area_mm2=60.0,
                                           sample_hz=200.0, noise_N=0.5, seed=k)}
             for k in range(2)]
    v = r.validate(ligfit.load_study(write_study(tmp_path, specs, "long curves")),
                   max_strain=0.3)
    at = v.table["force_error_N_at_strain_0.3"]
    assert at.notna().all()
    # the last sample lies within half a step of 30 %: the error there is the cut-off's
    assert (v.table["strain_at_cutoff"] > 0.299).all()
    np.testing.assert_allclose(at, v.table["force_error_N_at_cutoff"], rtol=0.02, atol=0.5)


@pytest.mark.slow
def test_synthetic_fits_and_studies_are_marked_in_validate_and_stats_outputs(studies,
                                                                              tmp_path):
    """Every output of SYNTHETIC data says so (the brief): validate's JSON and figure, and
    stats' figures, on tables whose data column says SYNTHETIC (as the demo's)."""
    from matplotlib.image import imread

    base, train, _, new_sheet = studies
    fj = tmp_path / "fit.json"
    ligfit.fit(train, initial=START, max_strain=0.2).to_json(fj)
    assert main(["validate", str(fj), str(new_sheet), "--out", str(tmp_path / "v"),
                 "--quiet"]) == 0
    assert json.loads((tmp_path / "v" / "validation.json").read_text())["data"] == "SYNTHETIC"
    props = tmp_path / "p.csv"
    assert main(["properties", str(new_sheet), "--out", str(props), "--quiet"]) == 0
    assert (pd.read_csv(props)["data"] == "SYNTHETIC").all()
    assert main(["stats", str(props), "--group-by", "strain_rate_per_s", "--out",
                 str(tmp_path / "s"), "--quiet"]) == 0
    from ligfit.output.figures import mark_synthetic, pyplot

    # the mark's red pixels (#b03a48) are in every figure, and in none without the mark
    def red(png):
        img = imread(png)[..., :3]
        return int((np.abs(img - np.array([0xb0, 0x3a, 0x48]) / 255).max(axis=2) < 0.08).sum())

    figs = [tmp_path / "v" / "figures" / "validation.png",
            *sorted((tmp_path / "s" / "figures").glob("*.png"))]
    assert len(figs) > 3 and all(red(f) > 20 for f in figs), [(f.name, red(f)) for f in figs]
    fig = pyplot().figure()
    fig.savefig(tmp_path / "blank.png")
    assert red(tmp_path / "blank.png") == 0
    mark_synthetic(fig)
    fig.savefig(tmp_path / "marked.png")
    assert red(tmp_path / "marked.png") > 20
    pyplot().close(fig)
