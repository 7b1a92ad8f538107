"""Issue 29: every interval, "determined" and verdict checks the design it rests on.

One SYNTHETIC fixture per design (all generated here from a known model, marked SYNTHETIC):
one specimen per (group, rate) cell; one crosshead speed on specimens 18-20 mm long; a
population whose alpha goes to its bound; one curve per validation rate.  Each test fails on
the code before issue 29 (zero-width bootstrap intervals, "determined" rate parameters on one
speed, unflagged bounds and [0, 0] population intervals, verdicts on one curve per rate).
"""

from __future__ import annotations

import json
import math
import warnings
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

import ligfit
from ligfit.cli import main
from ligfit.core.noise import noise_sd, significant_drop
from ligfit.fitting import FitCurve, fit
from ligfit.fitting.design import RATE_MERGE_FACTOR, design_of
from ligfit.predict import predict, validate_study
from ligfit.report import fit_report

TRUE = ligfit.DeVitaSlaughter(alpha=0.06, beta=2.5, K_MPa=150.0, eta_MPa_s=50.0)
START = {"alpha": 0.08, "beta": 2.0, "K_MPa": 100.0, "eta_MPa_s": 30.0}


def _record(model, v_mm_per_s: float, L: float, A: float, rng, noise_N: float,
            n: int = 200, end_strain: float = 0.3):
    """A SYNTHETIC constant-crosshead record (time, elongation, force) with a failure drop."""
    t = np.linspace(0.0, end_strain * L / v_mm_per_s, n)
    x = v_mm_per_s * t
    F = A * model.nominal_stress_MPa(np.log1p(x / L), v_mm_per_s / (L + x))
    F = F + rng.normal(0.0, noise_N, n)
    dt = t[1] - t[0]
    t = np.concatenate([t, t[-1] + dt * np.arange(1, 6)])
    x = np.concatenate([x, x[-1] + v_mm_per_s * dt * np.arange(1, 6)])
    F = np.concatenate([F, np.abs(rng.normal(0.0, noise_N, 5))])
    return t, x, F


def _write_study(folder: Path, rows: list[dict], model=TRUE, noise_N: float = 0.3,
                 seed: int = 0, n: int = 200) -> Path:
    """Write a SYNTHETIC study: ``rows`` give specimen, crosshead_mm_per_s, length_mm,
    area_mm2 and optionally group; the strain rate is speed / length."""
    rng = np.random.default_rng(seed)
    (folder / "curves").mkdir(parents=True)
    sheet = []
    for r in rows:
        t, x, F = _record(model, r["crosshead_mm_per_s"], r["length_mm"], r["area_mm2"], rng,
                          noise_N, n)
        pd.DataFrame({"time_s": t, "elongation_mm": x, "force_N": F}).to_csv(
            folder / "curves" / f"{r['specimen']}.csv", index=False)
        sheet.append({"specimen": r["specimen"], "file": f"curves/{r['specimen']}.csv",
                      "strain_rate_per_s": r["crosshead_mm_per_s"] / r["length_mm"],
                      "length_mm": r["length_mm"], "area_mm2": r["area_mm2"],
                      "crosshead_mm_per_s": r["crosshead_mm_per_s"],
                      **({"group": r["group"]} if "group" in r else {}),
                      "data": "SYNTHETIC"})
    pd.DataFrame(sheet).to_csv(folder / "specimens.csv", index=False)
    return folder / "specimens.csv"


def _curve(model, rate: float, L: float, A: float, rng, noise_N: float, n: int = 150,
           max_strain: float = 0.2, specimen: str = "", group: str | None = None) -> FitCurve:
    sim = ligfit.simulate(model, ligfit.ConstantCrosshead(rate, max_strain=max_strain, n=n),
                          area_mm2=A, length_mm=L)
    F = sim.force_N + rng.normal(0.0, noise_N, n)
    return FitCurve(specimen or f"SYNTHETIC-{rate:g}", group or f"{rate:g}", rate, sim.time_s,
                    sim.elongation_mm, F, sim.log_strain_rate_per_s, A, L, "crosshead")


# --- the design object ---------------------------------------------------------------------
def test_rates_from_one_crosshead_speed_are_one_distinct_rate_even_beyond_10_percent():
    rng = np.random.default_rng(0)
    v = 5.0 / 60.0  # 5 mm/min
    lengths = (18.0, 18.5, 19.0, 19.5, 20.0)
    cs = [_curve(TRUE, v / L, L, 60.0, rng, 0.1, specimen=f"S{i}")
          for i, L in enumerate(lengths)]
    rates = [v / L for L in lengths]
    assert max(rates) / min(rates) > RATE_MERGE_FACTOR  # 20/18 = 1.11: not within 10 %
    d = design_of(cs)
    assert d.n_rates == 1 and d.rates[0].one_speed
    assert d.rates[0].n_curves == 5
    assert "one crosshead speed (5 mm/min)" in d.rate_statement()
    # the same lengths at speeds ten times apart: two distinct rates
    cs2 = cs + [_curve(TRUE, 10 * v / L, L, 60.0, rng, 0.1, specimen=f"F{i}")
                for i, L in enumerate(lengths)]
    assert design_of(cs2).n_rates == 2
    # rates within 10 % of each other are one rate; 0.003 and 0.0034 (13 %) at speeds far
    # apart (lengths 10 and 40 mm) are two
    a = _curve(TRUE, 0.003, 10.0, 60.0, rng, 0.1, specimen="a")
    b = _curve(TRUE, 0.0032, 10.5, 60.0, rng, 0.1, specimen="b")
    c = _curve(TRUE, 0.0034, 40.0, 60.0, rng, 0.1, specimen="c")
    assert design_of([a, b]).n_rates == 1
    assert design_of([a, c]).n_rates == 2


# --- 1a. one specimen per cell: the bootstrap widens or refuses ------------------------------
def _one_per_cell_curves(rates, seed=3):
    rng = np.random.default_rng(seed)
    true = ligfit.Exponential(A_MPa=2.0, B=8.0)
    return [_curve(true, r, rng.uniform(28, 34), rng.uniform(50, 90), rng, 1.0,
                   specimen=f"SYNTHETIC-{i}", max_strain=0.15, n=120)
            for i, r in enumerate(rates)]


def test_bootstrap_with_one_specimen_per_cell_widens_to_the_distinct_rate_and_says_so():
    # six specimens, each its own (group, rate) cell; 0.0030-0.0032 and 0.030-0.032 are two
    # distinct rates of three specimens each.  Before: every resample was the original and
    # every parameter printed "bootstrap [v, v]".
    cs = _one_per_cell_curves((0.0030, 0.0031, 0.0032, 0.030, 0.031, 0.032))
    assert len({(c.group, c.strain_rate_per_s) for c in cs}) == len(cs) == 6
    r = fit(cs, "exponential", bootstrap=20, seed=1, workers=1)
    for name, p in r.parameters.items():
        lo, hi = p.bootstrap_ci95
        assert lo is not None and hi is not None and hi > lo, (name, p.bootstrap_ci95)
        assert p.bootstrap_stderr > 0
    assert any(w.startswith("bootstrap: 6 of the 6 (group, rate) cells hold one specimen")
               and "resampled within each distinct rate" in w for w in r.warnings)
    assert "distinct rate" in r.settings.bootstrap.scheme


def test_bootstrap_with_one_specimen_per_distinct_rate_is_refused_with_exit_2(tmp_path, capsys):
    rows = [{"specimen": f"SYNTHETIC-{k}", "crosshead_mm_per_s": v * 30.0, "length_mm": 30.0,
             "area_mm2": 60.0} for k, v in enumerate((0.003, 0.03, 0.3))]
    sheet = _write_study(tmp_path / "one", rows, model=ligfit.Exponential(A_MPa=2.0, B=8.0))
    out = tmp_path / "fit.json"
    code = main(["fit", str(sheet), "--model", "exponential", "--bootstrap", "20", "--seed",
                 "1", "--out", str(out), "--quiet"])
    err = capsys.readouterr().err
    assert code == 2
    assert "hold one specimen" in err and "at least two specimens per rate" in err
    assert "Traceback" not in err and not out.exists()


# --- 1b. one crosshead speed, lengths 18-20 mm: eta is not determined by rate ---------------
@pytest.fixture(scope="module")
def one_speed(tmp_path_factory):
    d = tmp_path_factory.mktemp("one_speed")
    v = 5.0 / 60.0
    rows = [{"specimen": f"SYNTHETIC-{i}", "crosshead_mm_per_s": v, "length_mm": L,
             "area_mm2": 60.0 + 5 * i, "group": "5 mm/min"}
            for i, L in enumerate((18.0, 18.5, 19.0, 19.5, 20.0))]
    return _write_study(d / "study", rows, noise_N=0.05)


def test_one_crosshead_speed_study_says_eta_not_determined_by_rate(one_speed):
    st = ligfit.load_study(one_speed)
    assert len({round(s.strain_rate_per_s, 6) for s in st.specimens}) == 5  # five "rates"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        r = fit(st, initial=START, max_points_per_curve=150)
    text = r.identifiability["statement"]
    assert "eta_MPa_s is not determined by rate" in text
    assert "one crosshead speed (5 mm/min)" in text
    # eta is never listed among the determined parameters
    listed = text.split("determined to better than 10 %:")[-1].split(";")[0]
    assert "eta_MPa_s (" not in listed
    assert r.identifiability["design"]["n_rates"] == 1
    assert any("not determined by rate" in w for w in r.warnings)


def test_validate_treats_rates_from_one_speed_as_one_and_gives_n(one_speed, tmp_path):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        r = fit(ligfit.load_study(one_speed), initial=START, max_points_per_curve=150)
    # the same specimens: only the design counts
    v = validate_study(r, ligfit.load_study(one_speed))
    assert len(v.per_rate) == 1  # before: five "rates" 0.00417 ... 0.00463
    assert int(v.per_rate["n_curves"].iloc[0]) == 5
    assert "(n = 5)" in v.verdict
    assert "the fit rests on one distinct rate" in v.verdict.lower()


# --- 1c/2. a population whose alpha goes to its bound ----------------------------------------
def _power_law_population(seed=0, per_rate=2, n=150):
    """SYNTHETIC: F = A·s·100 ε²·(1 + 0.1 log10(rate/0.003)) with a log-normal s per
    specimen: no straightening strain, so the De Vita-Slaughter alpha runs to its upper
    bound (50), where the model becomes a power law."""
    rng = np.random.default_rng(seed)
    out = []
    for rate in (0.003, 0.03, 0.3):
        for k in range(per_rate):
            A, L = rng.uniform(45, 95), rng.uniform(30, 35)
            x = np.linspace(0, 0.1 * L, n)
            e = np.log1p(x / L)
            F = A * np.exp(rng.normal(0, 0.2)) * 100 * e**2 * (1 + 0.1 * np.log10(rate / 0.003))
            F = F + rng.normal(0, 0.02 * F.max(), n)
            out.append(FitCurve(f"SYNTHETIC-{rate:g}-{k}", f"{rate:g}", rate, x / (rate * L), x,
                                F, np.full(n, rate * L) / (L + x), A, L, "crosshead"))
    return out


@pytest.fixture(scope="module")
def bound_population():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return fit(_power_law_population(), population=True, max_strain=0.1)


def test_a_population_parameter_at_its_bound_is_flagged_in_words(bound_population):
    r = bound_population
    a = r.parameters["alpha"]
    table = {p.name: p for p in ligfit.DeVitaSlaughter.parameter_table}
    assert a.value == pytest.approx(table["alpha"].upper, rel=1e-3)  # at 50
    assert a.at_bound == "upper"  # before: None (only the global fit flagged it)
    assert a.ci95[1] is None
    assert any(w.startswith("population fit: alpha is at its upper bound") for w in r.warnings)
    assert "AT UPPER BOUND" in fit_report(r)
    # every per-specimen estimate within 0.1 % of its search bound says so in words
    for s in r.specimens:
        for name, p in s["parameters"].items():
            lo = table[name].lower
            near_lo = lo > 0 and abs(p["value"] - lo) <= 1e-3 * lo or p["value"] < 1e-6
            if near_lo:
                assert p["at_bound"] == "lower", (s["specimen"], name)


def test_population_intervals_are_never_zero_width(bound_population):
    r = bound_population
    for name, p in r.population["parameters"].items():
        for key in ("median_ci95", "log_sd_ci95"):
            lo, hi = p[key]
            assert not (lo is not None and hi is not None and hi <= lo), (name, key, p[key])
        # an estimate outside its own interval is impossible
        lo, hi = p["log_sd_ci95"]
        assert (lo is None or lo <= p["log_sd"]) and (hi is None or p["log_sd"] <= hi)
    assert "[0.000, 0.000]" not in fit_report(r)


def test_population_report_explains_a_median_far_from_the_global_fit(bound_population):
    r = bound_population
    g = r.population["global_fit"]
    far = [n for n, p in r.population["parameters"].items()
           if max(p["median"] / g[n], g[n] / p["median"]) > 1.5]
    assert far  # the design of this fixture: eta's population median is far from global
    text = r.population["comparison_with_global"]
    for n in far:
        assert n in text
    assert "one parameter set fitted to all 6 curves" in text
    assert "median of the 6 specimens' own estimates" in text
    assert "[[Population vs global fit]]" in fit_report(r)


def test_a_global_parameter_at_its_bound_is_never_called_determined():
    # K pinned at a narrow upper bound (true K 150 MPa, bound 100): its standard error is
    # small, but it is at its bound, not determined
    rng = np.random.default_rng(4)
    cs = [_curve(TRUE, rate, 30.0 + k, 60.0, rng, 0.2, specimen=f"SYNTHETIC-{rate:g}-{k}")
          for rate in (0.003, 0.03, 0.3) for k in range(2)]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        r = fit(cs, initial=START, bounds={"K_MPa": (1.0, 100.0)})
    k = r.parameters["K_MPa"]
    assert k.at_bound == "upper"
    # small (white noise): the old statement called it determined
    assert abs(k.white_stderr / k.value) < 0.10
    text = r.identifiability["statement"]
    assert "K_MPa is at its upper bound" in text and "not determined" in text
    assert "all 4 free parameters" not in text
    listed = text.split("determined to better than 10 %:")[-1].split(";")[0] \
        if "determined to better than 10 %:" in text else ""
    assert "K_MPa (" not in listed
    assert all("K_MPa" not in c["expression"] for c in r.combinations)


# --- 1d. one curve per validation rate ------------------------------------------------------
def test_validate_with_one_curve_per_rate_gives_no_verdict_but_n(tmp_path, capsys):
    # fit: a rate-independent exponential model to three rate-dependent curves per rate
    rng = np.random.default_rng(7)
    cs = [_curve(TRUE, rate, 30.0, 60.0, rng, 0.2, specimen=f"SYNTHETIC-F{rate:g}-{k}")
          for rate in (0.003, 0.03, 0.3) for k in range(2)]
    r = fit(cs, "exponential")
    fj = tmp_path / "fit.json"
    r.to_json(fj)
    # validation: one curve per rate, from the rate-dependent model (the exponential
    # model's bias changes with rate: the old verdict said "Rate-dependent error")
    rows = [{"specimen": f"SYNTHETIC-V{k}", "crosshead_mm_per_s": rate * 30.0,
             "length_mm": 30.0, "area_mm2": 60.0} for k, rate in enumerate((0.003, 0.03, 0.3))]
    sheet = _write_study(tmp_path / "val", rows, noise_N=0.2, seed=8)
    code = main(["validate", str(fj), str(sheet), "--out", str(tmp_path / "v")])
    out = capsys.readouterr().out
    assert code == 0
    verdict = json.loads((tmp_path / "v" / "validation.json").read_text())["verdict"]
    assert verdict.startswith("Too few curves for a verdict")
    assert "Rate-dependent error" not in verdict
    for n_text in ("(n = 1)",):
        assert verdict.count(n_text) == 3
    assert "Too few curves for a verdict" in out


def test_leave_one_rate_out_verdict_gives_n_and_says_too_few():
    from ligfit.fitting import loro_verdict

    loro = pd.DataFrame({"model": ["m"] * 3, "held_out_group": ["0.003", "0.03", "0.3"],
                         "n_curves": [1, 1, 1], "n_specimens": [1, 1, 1],
                         "r2": [0.9, -0.5, 0.9], "nrmse": [0.02, 0.3, 0.04]})
    text = loro_verdict(loro)
    assert "too few curves for a verdict" in text and "fails" not in text
    loro["n_curves"] = loro["n_specimens"] = [3, 3, 1]
    text = loro_verdict(loro)
    assert "fails to predict the held-out rate(s) 0.03 (NRMSE 0.300, R² -0.500, n = 3)" in text
    assert "too few curves for a verdict at 0.3 (n = 1)" in text


# --- 3. warnings scaled to noise ------------------------------------------------------------
def test_noise_sd_of_white_noise_on_a_smooth_curve():
    rng = np.random.default_rng(0)
    x = np.linspace(0, 5, 4000)
    y = 10 * x**2 + rng.normal(0, 0.3, x.size)
    assert noise_sd(y) == pytest.approx(0.3, rel=0.05)  # sampling error of a MAD: ~2 %


def test_a_force_decrease_below_the_noise_of_the_history_is_not_a_warning():
    # a fitted De Vita-Slaughter ligament predicted along a SYNTHETIC measured history: a
    # steady 0.1 mm/s ramp with 2 µm of elongation noise.  Before: "the predicted force
    # decreases ... (26.13 N to 26.13 N)" from one noisy sample pair.
    from ligfit.fitting import FitResult
    from ligfit.models.loading import Measured

    rng = np.random.default_rng(1)
    t = np.linspace(0, 60, 3001)
    x = 0.1 * t + rng.normal(0, 0.002, t.size)
    x[0] = 0.0
    m = TRUE
    res = FitResult(model=m, parameters={k: {"value": v, "stderr": 0.0, "ci95": [v, v],
                                             "unit": ""} for k, v in m.values().items()},
                    correlation={}, goodness={}, curves=[],
                    settings={"reference_area_mm2": 60.0, "reference_length_mm": 30.0,
                              "max_strain": 0.3, "rates_per_s": [0.003, 0.3]})
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        sim = predict(res, None, 0.3, protocol=Measured(t, x))
    F = sim.force_N
    assert np.any((np.diff(sim.elongation_mm) > 0) & (np.diff(F) < 0))  # sample-pair dips
    assert not [w for w in sim.meta["warnings"] if "decreases" in w]
    # a real fall (the history stops loading fast and creeps on at 1 % of the speed: the
    # viscous force is lost) is said once, with the size of the fall and the noise
    t2 = np.concatenate([t, t[-1] + np.linspace(0.02, 60, 3000)])
    x2 = np.concatenate([x, x[-1] + 0.001 * np.linspace(0.02, 60, 3000)])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        sim2 = predict(res, None, 0.3, protocol=Measured(t2, x2))
    falls = [w for w in sim2.meta["warnings"] if "decreases" in w]
    assert len(falls) == 1 and "against a noise of" in falls[0]
    j, i, sigma = significant_drop(sim2.elongation_mm, sim2.force_N)
    assert sim2.force_N[j] - sim2.force_N[i] > 4 * sigma


def test_significant_drop_restarts_after_a_hold():
    # load, hold (force relaxes), reload from a lower force: no fall along elongation
    x = np.concatenate([np.linspace(0, 1, 50), np.ones(20), np.linspace(1.001, 2, 50)])
    F = np.concatenate([np.linspace(0, 10, 50), np.linspace(10, 8, 20), np.linspace(8, 18, 50)])
    assert significant_drop(x, F) is None
    F2 = F.copy()
    F2[90:] -= 3.0  # a step down while elongation increases
    j, i, _ = significant_drop(x, F2)
    assert F2[j] - F2[i] == pytest.approx(3.0 - (F[90] - F[89]), abs=1e-9)


def test_design_is_written_to_fit_json_and_read_back(tmp_path):
    cs = _one_per_cell_curves((0.003, 0.0031, 0.03, 0.031))
    r = fit(cs, "exponential")
    r.to_json(tmp_path / "f.json")
    back = ligfit.FitResult.from_json(tmp_path / "f.json")
    d = back.identifiability["design"]
    assert d["n_rates"] == 2 and [x["n_curves"] for x in d["distinct_rates"]] == [2, 2]
    assert math.isfinite(d["specimens_per_parameter"])


# --- 4. checks that agree with the figures ----------------------------------------------------
def test_report_checks_list_every_warning_a_qa_figure_shows(demo_analysis):
    # on the demo the QA figures of S4 and S13 carry the fit's "R² < 0" warning in red, while
    # the Checks box said "No warnings" (the run's checks held the analyses' notes only)
    from ligfit.output.figures import specimen_notes
    from ligfit.output.report import report_checks

    o = demo_analysis
    shown = [(sp.id, w) for sp, a in zip(o.study.specimens, o.analyses, strict=True)
             for w in specimen_notes(sp, a, o.fit)]
    assert shown  # the demo has such figures
    # each is a finding of the run that names its specimen (issue 42: findings as records,
    # the sentence's own fix split off after the message)
    assert all(any(sid in f.specimens and w.startswith(f.message) for f in o.findings)
               for sid, w in shown)
    checks = report_checks(o)
    assert len(checks) == len(set(checks))  # each once


def test_an_empty_rupture_sites_section_is_left_out(demo_analysis):
    from ligfit.output.report import context, environment

    ctx = context(demo_analysis, {}, [])
    tpl = environment().get_template("report.html.j2")
    assert "<h3>Rupture sites</h3>" in tpl.render(**ctx)  # the demo records its sites
    assert "Rupture sites" not in tpl.render(**{**ctx, "sites": None})
    assert "Pairwise Mann" not in tpl.render(**{**ctx, "pmatrix": None})


def test_figure_titles_keep_three_significant_digits():
    from ligfit.fitting import FitResult
    from ligfit.output.figures import plot_predictions, pyplot

    m = ligfit.Exponential(A_MPa=2.0, B=8.0)
    r = FitResult(model=m, parameters={k: {"value": v, "stderr": 0.0, "ci95": [v, v],
                                           "unit": ""} for k, v in m.values().items()},
                  correlation={}, goodness={}, curves=[],
                  settings={"reference_area_mm2": 0.0755, "reference_length_mm": 12.34,
                            "max_strain": 0.3, "rates_per_s": [0.01]})
    ax = plot_predictions(r, [0.01], 0.3)
    title = ax.get_title(loc="left")
    pyplot().close(ax.figure)
    assert "A = 0.0755 mm²" in title and "L0 = 12.3 mm" in title  # before: "A = 0.1 mm²"


def test_qa_legend_is_below_the_curve_readable_and_names_each_values_frame(demo_analysis):
    import re

    from ligfit.output.figures import QA_LEGEND_PT, plot_specimen, pyplot

    o = demo_analysis
    sp, a = o.study.specimens[0], o.analyses[0]
    ax = plot_specimen(sp, a, o.fit, o.study.group_column)
    leg = ax.get_legend()
    labels = [t.get_text() for t in leg.get_texts()]
    anchor = leg.get_bbox_to_anchor().transformed(ax.transAxes.inverted())
    sizes = {t.get_fontsize() for t in leg.get_texts()}
    pyplot().close(ax.figure)
    assert anchor.y0 < 0  # below the axes: it no longer covers the curve
    assert min(sizes) >= QA_LEGEND_PT >= 7.5  # before: 6 pt, ~4 px in the report's multiples
    with_mm = [lab for lab in labels if re.search(r"\d mm\b", lab)]
    assert with_mm
    for lab in with_mm:  # every elongation says on which frame it is
        assert lab.endswith("from zero") or "(recorded)" in lab, lab


def test_a_per_specimen_parameter_at_its_bound_is_said_in_words():
    # two SYNTHETIC specimens, each pulled at three rates (one specimen id per three curves),
    # K bounded at 100 MPa below its true 150: every specimen's K is at its bound
    rng = np.random.default_rng(9)
    cs = [_curve(TRUE, rate, 30.0 + k, 60.0, rng, 0.2, specimen=f"SYNTHETIC-S{k}")
          for k in range(2) for rate in (0.003, 0.03, 0.3)]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        r = fit(cs, initial=START, bounds={"K_MPa": (1.0, 100.0)}, per_specimen=True)
    text = fit_report(r)
    for s in r.specimens:
        assert s["parameters"]["K_MPa"]["at_bound"] == "upper"
        assert f"{s['specimen']}: K_MPa is at its upper bound (100), not determined" in text


def test_fewer_specimens_than_free_parameters_is_said():
    # three SYNTHETIC specimens for the four De Vita-Slaughter parameters
    rng = np.random.default_rng(5)
    cs = [_curve(TRUE, rate, 30.0, 60.0, rng, 0.2, specimen=f"SYNTHETIC-{rate:g}")
          for rate in (0.003, 0.03, 0.3)]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        r = fit(cs, initial=START)
    assert any(w.startswith("design: 3 specimens for 4 free parameters") for w in r.warnings)
    r2 = fit(cs, "exponential")  # two parameters: no note
    assert not any(w.startswith("design:") for w in r2.warnings)
    assert r2.identifiability["design"]["specimens_per_parameter"] == pytest.approx(1.5)


def test_a_parameter_every_resample_puts_at_its_search_bound_is_said_in_words_not_a_crash():
    """Every refit at alpha's upper search bound 50 (θ = ln 50): _no_spread opens its interval,
    and the at-bound note must then say 'open' (it formatted None and crashed before)."""
    from ligfit.fitting.bootstrap import _at_search_bounds, _no_spread
    from ligfit.fitting.result import FitParameter
    from ligfit.models import DeVitaSlaughter

    free = ["alpha", "beta"]
    use = np.column_stack([np.full(40, 50.0), np.linspace(1.9, 2.1, 40)])
    params = {n: FitParameter(value=float(use[0, i]), stderr=0.0, ci95=[None, None], unit="",
                              bootstrap_ci95=[float(use[:, i].min()), float(use[:, i].max())])
              for i, n in enumerate(free)}
    notes = _no_spread(params, free, use)
    assert params["alpha"].bootstrap_ci95 == [None, None] and len(notes) == 1
    notes = _at_search_bounds(params, DeVitaSlaughter, free, np.log([1e-3, 0.2]),
                              np.log([50.0, 20.0]), use)
    assert notes == ["bootstrap: alpha ends at a bound of its search in 40 of 40 resamples, "
                     "so its bootstrap interval is open"]
