"""``ligfit plan`` (issue 31): specimens needed to detect a rate effect, by seeded simulation,
against answers computed independently for a SYNTHETIC population.

The population: De Vita-Slaughter with log K and log eta perfectly correlated (log-SD s_b),
so every specimen's force is c_i × the median specimen's force, c_i log-normal, and the rate
effect on the log force is one number δ.  With test-retest scatter s_w:

- repeated design, two rates, exact Wilcoxon: below n = 6 no p can reach 0.05 (the smallest
  two-sided p at n = 5 is 2/32); at n = 6 only the six differences of one sign reject
  (p = 2/64; with one sign changed, p ≥ 4/64), and each difference has the sign of
  N(δ, 2 s_w²): power = Φ(δ/(√2 s_w))⁶ + Φ(−δ/(√2 s_w))⁶ — the large-effect limit of the
  normal model, in closed form;
- independent design, two rates, exact Mann-Whitney: below n = 4 per rate no p reaches 0.05
  (2/20 at n = 3); at n = 4 only complete separation rejects (p = 2/70; U = 1 gives 4/70),
  whose probability for two normal samples of SD s = √(s_b² + s_w²) is a one-dimensional
  integral over the order statistics, done here by quadrature.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.stats as ss
from scipy import integrate

import ligfit
from ligfit.cli import main
from ligfit.fitting import FitResult
from ligfit.fitting.population import METHOD
from ligfit.predict.plan import _force_basis, plan, simulated_power

MODEL = ligfit.DeVitaSlaughter(alpha=0.3, beta=2.0, K_MPa=500.0, eta_MPa_s=40.0)
STRAIN, RATES, AREA = 0.1, (0.003, 0.3), 60.0


def median_force(rate: float) -> float:
    """Closed form: constant crosshead at nominal rate r has log strain rate r/(1 + E)."""
    return AREA * float(MODEL.nominal_stress_MPa(math.log1p(STRAIN), rate / (1 + STRAIN)))


DELTA = math.log(median_force(0.3) / median_force(0.003))
S_W = DELTA / (math.sqrt(2) * 2.2)  # repeated: each difference ~ N(δ, (δ/2.2)²)
S_B = math.sqrt((DELTA / 3.0) ** 2 - S_W**2)  # independent: δ / s = 3


# what `ligfit fit --population` writes (FIT.json's strict schema requires the method)
POPULATION_METHOD = METHOD


def population(sd_b: float = S_B) -> FitResult:
    """A SYNTHETIC population fit: median K, eta and a rank-one log covariance (with every
    field `ligfit fit --population` writes, as FIT.json's strict schema asks)."""
    v = MODEL.values()
    medians = {"K_MPa": 500.0, "eta_MPa_s": 40.0}
    return FitResult(model=MODEL, parameters={k: {"value": x, "stderr": 0, "ci95": [x, x],
                                                  "unit": ""} for k, x in v.items()},
                     correlation={}, goodness={}, curves=[],
                     settings={"reference_area_mm2": AREA, "reference_length_mm": 30.0,
                               "rates_per_s": [0.003, 0.03, 0.3], "max_strain": 0.3,
                               "data": "SYNTHETIC"},
                     population={"method": POPULATION_METHOD, "distribution": "log-normal",
                                 "scale_parameters": list(medians), "shared_parameters": [],
                                 "parameters": {k: {"median": m, "log_sd": sd_b,
                                                    "median_ci95": [m, m],
                                                    "log_sd_ci95": [sd_b, sd_b],
                                                    "unit": "MPa"} for k, m in medians.items()},
                                 "log_mean": [math.log(m) for m in medians.values()],
                                 "log_covariance": (sd_b**2 * np.ones((2, 2))).tolist(),
                                 "log_mean_covariance": np.zeros((2, 2)).tolist(),
                                 "n_specimens": 12})


def complete_separation(ratio: float, n: int = 4) -> float:
    """P(all n of one normal sample above all n of the other), means ``ratio`` SDs apart."""
    phi, Phi = ss.norm.pdf, ss.norm.cdf

    def above(x: float) -> float:
        return n * phi(x) * Phi(x) ** (n - 1) * (1 - Phi(x - ratio)) ** n

    def below(x: float) -> float:
        return n * phi(x) * (1 - Phi(x)) ** (n - 1) * Phi(x - ratio) ** n
    return integrate.quad(above, -12, 12)[0] + integrate.quad(below, -12, 12)[0]


def test_plan_matches_the_closed_form_powers_within_its_monte_carlo_error():
    p = plan(population(), RATES, STRAIN, within_log_sd=S_W, draws=4000, seed=1)
    rep = ss.norm.cdf(2.2) ** 6 + ss.norm.cdf(-2.2) ** 6  # 0.919
    ind = complete_separation(3.0)  # 0.830
    assert p.repeated_n == 6 and p.independent_n_per_rate == 4
    # within 3 printed Monte Carlo errors (one error is exceeded by chance a third of the time)
    assert abs(p.repeated_power - rep) < 3 * p.mc_error(p.repeated_power)
    assert abs(p.independent_power - ind) < 3 * p.mc_error(p.independent_power)
    below = p.table.set_index(["design", "n"])["power"]
    assert below[("repeated", 5)] == 0.0 and below[("independent", 3)] == 0.0
    assert p.median_force_N == pytest.approx((median_force(0.003), median_force(0.3)),
                                             rel=1e-12)


def test_simulated_power_at_moderate_n_agrees_with_scipys_tests_on_normal_draws():
    """Independent of ligfit's vectorised tests: normal log forces drawn here, tested with
    scipy.stats.mannwhitneyu / wilcoxon (exact), 2000 studies each."""
    sb, sw, n, draws = 0.25, 0.3, 9, 2000
    res = population(sb)
    _, basis, _ = _force_basis(res, np.array(RATES), STRAIN)
    mu = np.array(res.population["log_mean"])
    cov = np.array(res.population["log_covariance"])
    rng = np.random.default_rng(11)
    s = math.sqrt(sb**2 + sw**2)
    x = rng.normal(0.0, s, (draws, n))
    y = rng.normal(DELTA, s, (draws, n))
    p_mwu = ss.mannwhitneyu(x, y, method="exact", axis=1).pvalue
    c = rng.normal(0.0, sb, (draws, n))  # paired: shared specimen factor, own test noise
    a = c + rng.normal(0.0, sw, (draws, n))
    b = c + DELTA + rng.normal(0.0, sw, (draws, n))
    p_wx = ss.wilcoxon(np.exp(a), np.exp(b), method="exact", axis=1).pvalue
    for design, ref_p in (("independent", p_mwu), ("repeated", p_wx)):
        ref = float(np.mean(ref_p < 0.05))
        got = simulated_power(basis, mu, cov, design=design, n=n, draws=draws, seed=5,
                              within_log_sd=sw)
        se = math.sqrt(ref * (1 - ref) / draws + got * (1 - got) / draws)
        assert abs(got - ref) < 3 * se + 1e-12, (design, got, ref)
        assert 0.05 < ref < 0.999  # a case where the tests matter, not the floor


def test_without_test_retest_scatter_the_repeated_design_needs_the_exact_tests_floor():
    """s_w = 0: every specimen's force rises with rate; the smallest n whose exact test can
    give p < 0.05 is 6 for Wilcoxon (2/64) and 3 for Friedman with three rates (1/36)."""
    two = plan(population(0.4), RATES, STRAIN, draws=500)
    three = plan(population(0.4), (0.003, 0.03, 0.3), STRAIN, draws=500)
    assert (two.repeated_n, two.repeated_power) == (6, 1.0)
    assert (three.repeated_n, three.repeated_power) == (3, 1.0)
    assert any("no test-retest scatter" in n for n in two.notes)
    assert two.independent_n_per_rate > 4  # the between-specimen scatter costs specimens


def test_cli_plan_prints_draws_and_monte_carlo_error_and_refuses_a_fit_without_population(
        tmp_path, capsys):
    fj = tmp_path / "fit.json"
    population().to_json(fj)
    out = tmp_path / "plan.csv"
    assert main(["plan", str(fj), "--rates", "0.003,0.3", "--strain", "0.1", "--power", "0.8",
                 "--within-log-sd", str(S_W), "--draws", "1000", "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "1000 simulated studies per n (seed 0)" in text
    assert "repeated-measures design: 6 specimens" in text and "±" in text
    assert "Monte Carlo standard error" in text
    assert out.exists()
    bare = population()
    plain = FitResult(model=bare.model, parameters=bare.parameters, correlation={},
                      goodness={}, curves=[], settings=bare.settings)
    plain.to_json(fj)
    assert main(["plan", str(fj), "--rates", "0.003,0.3", "--strain", "0.1"]) == 2
    assert "population fit" in capsys.readouterr().err
