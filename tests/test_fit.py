"""Global fitting: parameter recovery from SYNTHETIC data, identifiability in the paper's
regime, prediction, validation and the fit CLI."""

from __future__ import annotations

import json

import numpy as np
import pytest

import ligfit
from ligfit.fitting import FitResult, fit, leave_one_rate_out
from ligfit.predict import predict
from ligfit.report import fit_report

from .conftest import run_cli
from .synthetic import synthetic_curves

RECOVERY = [
    (ligfit.DeVitaSlaughter(alpha=0.2, beta=2.5, K_MPa=300.0, eta_MPa_s=50.0),
     dict(alpha=0.5, beta=2.0, K_MPa=1000.0, eta_MPa_s=70.0), None),
    (ligfit.Blankevoort(E_MPa=60.0, transition_strain=0.08, damping_MPa_s=2.0),
     dict(E_MPa=100.0, transition_strain=0.05, damping_MPa_s=0.5), None),
    (ligfit.Exponential(A_MPa=2.0, B=8.0), dict(A_MPa=1.0, B=5.0), None),
    # QLV from constant-rate ramps: the long relaxation pair is weakly determined
    (ligfit.QLV(A_MPa=2.0, B=6.0, g1=0.3, tau1_s=1.0, g2=0.2, tau2_s=50.0),
     dict(A_MPa=1.0, B=8.0, g1=0.2, tau1_s=3.0, g2=0.1, tau2_s=20.0),
     {"g2", "tau2_s", "tau1_s"}),
    # Fung's box spectrum: its limits are weakly determined by ramps to failure
    (ligfit.QLVFung(A_MPa=2.0, B=6.0, C=0.2, tau1_s=0.1, tau2_s=100.0),
     dict(A_MPa=1.0, B=8.0, C=0.1, tau1_s=0.3, tau2_s=50.0), {"tau1_s", "tau2_s"}),
]


@pytest.mark.slow
@pytest.mark.parametrize("true, start, weak", RECOVERY, ids=[m.name for m, _, _ in RECOVERY])
def test_synthetic_three_rate_study_recovers_parameters_within_2_percent(true, start, weak):
    curves = synthetic_curves(true, noise_N=1.0, seed=1)
    r = fit(curves, true.name, initial=start, n_starts=3)
    assert r.success
    for name, v in true.values().items():
        if weak and name in weak:  # weakly determined: the truth lies within 4 SE
            p = r.parameters[name]
            assert abs(p["value"] - v) < 4 * p["stderr"], name
            continue
        assert r.values()[name] == pytest.approx(v, rel=0.02), name
        lo, hi = r.parameters[name]["ci95"]
        assert lo < r.values()[name] < hi
    if weak:  # reported as less determined than the elastic parameters
        rel = {n: p["stderr"] / p["value"] for n, p in r.parameters.items()}
        assert min(rel[n] for n in weak) > 5 * max(rel[n] for n in rel if n not in weak)
    assert r.goodness["r2"] > 0.99
    assert len(r.curves) == 18


def test_paper_regime_states_identifiability_in_words_from_singular_values():
    paper = ligfit.DeVitaSlaughter()  # alpha 1.14: ~5 % of fibres taut at 30 % strain
    curves = synthetic_curves(paper, noise_N=3.0, seed=2)
    r = fit(curves, initial=dict(alpha=0.8, beta=1.8, K_MPa=500.0, eta_MPa_s=30.0))
    ident = r.identifiability
    # one statement, not a list of pairwise correlations
    assert [w for w in r.warnings if w.startswith("identifiability:")] == [
        f"identifiability: {ident['statement']}"]
    assert "the data determine 3 of the 4 free parameters" in ident["statement"]
    moved = ident["statement"].split(";")[-1]
    assert "alpha" in moved and "K_MPa" in moved and "cannot be separated" in moved
    # the determined direction count is the number of singular values above the threshold
    sigma = np.sqrt(sum(c["rmse_N"] ** 2 * c["n"] for c in r.curves) / r.goodness["n"])
    assert sum(se < 0.1 for se in ident["direction_relative_se"]) == 3
    assert sigma > 0
    combo = {c["expression"].split("/")[0]: c for c in r.combinations}
    assert combo["K_MPa"]["relative_stderr"] < 0.1  # K/alpha^beta is determined
    # its value is the true model's K/alpha^beta within the stated uncertainty
    b = r.values()["beta"]
    true_combo = paper.K_MPa / paper.alpha ** b
    assert abs(combo["K_MPa"]["value"] - true_combo) < 4 * combo["K_MPa"]["stderr"]
    text = fit_report(r)
    assert "[[Identifiability]]" in text and "Best determined" in text


def test_fit_to_own_output_returns_paper_parameters_with_alpha_fixed():
    paper = ligfit.DeVitaSlaughter()
    curves = synthetic_curves(paper, noise_N=0.0, seed=3)
    r = fit(curves, fixed={"alpha": 1.14}, initial=dict(beta=1.7, K_MPa=500.0, eta_MPa_s=30.0))
    for name, v in paper.values().items():
        assert r.values()[name] == pytest.approx(v, rel=1e-6), name
    assert r.parameters["alpha"]["fixed"]


def test_result_json_round_trip_and_predict_reproduce_the_model(tmp_path):
    curves = synthetic_curves(ligfit.Exponential(A_MPa=2.0, B=8.0), noise_N=0.5)
    r = fit(curves, "exponential")
    p = tmp_path / "fit.json"
    r.to_json(p)
    d = json.loads(p.read_text())
    assert d["model"] == "exponential"
    assert set(d["parameters"]["A_MPa"]) >= {"value", "stderr", "ci95", "unit"}
    assert d["parameters"]["A_MPa"]["unit"] == "MPa"
    assert set(d["goodness"]) >= {"r2", "rmse_N", "nrmse"}
    assert d["settings"]["max_strain"] == 0.3 and d["settings"]["rate_definition"] == "crosshead"
    assert {"specimen", "strain_rate_per_s", "r2", "rmse_N"} <= set(d["curves"][0])
    back = FitResult.from_json(p)
    back.parameters["A_MPa"]["ci95"][1] = None  # as JSON stores an open-ended interval
    assert "A_MPa" in fit_report(back)
    sim = predict(back, 0.1, 0.2, area_mm2=50.0, length_mm=30.0)
    ref = 50.0 * 2.0 * np.expm1(8.0 * np.expm1(sim.log_strain))
    np.testing.assert_allclose(sim.force_N, ref, rtol=5e-3)


def test_leave_one_rate_out_predicts_held_out_rate_of_a_model_consistent_study():
    true = ligfit.DeVitaSlaughter(alpha=0.2, beta=2.5, K_MPa=300.0, eta_MPa_s=50.0)
    # noise-free and a tiny zero threshold: P ~ strain^3.5 near zero, so even 0.1 N would
    # discard the first ~9 % of the curve and shift its elongation origin
    study = _study_from_curves(synthetic_curves(true, noise_N=0.0, seed=4, per_rate=3),
                               analysis={"zero_force_N": 1e-7})
    lo = leave_one_rate_out(study, initial=dict(alpha=0.3, beta=2.2, K_MPa=400.0,
                                                eta_MPa_s=40.0))
    assert list(lo["held_out_group"]) == ["0.003", "0.03", "0.3"]
    assert (lo["nrmse"] < 0.01).all()


def _study_from_curves(curves, analysis=None):
    """Wrap SYNTHETIC FitCurves as a Study (curves start at zero force: zero point is 0)."""
    from ligfit.io.curve import Curve
    from ligfit.io.specimen import Specimen
    from ligfit.io.study import Study

    specs = []
    for c in curves:
        x = np.concatenate([[-0.2, -0.1], c.elongation_mm, [c.elongation_mm[-1] + 0.05]])
        F = np.concatenate([[0.0, 0.0], np.maximum(c.force_N, 0.0), [1.0]])
        t = np.concatenate([[-0.2, -0.1], c.elongation_mm, [c.elongation_mm[-1] + 0.05]]) / (
            c.strain_rate_per_s * c.length_mm)
        specs.append(Specimen(id=c.specimen, curve=Curve(x, F, t), length_mm=c.length_mm,
                              area_mm2=c.area_mm2, strain_rate_per_s=c.strain_rate_per_s,
                              crosshead_mm_per_s=c.strain_rate_per_s * c.length_mm,
                              group=c.group))
    return Study(specimens=tuple(specs), synthetic=True, analysis=analysis or {})


def test_fit_and_predict_cli_on_the_demo_study(tmp_path):
    from ligfit.datasets import demo_study_path

    fj = tmp_path / "fit.json"
    code, out, err = run_cli("fit", str(demo_study_path()), "--out", str(fj))
    assert code == 0, err
    assert "[[Parameters]]" in out  # the report goes to stdout unless --quiet
    d = json.loads(fj.read_text())
    assert d["settings"]["rate_definition"] == "measured"  # demo curves have a time column
    cur = tmp_path / "curve.csv"
    code, _, err = run_cli("predict", str(fj), "--strain-rate", "1", "--max-strain", "0.25",
                           "--area-mm2", "60", "--length-mm", "30", "--out", str(cur))
    assert code == 0, err
    import pandas as pd

    c = pd.read_csv(cur)
    assert list(c.columns[:4]) == ["strain_rate_per_s", "time_s", "elongation_mm", "force_N"]
    assert c["elongation_mm"].iloc[-1] == pytest.approx(7.5)
    ref = FitResult.from_json(fj).model.force_N(c["elongation_mm"], 30.0 / (30.0 + c[
        "elongation_mm"]), area_mm2=60.0, length_mm=30.0)
    np.testing.assert_allclose(c["force_N"], ref, rtol=1e-8)  # CSV keeps 10 digits


def test_average_curves_mean_and_sd_by_hand():
    from ligfit.fitting import average_curves

    true = ligfit.Exponential(A_MPa=2.0, B=8.0)
    study = _study_from_curves(synthetic_curves(true, noise_N=0.0, seed=5, per_rate=3),
                               analysis={"zero_force_N": 1e-7})
    avg = average_curves(study, max_strain=0.2, length_mm=30.0, n=50)
    g = avg[avg["group"] == "0.03"]
    x = g["elongation_mm"].to_numpy()[10]
    forces = []
    for sp in study.specimens:
        if sp.group == "0.03":
            c = sp.curve
            forces.append(np.interp(x, np.asarray(c.elongation_mm), np.asarray(c.force_N)))
    row = g.iloc[10]
    assert row["mean_force_N"] == pytest.approx(np.mean(forces), rel=1e-3)
    assert row["sd_force_N"] == pytest.approx(np.std(forces, ddof=1), rel=1e-2)
    assert row["n_specimens"] == 3


def test_specimen_bootstrap_gives_percentile_intervals_around_the_estimate():
    true = ligfit.Exponential(A_MPa=2.0, B=8.0)
    curves = synthetic_curves(true, noise_N=2.0, seed=6, per_rate=3, n=100)
    r = fit(curves, "exponential", bootstrap=40, workers=1, seed=1)
    for name in ("A_MPa", "B"):
        lo, hi = r.parameters[name]["bootstrap_ci95"]
        assert lo <= r.values()[name] <= hi
        assert r.parameters[name]["bootstrap_stderr"] > 0
    assert r.settings.bootstrap.resamples == 40
    assert "bootstrap [" in fit_report(r)


def test_fit_per_group_recovers_each_rate_own_parameters():
    from ligfit.fitting import fit_per_group

    curves = []
    for rate, A in ((0.003, 1.5), (0.03, 2.0), (0.3, 3.0)):  # rate-dependent scale, SYNTHETIC
        curves += synthetic_curves(ligfit.Exponential(A_MPa=A, B=8.0), rates=(rate,),
                                   noise_N=0.0, per_rate=2)
    study = _study_from_curves(curves, analysis={"zero_force_N": 1e-7})
    per = fit_per_group(study, "exponential")
    assert list(per) == ["0.003", "0.03", "0.3"]
    for g, A in (("0.003", 1.5), ("0.03", 2.0), ("0.3", 3.0)):
        assert per[g].values()["A_MPa"] == pytest.approx(A, rel=0.02)
        assert per[g].values()["B"] == pytest.approx(8.0, rel=0.02)


def test_fit_cli_paper_mode_with_a_fixed_parameter(tmp_path):
    from ligfit.datasets import demo_study_path

    fj = tmp_path / "fit.json"
    code, out, err = run_cli("fit", str(demo_study_path()), "--mode", "paper", "--fix",
                             "alpha=1.14", "--out", str(fj), "--quiet")
    assert code == 0, err
    d = json.loads(fj.read_text())
    assert d["settings"]["mode"] == "paper" and d["parameters"]["alpha"]["fixed"]
    assert d["parameters"]["alpha"]["value"] == 1.14
    # the study's own mean length and area (the paper's 30 mm was its mean)
    st = ligfit.load_study(demo_study_path())
    assert d["settings"]["reference_length_mm"] == pytest.approx(
        sum(s.length_mm for s in st.specimens) / len(st))
    assert d["settings"]["reference_area_mm2"] == pytest.approx(
        sum(s.area_mm2 for s in st.specimens) / len(st))
    assert len(d["curves"]) == 3  # one average curve per rate
    code, out, err = run_cli("fit", str(demo_study_path()), "--mode", "paper", "--length-mm",
                             "30", "--out", str(fj), "--quiet")
    assert code == 0, err
    assert json.loads(fj.read_text())["settings"]["reference_length_mm"] == 30.0
    code, _, err = run_cli("fit", str(demo_study_path()), "--fix", "alpha", "--out",
                           str(tmp_path / "x.json"))
    assert code == 2 and "NAME=VALUE" in err


def test_intervals_of_positive_parameters_never_cross_zero_and_cli_bounds_apply(tmp_path):
    paper = ligfit.DeVitaSlaughter()
    r = fit(synthetic_curves(paper, noise_N=0.5, seed=2),
            initial=dict(alpha=0.8, beta=1.8, K_MPa=500.0, eta_MPa_s=30.0))
    for name in ("alpha", "beta", "K_MPa"):
        lo, hi = r.parameters[name]["ci95"]
        assert 0 < lo < r.values()[name] < hi
    from ligfit.datasets import demo_study_path

    fj = tmp_path / "b.json"
    code, _, err = run_cli("fit", str(demo_study_path()), "--bound", "alpha=0.1:3", "--out",
                           str(fj), "--quiet")
    assert code == 0, err
    assert json.loads(fj.read_text())["parameters"]["alpha"]["value"] <= 3.0


def test_intervals_by_hand_and_undetermined_positive_parameter_is_open_ended():
    from ligfit.fitting import interval

    assert interval(2.0, 0.1, 1.96, False) == pytest.approx([1.804, 2.196])
    lo, hi = interval(2.0, 0.1, 1.96, True)
    assert (lo, hi) == pytest.approx((2.0 / np.exp(0.098), 2.0 * np.exp(0.098)))
    lo, hi = interval(1.0, 1e4, 1.96, True)  # exp(19600) overflows: open-ended, no error
    assert lo == 0.0 and hi == float("inf")
    from ligfit.io.fitfile import _clean

    assert json.loads(json.dumps(_clean({"ci95": [lo, hi]}), allow_nan=False)) == {
        "ci95": [0.0, None]}


@pytest.mark.parametrize("args, words", [
    (["--length-mm", "30"], "sets the reference length of paper mode"),
    (["--fix", "alpha=1.14", "--bound", "alpha=0.1:0.5"], "outside its own --bound"),
])
def test_fit_options_that_would_be_ignored_are_refused(tmp_path, args, words):
    from ligfit.datasets import demo_study_path

    fj = tmp_path / "f.json"
    code, _, err = run_cli("fit", str(demo_study_path()), *args, "--out", str(fj))
    assert code == 2 and words in err and "Traceback" not in err and not fj.exists()


def test_an_interval_end_beyond_the_fits_own_bound_is_open():
    # alpha pinned at a user bound of 0.5: its asymptotic interval reached 0.064, below the
    # bound the fit was told to respect; the user guide's rule: such an end is open
    from ligfit.datasets import demo_study_path

    st = ligfit.load_study(demo_study_path()).included()
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        r = fit(st, bounds={"alpha": (0.5, 5.0)}, intervals="asymptotic", n_starts=1)
    p = r.parameters["alpha"]
    assert p.at_bound == "lower" and p.value == pytest.approx(0.5)
    for lo_end, hi_end in (p.ci95, p.asymptotic_ci95):
        assert lo_end is None or lo_end >= 0.5
        assert hi_end is None or hi_end <= 5.0
    assert p.ci95[0] is None


def test_a_bootstrap_interval_that_reaches_a_bound_says_so():
    # on the demo, a quarter of 20 resamples put eta at the bottom of its search (6e-24
    # MPa·s against 3.3): the percentile interval's low end is then no measurement
    from ligfit.datasets import demo_study_path

    st = ligfit.load_study(demo_study_path()).included()
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        r = fit(st, bootstrap=20, seed=1, n_starts=1, workers=1)
    for name, p in r.parameters.items():
        degenerate = p.bootstrap_ci95[0] < 1e-6 * p.value
        named = [w for w in r.warnings if w.startswith(f"bootstrap: {name} ends at a bound")]
        assert bool(named) == degenerate, (name, p.bootstrap_ci95)
    assert any(w.startswith("bootstrap: eta_MPa_s ends at a bound") for w in r.warnings)
