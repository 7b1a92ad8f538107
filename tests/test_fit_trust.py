"""Fits that can be trusted (issue 14): elongation origin, intervals inside the domain,
profile likelihood, identifiability, extrapolation guards, strict FIT.json, CLI checks.

Every study here is SYNTHETIC (generated from known parameters by tests/synthetic.py) except
the three real silicone exports of the Soft Robotics Materials Database (ODbL/DbCL, copied
unchanged with their licence into tests/fixtures/vendor-samples)."""

from __future__ import annotations

import json
import math
import warnings
from dataclasses import fields
from pathlib import Path

import numpy as np
import pytest

import ligfit
from ligfit.core.errors import ExtrapolationWarning, FitError, LigfitError
from ligfit.fitting import FitResult, fit, prepare_curves
from ligfit.models.base import REGISTRY
from ligfit.predict import extrapolation_notes, predict

from .conftest import run_cli
from .synthetic import synthetic_curves, synthetic_study

TRUE = ligfit.DeVitaSlaughter(alpha=0.2, beta=2.5, K_MPa=300.0, eta_MPa_s=50.0)
START = dict(alpha=0.5, beta=2.0, K_MPa=1000.0, eta_MPa_s=70.0)
SILICONES = Path(__file__).parent / "fixtures" / "vendor-samples" / \
    "soro_materials_db_silicones_ODbL"


def _write_study(tmp_path, study, name="study"):
    """Write a SYNTHETIC Study as a CSV sheet with canonical curve files."""
    import pandas as pd

    d = tmp_path / name
    (d / "curves").mkdir(parents=True)
    rows = []
    for sp in study.specimens:
        c = sp.curve
        pd.DataFrame({"time_s": c.time_s, "elongation_mm": c.elongation_mm,
                      "force_N": c.force_N}).to_csv(d / "curves" / f"{sp.id}.csv", index=False)
        rows.append({"specimen": sp.id, "file": f"curves/{sp.id}.csv",
                     "strain_rate_per_s": sp.strain_rate_per_s, "length_mm": sp.length_mm,
                     "area_mm2": sp.area_mm2, "crosshead_mm_per_s": sp.crosshead_mm_per_s,
                     "group": sp.group})
    pd.DataFrame(rows).to_csv(d / "study.csv", index=False)
    return d / "study.csv"


# --- 1. the elongation origin -----------------------------------------------------------
def test_synthetic_3_rate_9_specimen_study_default_fit_recovers_within_2_percent():
    study, _ = synthetic_study(TRUE, seed=11)  # constant crosshead, 100 Hz, 0.3 N noise
    assert len(study) == 9
    r = fit(study, initial=START, n_starts=3)
    assert str(r.settings.origin) == "recorded"
    for name, v in TRUE.values().items():
        assert r.values()[name] == pytest.approx(v, rel=0.02), name
    assert r.goodness["r2"] >= 0.999
    assert all(c["origin_mm"] == 0.0 for c in r.curves)


def test_origin_fit_recovers_parameters_within_3_percent_and_slack_within_0_05_mm():
    study, slack = synthetic_study(TRUE, seed=12, slack_mm=(0.5, 1.5))
    r = fit(study, initial=START, origin="fit", n_starts=3)
    for name, v in TRUE.values().items():
        assert r.values()[name] == pytest.approx(v, rel=0.03), name
    found = np.array([c["origin_mm"] for c in r.curves])
    np.testing.assert_allclose(found, slack, atol=0.05)
    assert all(c["origin_stderr_mm"] > 0 for c in r.curves)
    assert str(r.settings.origin) == "fit"
    # the same curves fitted from the recorded origin are biased: the slack matters
    biased = fit(study, initial=START, n_starts=3)
    assert max(abs(biased.values()[n] / v - 1) for n, v in TRUE.values().items()) > 0.03


def test_slack_jacobian_column_matches_central_differences():
    from ligfit.fitting.problem import _Problem, _weights

    study, _ = synthetic_study(TRUE, seed=13, slack_mm=(0.5, 1.5), per_rate=1)
    curves = prepare_curves(study, max_points_per_curve=200)
    prob = _Problem(ligfit.DeVitaSlaughter, curves, list(START), {}, _weights(curves, "curve"),
                    slack=True)
    theta = prob.to_theta(TRUE.values(), np.array([0.7, 1.1, 0.9]))
    J = prob.jacobian(theta)
    for j in range(len(theta)):
        h = 1e-6 * max(abs(theta[j]), 1.0)
        tp, tm = theta.copy(), theta.copy()
        tp[j] += h
        tm[j] -= h
        num = (prob.residuals(tp) - prob.residuals(tm)) / (2 * h)
        # kinks at ΔL = s (one sample per curve) aside, the columns agree
        assert np.median(np.abs(J[:, j] - num)) <= 1e-4 * np.max(np.abs(num)) + 1e-9, j
        assert np.corrcoef(J[:, j], num)[0, 1] > 0.9999, j


def test_preload_origin_is_the_interpolated_first_reach_of_n_newtons():
    study, _ = synthetic_study(TRUE, seed=14, per_rate=1, noise_N=0.0)
    curves = prepare_curves(study, origin="preload:2", max_points_per_curve=None)
    for sp, c in zip(study.specimens, curves, strict=True):
        x, F = np.asarray(sp.curve.elongation_mm), np.asarray(sp.curve.force_N)
        i = int(np.argmax(F >= 2.0))  # first sample at or above 2 N
        x0 = x[i - 1] + (2.0 - F[i - 1]) * (x[i] - x[i - 1]) / (F[i] - F[i - 1])
        assert c.origin_mm == pytest.approx(x0, rel=1e-12)
        assert c.force_N[0] >= 2.0
        assert c.elongation_mm[0] == pytest.approx(x[i] - x0)
    r = fit(curves, initial=START)
    assert all(row["origin_mm"] == c.origin_mm for row, c in zip(r.curves, curves, strict=True))


def test_goodness_is_computed_on_exactly_the_samples_used(tmp_path):
    study, _ = synthetic_study(TRUE, seed=15, per_rate=1)
    r = fit(study, initial=START, max_points_per_curve=150)
    for row, c in zip(r.curves, r.data, strict=True):
        assert row["n"] == len(c.force_N) <= 150
        yhat = c.area_mm2 * r.model.nominal_stress_MPa(c.log_strain, c.log_strain_rate_per_s)
        res = c.force_N - yhat
        r2 = 1 - np.sum(res**2) / np.sum((c.force_N - c.force_N.mean()) ** 2)
        assert row["r2"] == pytest.approx(r2, rel=1e-9)
        assert row["rmse_N"] == pytest.approx(np.sqrt(np.mean(res**2)), rel=1e-9)
    assert r.goodness["n"] == sum(row["n"] for row in r.curves)
    d = json.loads(r.to_json())
    assert {"origin_mm", "n"} <= set(d["curves"][0]) and d["settings"]["origin"] == "recorded"


def test_fit_never_reruns_the_property_analysis(monkeypatch):
    import ligfit.properties as props

    def boom(*a, **k):
        raise AssertionError("fit re-ran the property analysis")

    monkeypatch.setattr(props, "analyze_study", boom)
    monkeypatch.setattr(props, "analyze_curve", boom)
    study, _ = synthetic_study(TRUE, seed=16, per_rate=1)
    fit(study, initial=START)
    fit(study, initial=START, mode="paper")


def test_cli_fit_origin_fit_and_manifest_origin(tmp_path):
    study, slack = synthetic_study(TRUE, seed=17, slack_mm=(0.5, 1.5), per_rate=2)
    sheet = _write_study(tmp_path, study)
    fj = tmp_path / "fit.json"
    code, out, err = run_cli("fit", str(sheet), "--origin", "fit", "--out", str(fj))
    assert code == 0, err
    d = json.loads(fj.read_text())
    assert d["settings"]["origin"] == "fit"
    np.testing.assert_allclose([c["origin_mm"] for c in d["curves"]], slack, atol=0.05)
    (tmp_path / "study.toml").write_text(f'[study]\nsheet = "{sheet.as_posix()}"\n'
                                         '[fit]\norigin = "preload:1"\n')
    code, _, err = run_cli("fit", str(tmp_path / "study.toml"), "--out", str(fj), "--quiet")
    assert code == 0, err
    assert json.loads(fj.read_text())["settings"]["origin"] == "preload:1"
    code, _, err = run_cli("fit", str(sheet), "--origin", "preload:-1", "--out", str(fj))
    assert code == 2 and "preload:N" in err


def test_time_that_does_not_increase_is_refused_naming_specimen_and_row(tmp_path):
    import pandas as pd

    study, _ = synthetic_study(TRUE, seed=18, per_rate=1)
    sheet = _write_study(tmp_path, study)
    f = sheet.parent / "curves" / f"{study.specimens[1].id}.csv"
    df = pd.read_csv(f)
    df.loc[40, "time_s"] = df.loc[38, "time_s"]  # a repeated/decreasing time stamp
    df.to_csv(f, index=False)
    code, _, err = run_cli("fit", str(sheet), "--rate", "measured", "--out",
                           str(tmp_path / "f.json"))
    assert code == 2, err
    assert study.specimens[1].id in err and "data row 41" in err
    assert not (tmp_path / "f.json").exists()


# --- 2. intervals inside the domain -------------------------------------------------------
def _ends_inside(r):
    table = {p.name: p for p in r.model.parameter_table}
    for name, p in r.parameters.items():
        for key in ("ci95", "asymptotic_ci95", "profile_ci95", "bootstrap_ci95"):
            for e in p.get(key) or []:
                if e is not None:
                    assert table[name].lower <= e <= table[name].upper, (r.model.name, name,
                                                                         key, e)


def _silicone_study(tmp_path):
    files = {"EF30": "Ecoflex 00-30.csv", "DS10": "Dragon Skin 10 MEDIUM.csv",
             "EF35": "Ecoflex 00-35 FAST.csv"}
    lines = ["specimen,file,group,strain_rate_per_s"]
    # 450 mm/min on a 33 mm gauge (the exports' own metadata): 0.227 1/s
    lines += [f"{k},{(SILICONES / v).as_posix()},{v[:-4]},0.227" for k, v in files.items()]
    (tmp_path / "silicones.csv").write_text("\n".join(lines) + "\n")
    return ligfit.load_study(tmp_path / "silicones.csv")


@pytest.mark.slow
@pytest.mark.parametrize("model", list(REGISTRY))
def test_no_interval_leaves_its_parameter_bounds_on_real_silicone_exports(model, tmp_path):
    st = _silicone_study(tmp_path)
    r = fit(st, model, n_starts=2)
    _ends_inside(r)
    # the real exports' broken time stamps ("40.9" then "40.10") are reported, not re-sorted
    assert any("time does not increase" in w for w in r.warnings)
    assert any("not determined by rate" in w for w in r.warnings) or not \
        r.model.rate_parameters  # one rate: no rate spread


@pytest.mark.slow
@pytest.mark.parametrize("model", list(REGISTRY))
def test_no_interval_leaves_its_parameter_bounds_on_the_demo(model):
    from ligfit.datasets import demo_study_path

    r = fit(ligfit.load_study(demo_study_path()), model, max_points_per_curve=60)
    _ends_inside(r)


def test_no_interval_leaves_its_bounds_on_the_demo_with_profile_intervals():
    from ligfit.datasets import demo_study_path

    st = ligfit.load_study(demo_study_path())
    for origin, intervals in (("recorded", "profile"), ("fit", "asymptotic")):
        r = fit(st, max_points_per_curve=200, origin=origin, intervals=intervals)
        _ends_inside(r)
        for p in r.parameters.values():
            assert p.ci95[0] is None or p.ci95[0] > 0  # never a negative positive parameter


def test_domain_interval_scales_by_hand():
    from ligfit.fitting import domain_interval

    # log scale: value ×/÷ exp(t·SE/value)
    lo, hi = domain_interval(2.0, 0.1, 1.96, 0.0, 1e7, "log")
    assert (lo, hi) == pytest.approx((2.0 / math.exp(0.098), 2.0 * math.exp(0.098)))
    # logit on (0, 0.49): u = ln(v/(0.49 − v)), SE_u = SE·0.49/(v(0.49 − v))
    v, se = 0.3, 0.02
    u = math.log(v / (0.49 - v))
    su = se * 0.49 / (v * (0.49 - v))
    lo, hi = domain_interval(v, se, 1.96, 0.0, 0.49, "logit")
    assert lo == pytest.approx(0.49 / (1 + math.exp(-(u - 1.96 * su))))
    assert hi == pytest.approx(0.49 / (1 + math.exp(-(u + 1.96 * su))))
    assert domain_interval(0.3, 5.0, 1.96, 0.0, 0.49, "logit")[1] is None  # reaches the bound
    assert domain_interval(1.0, 1e4, 1.96, 0.0, 1e7, "log") == [None, None]  # undetermined


def test_profile_intervals_agree_with_asymptotic_on_a_well_determined_problem():
    curves = synthetic_curves(TRUE, noise_N=1.0, seed=21, per_rate=3)
    r = fit(curves, initial=START, intervals="profile")
    for name, p in r.parameters.items():
        a, pr = p.asymptotic_ci95, p.profile_ci95
        # 9 specimens: ci95 is the cluster-robust one, the profile its white-noise interval
        assert p.white_ci95 == pr and p.white_ci_method == "profile"
        for ea, ep in zip(a, pr, strict=True):
            half_a = abs(ea - p.value)
            assert abs(ep - p.value) == pytest.approx(half_a, rel=0.10), name


def test_profile_interval_is_open_ended_on_the_alpha_K_degenerate_problem():
    # alpha 3 at 15 % strain: almost no fibre is recruited, K and alpha trade off along z ≪ 1
    true = ligfit.DeVitaSlaughter(alpha=3.0, beta=2.0, K_MPa=3000.0, eta_MPa_s=200.0)
    curves = synthetic_curves(true, noise_N=1.0, seed=3, max_strain=0.15, per_rate=3)
    r = fit(curves, initial=dict(alpha=1.0, beta=2.0, K_MPa=500.0, eta_MPa_s=30.0),
            intervals="profile", max_strain=0.15)
    assert None in r.parameters["alpha"].profile_ci95
    assert r.parameters["alpha"].asymptotic_ci95 == [None, None]
    assert "alpha" in r.identifiability["statement"].split(";")[-1] or \
        "alpha" in r.identifiability["statement"]
    _ends_inside(r)


# --- bootstrap --------------------------------------------------------------------------
def test_paper_mode_bootstrap_rebuilds_average_curves_and_has_nonzero_width():
    study, _ = synthetic_study(TRUE, seed=22, noise_N=0.3)
    # specimen-to-specimen variation: scale each specimen's force by its own factor
    from ligfit.io.curve import Curve
    from ligfit.io.specimen import Specimen
    from ligfit.io.study import Study

    rng = np.random.default_rng(0)
    specs = [Specimen(id=s.id, curve=Curve(s.curve.elongation_mm,
                                           s.curve.force_N * rng.uniform(0.8, 1.2),
                                           s.curve.time_s), length_mm=s.length_mm,
                      area_mm2=s.area_mm2, strain_rate_per_s=s.strain_rate_per_s,
                      crosshead_mm_per_s=s.crosshead_mm_per_s, group=s.group)
             for s in study.specimens]
    st = Study(specimens=tuple(specs), synthetic=True)
    r = fit(st, mode="paper", initial=START, bootstrap=20, workers=1, seed=3)
    b = r.settings.bootstrap
    assert b is not None
    assert b.resamples == 20 and 0 < b.converged <= 20
    assert "average curves rebuilt" in b.scheme
    for name in ("beta", "K_MPa"):
        lo, hi = r.parameters[name].bootstrap_ci95
        assert hi - lo > 1e-6 * abs(r.values()[name])
    with pytest.raises(FitError, match="at least 20 resamples"):
        fit(st, mode="paper", bootstrap=3)


def test_bootstrap_returns_a_new_result_and_the_cli_refuses_b_3(tmp_path):
    from ligfit.datasets import demo_study_path

    code, _, err = run_cli("fit", str(demo_study_path()), "--bootstrap", "3", "--out",
                           str(tmp_path / "x.json"))
    assert code == 2 and "must be 0 or a whole number in [20, 10000]" in err
    assert not (tmp_path / "x.json").exists()


# --- 3. identifiability, bounds -------------------------------------------------------------
def test_parameter_within_0_1_percent_of_a_bound_is_flagged():
    curves = synthetic_curves(TRUE, noise_N=1.0, seed=23, per_rate=2)
    r = fit(curves, initial=dict(alpha=0.35, beta=2.5, K_MPa=300, eta_MPa_s=50),
            bounds={"alpha": (0.3, 5.0)})  # the truth 0.2 is outside: alpha goes to 0.3
    assert r.parameters["alpha"].at_bound == "lower"
    assert any("alpha is at its lower bound" in w for w in r.warnings)
    assert r.parameters["beta"].at_bound is None
    from ligfit.fitting.design import at_bound

    assert at_bound(9.9999, 0.0, 10.0, 0.1) == "upper"  # qlv-fung's C = 9.9999 at 10
    assert at_bound(9.98, 0.0, 10.0, 0.1) is None


def test_single_rate_study_says_eta_is_not_determined_by_rate():
    curves = synthetic_curves(TRUE, rates=(0.03,), noise_N=1.0, seed=24, per_rate=4)
    r = fit(curves, initial=START)
    assert "eta_MPa_s is not determined by rate" in r.identifiability["statement"]


def test_curve_with_negative_r2_is_flagged_by_name():
    curves = synthetic_curves(TRUE, noise_N=1.0, seed=25, per_rate=2)
    from dataclasses import replace

    odd = replace(curves[0], specimen="ODD-ONE", force_N=curves[0].force_N[::-1].copy())
    r = fit([odd, *curves[1:]], initial=START)
    assert any(w.startswith("curve ODD-ONE") and "R²" in w for w in r.warnings)


# --- 4. guards on prediction and validation ------------------------------------------------
def test_extrapolation_warning_at_10x_top_rate_and_beyond_max_strain_absent_inside():
    curves = synthetic_curves(TRUE, noise_N=1.0, seed=26, per_rate=1)
    r = fit(curves, initial=START)
    with pytest.warns(ExtrapolationWarning, match="extrapolation"):
        sim = predict(r, 3.0, 0.3)  # 10 x the top fitted rate 0.3
    assert sim.meta["extrapolated"]
    with pytest.warns(ExtrapolationWarning, match="extrapolation"):
        assert predict(r, 0.03, 0.4).meta["extrapolated"]  # beyond the fitted max_strain
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        inside = predict(r, 0.1, 0.25)
    assert not inside.meta["extrapolated"] and inside.meta["warnings"] == []
    assert extrapolation_notes(r, 0.5, 0.3) == []  # within a factor of 2 of 0.3


def test_prediction_figure_labels_an_extrapolated_rate_as_such():
    from ligfit.output.figures import plot_predictions, pyplot

    r = fit(synthetic_curves(TRUE, noise_N=1.0, seed=26, per_rate=1), initial=START)
    ax = plot_predictions(r, [0.1, 3.0], 0.3)  # fitted 0.003-0.3 1/s: 3 is 10 x the top
    labels = ax.get_legend_handles_labels()[1]
    assert "3 s⁻¹ (extrapolation)" in labels and "0.1 s⁻¹ (predicted)" in labels
    assert "0.3 s⁻¹ (tested)" in labels
    pyplot().close(ax.figure)


def test_predict_cli_writes_extrapolated_and_warns(tmp_path):
    import pandas as pd

    curves = synthetic_curves(TRUE, noise_N=1.0, seed=27, per_rate=1)
    fj = tmp_path / "fit.json"
    fit(curves, initial=START).to_json(fj)
    out = tmp_path / "p.csv"
    code, _, err = run_cli("predict", str(fj), "--strain-rate", "3", "--area-mm2", "50",
                           "--length-mm", "30", "--out", str(out))
    assert code == 0, err
    assert "extrapolation" in err
    assert pd.read_csv(out)["extrapolated"].all()
    side = json.loads(Path(f"{out}.json").read_text())
    assert side["extrapolated"] is True and "extrapolation" in side["warnings"][0]
    code, _, err = run_cli("predict", str(fj), "--strain-rate", "0.1", "--area-mm2", "50",
                           "--length-mm", "30", "--out", str(out))
    assert code == 0 and "extrapolation" not in err
    assert not pd.read_csv(out)["extrapolated"].any()


def test_leave_one_rate_out_verdict_in_words():
    import pandas as pd

    from ligfit.fitting import loro_verdict

    lo = pd.DataFrame({"model": "m", "held_out_group": ["0.003", "0.03", "0.3"],
                       "r2": [0.99, 0.95, -0.2], "nrmse": [0.02, 0.15, 0.3]})
    v = loro_verdict(lo)
    assert "fails to predict" in v and "0.03" in v and "0.3 (NRMSE 0.300, R² -0.200)" in v
    assert "0.003" not in v.split("rate(s)")[1]
    comp = pd.DataFrame({"model": ["m", "simple"], "n_parameters": [4, 2],
                         "held_out_nrmse_mean": [0.157, 0.05]})
    assert "simple (2 parameters" in loro_verdict(lo, comp)
    ok = pd.DataFrame({"model": "m", "held_out_group": ["a"], "r2": [0.99], "nrmse": [0.01]})
    assert "predicts every held-out rate" in loro_verdict(ok)


@pytest.mark.slow
def test_analyze_report_has_fit_warnings_verdict_and_comparison_r2_of_the_main_fit(tmp_path):
    from ligfit.pipeline import run

    study, _ = synthetic_study(TRUE, seed=28, per_rate=2)
    o = run(study)
    main = o.comparison[o.comparison["model"] == "devita-slaughter"].iloc[0]
    assert main["r2"] == o.fit.goodness["r2"]
    assert o.fit.settings.intervals == "profile"  # default in analyze for <= 6 parameters
    assert o.fit_notes and o.fit_notes[0].startswith("leave-one-rate-out:")
    assert "extrapolated" in o.predictions.columns
    # issue 28: the default rates end a decade above the top tested rate (0.3 -> 3 1/s)
    top = o.predictions["strain_rate_per_s"] == 3.0
    assert top.any() and o.predictions.loc[top, "extrapolated"].all()
    from ligfit.output.report import render_report

    html = render_report(o, {}, [])
    assert "leave-one-rate-out:" in html and "extrapolation" in html
    for w in o.fit_paper.warnings if o.fit_paper else []:
        assert w.split(":")[0] in html


def test_paper_mode_averages_within_each_group_and_rate():
    from ligfit.fitting import paper_curves
    from ligfit.io.specimen import Specimen
    from ligfit.io.study import Study

    study, _ = synthetic_study(TRUE, seed=29, per_rate=2)
    # two treatments, each tested at all three rates: group is not the rate
    specs = [Specimen(id=s.id, curve=s.curve, length_mm=s.length_mm, area_mm2=s.area_mm2,
                      strain_rate_per_s=s.strain_rate_per_s,
                      crosshead_mm_per_s=s.crosshead_mm_per_s,
                      group="treated" if i % 2 else "control")
             for i, s in enumerate(study.specimens)]
    st = Study(specimens=tuple(specs), synthetic=True)
    pc = paper_curves(st, max_strain=0.3)
    cells = {(c.group, c.strain_rate_per_s) for c in pc}
    assert len(pc) == 6 and len(cells) == 6
    assert all(c.n_specimens == 1 for c in pc)
    assert pc[0].length_mm == pytest.approx(np.mean([s.length_mm for s in specs]))


# --- 5. strict, lossless FIT.json ----------------------------------------------------------
def _result():
    curves = synthetic_curves(TRUE, noise_N=1.0, seed=30, per_rate=1)
    return fit(curves, initial=START, intervals="profile")


def test_round_trip_keeps_every_field(tmp_path):
    r = _result()
    p = tmp_path / "fit.json"
    r.to_json(p)
    back = FitResult.from_json(p)
    for f in fields(FitResult):
        if f.name == "data":
            continue
        a, b = getattr(r, f.name), getattr(back, f.name)
        if f.name == "model":
            assert a.values() == b.values() and a.name == b.name
        elif isinstance(a, float):
            assert (math.isnan(a) and math.isnan(b)) or a == b, f.name
        else:
            assert json.dumps(a, default=lambda o: o.to_dict(), sort_keys=True) == \
                json.dumps(b, default=lambda o: o.to_dict(), sort_keys=True), f.name
    assert back.nfev == r.nfev > 0 and back.aic == r.aic
    assert back.to_json() == r.to_json()


@pytest.mark.parametrize("edit, message", [
    (lambda d: d["parameters"].pop("beta"), "'beta' is missing"),
    (lambda d: d["parameters"]["beta"].update(value="2"), "beta.value must be a number"),
    (lambda d: d["parameters"]["beta"].update(value=True), "beta.value must be a number"),
    (lambda d: d["parameters"]["beta"].update(value=-1.0), "outside its domain"),
    (lambda d: d.update(model="devita-slaugter"), "did you mean"),
    (lambda d: d["settings"].pop("reference_area_mm2"), "reference_area_mm2"),
])
def test_from_json_refuses_what_it_would_have_to_guess(tmp_path, edit, message):
    d = json.loads(_result().to_json())
    edit(d)
    p = tmp_path / "bad.json"
    p.write_text(json.dumps(d))
    with pytest.raises(LigfitError, match=message):
        FitResult.from_json(p)
    code, _, err = run_cli("predict", str(p), "--strain-rate", "0.1")
    assert code == 2 and len(err.strip().splitlines()) == 1 and "bad.json" in err


# --- CLI numbers ----------------------------------------------------------------------------
@pytest.mark.parametrize("args, message", [
    (["--bootstrap", "-1"], "bootstrap"),
    (["--starts", "0"], "starts"),
    (["--weight", "NOBODY=2"], "no specimen, group or rate"),
    (["--weight", "0.03=-1"], "a weight in [0, 1e6]"),
    (["--weight", "0.03=nan"], "finite"),
    (["--fix", "alpha=0.2", "--fix", "beta=2.5", "--fix", "K_MPa=300", "--fix",
      "eta_MPa_s=50"], "nothing to fit"),
    (["--origin", "zero"], "origin"),
])
def test_cli_fit_numbers_are_checked_with_exit_2(tmp_path, args, message):
    study, _ = synthetic_study(TRUE, seed=31, per_rate=1)
    sheet = _write_study(tmp_path, study)
    code, _, err = run_cli("fit", str(sheet), *args, "--out", str(tmp_path / "f.json"))
    assert code == 2, err
    assert message in err and "internal error" not in err
    assert not (tmp_path / "f.json").exists()


def test_relative_errors_read_as_numbers():
    from ligfit.core.formats import format_relative

    assert format_relative(34.0) == "> 1000 %"
    assert format_relative(0.031) == "3.1 %"
    assert format_relative(float("inf")) == "n/a"


def test_a_predicted_force_that_decreases_along_a_ramp_is_said():
    from dataclasses import dataclass

    from ligfit.models.base import Model, Parameter

    @dataclass(frozen=True)
    class Softening(Model):  # SYNTHETIC: stress peaks at strain 1/B then falls
        A_MPa: float = 1.0
        B: float = 10.0
        name = "softening (test only)"
        parameter_table = (Parameter("A_MPa", "MPa", 1.0, 0.0, 1e3, ""),
                           Parameter("B", "", 10.0, 0.1, 100.0, ""))

        def nominal_stress_MPa(self, log_strain, log_strain_rate_per_s):
            e = np.asarray(log_strain, float)
            return self.A_MPa * e * np.exp(-self.B * e) + 0 * np.asarray(log_strain_rate_per_s)

    m = Softening()
    r = FitResult(model=m, parameters={k: {"value": v, "stderr": 0.0, "ci95": [v, v],
                                           "unit": ""} for k, v in m.values().items()},
                  correlation={}, goodness={}, curves=[],
                  settings={"reference_area_mm2": 50.0, "reference_length_mm": 30.0,
                            "max_strain": 0.3, "rates_per_s": [0.01, 0.1]})
    with pytest.warns(UserWarning, match="decreases with elongation"):
        sim = predict(r, 0.05, 0.3)
    assert not sim.meta["extrapolated"]
    # the peak of e·exp(−10 e) is at e = 0.1, i.e. ΔL = 30·(e^0.1 − 1) = 3.16 mm
    first = float(sim.meta["warnings"][0].split("from ")[1].split(" mm")[0])
    assert first == pytest.approx(30 * math.expm1(0.1), abs=0.05)
    ok = ligfit.DeVitaSlaughter()
    r2 = FitResult(model=ok, parameters={k: {"value": v, "stderr": 0.0, "ci95": [v, v],
                                             "unit": ""} for k, v in ok.values().items()},
                   correlation={}, goodness={}, curves=[], settings=r.settings)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert predict(r2, 0.05, 0.3).meta["warnings"] == []


def _demo_profile_fit(monkeypatch):
    """The SYNTHETIC demo study's fit with profile intervals, its analyses, and the arguments
    its profile_intervals call received."""
    import ligfit.fitting.core as core
    from ligfit.datasets.demo import demo_study_path
    from ligfit.properties import analyze_study, study_settings

    study = ligfit.load_study(demo_study_path()).included()
    analyses = analyze_study(study, study_settings(study))
    seen = {}
    real = core.profile_intervals

    def spy(*args, **kwargs):
        seen["args"] = args
        return real(*args, **kwargs)

    monkeypatch.setattr(core, "profile_intervals", spy)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        r = fit(study, analyses=analyses, n_starts=3, intervals="profile")
    return study, analyses, r, seen["args"]


def test_profile_interval_ends_are_the_profile_crossings_on_the_demo(monkeypatch):
    """The demo's profile is far from quadratic along the α–K ridge: one interpolation over
    the last step put the upper α and K ends 17 % and 15 % too far out.  Each end must be
    where RSS − RSS_min reaches s²·t², found here independently by walking the profile in
    1/40 steps (each refit warm-started from the last) and interpolating the fine step."""
    import scipy.stats as sps

    from ligfit.fitting.problem import _Problem
    from ligfit.fitting.uncertainty import _sub_fit

    _, _, r, args = _demo_profile_fit(monkeypatch)
    cls, curves, free, fixed, w, slack, theta, tlo, thi, rss_min, s2, dof, _ = args
    prob = _Problem(cls, curves, free, fixed, w, slack)
    thr = s2 * float(sps.t.ppf(0.975, dof)) ** 2
    for name in ("alpha", "K_MPa"):
        j = free.index(name)
        others = [i for i in range(len(theta)) if i != j]
        sub_free = [n for n in free if n != name]
        end = r.parameters[name].profile_ci95[1]
        stop = math.log(end) - theta[j]  # both are fitted on a log scale
        start, prev = theta[others], (theta[j], -thr)
        def excess(u, x0, j=j, name=name, sub_free=sub_free, others=others):
            pv = prob.to_params(np.concatenate([theta[:j], [u], theta[j + 1:]]))
            rss, x, _ = _sub_fit(cls, curves, sub_free, {**fixed, name: pv[name]}, w, slack,
                                 x0, tlo[others], thi[others])
            return rss - rss_min - thr, x

        for t in np.linspace(0.0, 1.5, 61)[1:]:
            u = theta[j] + t * stop
            d, x = excess(u, start)
            if d >= 0:
                uc = prev[0] + (u - prev[0]) * (-prev[1]) / (d - prev[1])
                break
            start, prev = x, (u, d)
        else:
            pytest.fail(f"the profile of {name} never reached the threshold")
        assert end == pytest.approx(math.exp(uc), rel=0.005), name
        # closer than the fine step can tell: the crossing lies within 0.05 % of the end
        assert excess(math.log(end * (1 - 5e-4)), start)[0] < 0 <= \
            excess(math.log(end * (1 + 5e-4)), start)[0], name


def test_profile_walk_aims_past_the_crossing_and_doubles_where_its_aim_fell_short():
    """_next_step: on a profile whose excess grows linearly (−1 at the optimum, −0.5 one step
    out) the chord reaches zero one step further; the walk aims 1.25 of that.  Never
    shorter than the last step, at most twice it; doubled after an aimed step that fell
    short, and where the excess did not grow."""
    from ligfit.fitting.uncertainty import WALK_OVERSHOOT, _next_step

    assert WALK_OVERSHOOT == 1.25
    assert _next_step(1.0, (0.0, -1.0), (1.0, -0.5), False) == (pytest.approx(1.25), True)
    assert _next_step(1.0, (0.0, -1.0), (-1.0, -0.5), False)[0] == pytest.approx(1.25)
    assert _next_step(1.0, (0.0, -1.0), (1.0, -0.9), False) == (2.0, True)  # at most double
    assert _next_step(1.0, (0.0, -1.0), (1.0, -0.01), False) == (1.0, True)  # never shorter
    assert _next_step(1.0, (0.0, -1.0), (1.0, -0.5), True) == (2.0, False)  # aim fell short
    assert _next_step(1.0, (0.0, -0.5), (1.0, -0.6), False) == (2.0, False)  # no chord
    assert _next_step(1.0, (0.0, -1.0), (1.0, math.nan), False) == (2.0, False)


def test_profile_walk_finds_the_end_of_a_profile_that_flattens_before_it_crosses(monkeypatch):
    """A saturating profile, √(RSS − RSS_min) = s·t·1.001·(1 − e^(−d/10)) at d standard
    errors from the optimum, crosses s·t at d = 10 ln 1001 = 69.1 SE (hand calculation): the
    chord keeps predicting a crossing just ahead.  A walk that only aimed (and shortened
    its steps) ran out of steps there and left every end open; each must be found, where
    the excess is within the crossing tolerance."""
    import ligfit.fitting.uncertainty as unc
    from ligfit.models.devita import DeVitaSlaughter

    se = 0.01

    def flattening(prob, curves, sub_free, fixed, w, slack, theta, j, lo, hi, rss_min,
                   target, u, x0):
        d = abs(u - theta[j]) / se
        return target * (-1 + 1.001 * (1 - math.exp(-d / 10))), x0

    from ligfit.datasets.demo import demo_study_path

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        curves = prepare_curves(ligfit.load_study(demo_study_path()).included(), None, 0.15,
                                "auto", None)
    monkeypatch.setattr(unc, "_profile_excess", flattening)
    free = ["alpha", "beta", "K_MPa", "eta_MPa_s"]
    w = np.ones(len(curves))
    prob = unc._Problem(DeVitaSlaughter, curves, free, {}, w, False)
    theta = prob.to_theta({"alpha": 0.2, "beta": 1.7, "K_MPa": 60.0, "eta_MPa_s": 50.0})
    tlo = np.array([math.log(1e-3), math.log(0.2), math.log(1e-3), 0.0])
    thi = np.array([math.log(50), math.log(20), math.log(1e7), 1e7])
    ends = unc.profile_intervals(DeVitaSlaughter, curves, free, {}, w, False, theta, tlo, thi,
                               0.0, 1.0, 100, np.full(4, se))
    for i, name in enumerate(free):
        lo_end, hi_end = ends[name]
        assert lo_end is not None and hi_end is not None, name
        for sign, v in ((-1, lo_end), (1, hi_end)):
            d = sign * ((math.log(v) if prob.log[i] else v) - theta[i]) / se
            # this flat, √(RSS − RSS_min) is within the crossing tolerance (0.3 % of s·t)
            # anywhere beyond 55 SE (it never exceeds s·t by more than 0.1 %)
            assert d > 55, (name, d)
            assert abs(-1 + 1.001 * (1 - math.exp(-d / 10))) <= 0.003, (name, d)


def test_profile_crossing_solver_on_known_profiles():
    """_crossing on profiles with a known crossing: a curved one, one whose outside refit
    failed (inf), and one it cannot finish in the trials allowed (then the outside end, so
    that an interval is never narrower than the profile's)."""
    from ligfit.fitting.uncertainty import _crossing

    def curved(u, x):  # √ΔRSS = u √(1 + u²) reaches 2 at u = √((√17 − 1)/2)
        return u * math.sqrt(1 + u * u) - 2.0, x

    root = math.sqrt((math.sqrt(17.0) - 1.0) / 2.0)
    u = _crossing(curved, (1.0, curved(1.0, 0)[0], None), (3.0, curved(3.0, 0)[0]), 2.0, 8,
                  0.003, (0.0, -2.0))
    assert u == pytest.approx(root, rel=1e-4)

    def failed_outside(u, x):
        return (math.inf if u > 1.5 else u - 1.0), x

    assert _crossing(failed_outside, (0.5, -0.5, None), (2.0, math.inf), 1.0, 8, 0.003,
                     (0.25, -0.75)) == pytest.approx(1.0, abs=0.003)

    def steep(u, x):
        return u ** 4 - 1.0, x

    u = _crossing(steep, (0.5, steep(0.5, 0)[0], None), (8.0, steep(8.0, 0)[0]), 1.0, 3,
                  0.003, None)
    assert steep(u, 0)[0] >= 0  # not converged in 3 trials: an outside point


def test_profile_refits_solving_for_k_and_eta_equal_full_refits_on_the_demo(monkeypatch):
    """K and η enter the De Vita–Slaughter stress linearly (P = K G + η ε̇ F on loading):
    a profile refit solves for them by linear least squares and searches the others only.
    It must reach the same minimum as the full three-parameter refit, at held values of each
    parameter out to the profile's ends, and give the same interval ends."""
    from ligfit.fitting.problem import _Problem
    from ligfit.fitting.uncertainty import _projected_sub_fit, _sub_fit
    from ligfit.models.devita import DeVitaSlaughter

    study, analyses, r, args = _demo_profile_fit(monkeypatch)
    cls, curves, free, fixed, w, slack, theta, tlo, thi, *_ = args
    prob = _Problem(cls, curves, free, fixed, w, slack)
    for j, name in enumerate(free):
        others = [i for i in range(len(theta)) if i != j]
        sub_free = [n for n in free if n != name]
        lo_end, hi_end = r.parameters[name].profile_ci95
        for v in (lo_end, hi_end, float(np.sqrt(lo_end * hi_end))):
            u = math.log(v) if prob.log[j] else v
            pv = prob.to_params(np.concatenate([theta[:j], [u], theta[j + 1:]]))
            held = {**fixed, name: pv[name]}
            sub = _Problem(cls, curves, sub_free, held, w, slack)
            projected, _ = _projected_sub_fit(sub, theta[others], tlo[others], thi[others])
            assert projected is not None, name
            with monkeypatch.context() as m:
                m.setattr(DeVitaSlaughter, "linear_parameters", ())
                full, _, _ = _sub_fit(cls, curves, sub_free, held, w, slack, theta[others],
                                      tlo[others], thi[others])
            assert projected[0] == pytest.approx(full, rel=1e-9), (name, v)
    monkeypatch.setattr(DeVitaSlaughter, "linear_parameters", ())
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        r_full = fit(study, analyses=analyses, n_starts=3, intervals="profile")
    for name in free:
        assert r.parameters[name].profile_ci95 == pytest.approx(
            r_full.parameters[name].profile_ci95, rel=1e-6), name


@pytest.mark.parametrize("which", ["demo", "one rate"])
def test_fit_solving_for_k_and_eta_first_reaches_the_full_fits_optimum(which, monkeypatch):
    """Each start of a De Vita–Slaughter fit first searches α and β with K and η solved by
    linear least squares (variable projection), then polishes all four.  It must reach the
    optimum of the same fit without that stage (``linear_parameters`` emptied): RMSE to 1e-8
    (relative), the parameters the data determine to 1e-4, in fewer evaluations.  On the
    SYNTHETIC demo (three rates) and on a SYNTHETIC one-rate study, where η is barely
    determined and the four-parameter fit crawls along it."""
    from ligfit.models.devita import DeVitaSlaughter

    if which == "demo":
        from ligfit.datasets.demo import demo_study_path

        study = ligfit.load_study(demo_study_path()).included()
    else:
        study, _ = synthetic_study(DeVitaSlaughter(alpha=0.08, beta=1.6, K_MPa=40.0,
                                                   eta_MPa_s=30.0), rates=(0.03,),
                                   per_rate=2, noise_N=0.5, seed=3)
    evaluations = [0]  # of the model's stress or its gradient, however they are asked for
    for method in ("nominal_stress_MPa", "stress_gradient"):
        real = getattr(DeVitaSlaughter, method)

        def counted(self, *args, _real=real, **kwargs):
            evaluations[0] += 1
            return _real(self, *args, **kwargs)

        monkeypatch.setattr(DeVitaSlaughter, method, counted)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        r = fit(study, n_starts=3)
        projected, evaluations[0] = evaluations[0], 0
        with monkeypatch.context() as m:
            m.setattr(DeVitaSlaughter, "linear_parameters", ())
            full = fit(study, n_starts=3)
    assert r.goodness["rmse_N"] == pytest.approx(full.goodness["rmse_N"], rel=1e-8)
    for name in ("alpha", "beta", "K_MPa") + (("eta_MPa_s",) if which == "demo" else ()):
        assert r.parameters[name].value == pytest.approx(full.parameters[name].value,
                                                         rel=1e-4), name
    assert projected < evaluations[0], (projected, evaluations[0])


def test_a_fits_evaluation_budget_covers_both_stages_of_its_starts():
    """max_nfev bounds the projection stage and the polish together: a budget of 3 on the
    SYNTHETIC demo ends not converged, and says so."""
    from ligfit.datasets.demo import demo_study_path

    study = ligfit.load_study(demo_study_path()).included()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        r = fit(study, n_starts=1, max_nfev=3)
        ok = fit(study, n_starts=1)
    assert not r.success and "maximum number of function evaluations (3)" in r.message
    assert ok.success and ok.nfev <= 400
