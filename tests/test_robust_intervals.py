"""Intervals for the design of a multi-specimen fit (issue 36): the cluster-robust sandwich
against its definition, the residual diagnostics against theirs, and what a fit of SYNTHETIC
studies with correlated residuals or specimen scatter says and writes."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

import ligfit
from ligfit.fitting import FitCurve, FitResult, fit
from ligfit.fitting.robust import (
    cluster_robust,
    effective_samples,
    lag1_autocorrelation,
    robust_covariance,
)
from ligfit.io.fitfile import check_fit
from ligfit.report import fit_report

TRUE = ligfit.DeVitaSlaughter(alpha=0.12, beta=2.5, K_MPa=60.0, eta_MPa_s=6.0)
START = dict(alpha=0.1, beta=2.2, K_MPa=50.0, eta_MPa_s=5.0)


# --- the sandwich against its definition --------------------------------------------------
def _design(seed: int = 0, G: int = 7, n_g: int = 9, p: int = 3):
    rng = np.random.default_rng(seed)
    X = rng.normal(size=(G * n_g, p)) * np.array([1.0, 30.0, 0.02])  # columns of any unit
    rows = np.repeat(np.arange(G), n_g)
    return X, rows, rng


def _hand_sandwich(X: np.ndarray, e: np.ndarray, rows: np.ndarray, cr2: bool) -> np.ndarray:
    """B (Σ_g X_gᵀ A_g e_g e_gᵀ A_g X_g) B written from the definition: explicit inverse,
    A_g = (I − H_gg)^(−1/2) of the full n_g × n_g block by its eigen-decomposition."""
    B = np.linalg.inv(X.T @ X)
    meat = np.zeros((X.shape[1], X.shape[1]))
    for g in np.unique(rows):
        Xg, eg = X[rows == g], e[rows == g]
        if cr2:
            Hgg = Xg @ B @ Xg.T
            w, U = np.linalg.eigh(np.eye(len(eg)) - Hgg)
            eg = U @ np.diag(w ** -0.5) @ U.T @ eg
        s = Xg.T @ eg
        meat += np.outer(s, s)
    return B @ meat @ B


@pytest.mark.parametrize("kind", ["CR0", "CR1", "CR2"])
def test_cluster_robust_covariance_is_the_sandwich_of_its_definition(kind):
    X, rows, rng = _design()
    y = X @ np.array([1.0, -0.02, 40.0]) + rng.normal(size=len(X)) \
        + np.repeat(rng.normal(size=7), 9)  # a shared error per cluster
    beta = np.linalg.lstsq(X, y, rcond=None)[0]
    e = y - X @ beta
    ours = cluster_robust(X, e, rows, 7, kind)
    hand = _hand_sandwich(X, e, rows, kind == "CR2")
    if kind == "CR1":
        n, p = X.shape
        hand *= 7 / 6 * (n - 1) / (n - p)
    np.testing.assert_allclose(ours, hand, rtol=1e-9, atol=0)


def test_cr2_is_unbiased_for_independent_errors():
    # Bell & McCaffrey (2002): with r = (I − H) ε, ε ~ N(0, σ² I), E[V_CR2] = σ² (XᵀX)⁻¹
    # exactly.  V is quadratic in r, so E[V] = Σ_k V(L e_k) with L Lᵀ = σ² (I − H).
    X, rows, _ = _design(seed=3, G=6, n_g=5)
    n = len(X)
    H = X @ np.linalg.inv(X.T @ X) @ X.T
    sigma = 2.5
    w, U = np.linalg.eigh(sigma ** 2 * (np.eye(n) - H))
    L = U * np.sqrt(np.maximum(w, 0.0))
    expected = sum(cluster_robust(X, L[:, k], rows, 6, "CR2") for k in range(n))
    np.testing.assert_allclose(expected, sigma ** 2 * np.linalg.inv(X.T @ X), rtol=1e-8)
    cr0 = sum(cluster_robust(X, L[:, k], rows, 6, "CR0") for k in range(n))
    assert np.all(np.diag(cr0) < np.diag(sigma ** 2 * np.linalg.inv(X.T @ X)))  # biased low


def test_too_few_specimens_for_a_cluster_robust_covariance():
    X, rows, rng = _design(G=5, n_g=4, p=4 - 1)
    e = rng.normal(size=len(X))
    curve_of_row = rows  # one curve per specimen
    assert robust_covariance(X, e, curve_of_row, np.arange(5), 4) is None  # 5 < 4 + 2
    rob = robust_covariance(X, e, curve_of_row, np.arange(5), 3)
    assert rob is not None and rob.dof == 4 and "t 4 df" in rob.method


def test_lag1_and_effective_samples_from_their_definitions():
    rng = np.random.default_rng(1)
    e = rng.normal(size=50).cumsum()
    d = e - e.mean()
    assert lag1_autocorrelation(e) == pytest.approx(np.sum(d[:-1] * d[1:]) / np.sum(d * d))
    assert effective_samples(100, 0.9) == pytest.approx(100 * 0.1 / 1.9)
    assert effective_samples(100, -0.3) == 100.0
    assert effective_samples(100, 0.9999) == 1.0
    assert math.isnan(lag1_autocorrelation(np.ones(10)))


# --- fits of SYNTHETIC studies -------------------------------------------------------------
def _study(seed: int, per_rate: int = 6, phi: float = 0.0, scatter: float = 0.0,
           n: int = 80, noise_N: float = 5.0) -> list[FitCurve]:
    """SYNTHETIC constant-crosshead curves (the model's own force: the diagnostics, not the
    model, are under test) with AR(1) noise ``phi`` and log-normal K, η scatter."""
    rng = np.random.default_rng(seed)
    out = []
    for rate in (0.003, 0.03, 0.3):
        for k in range(per_rate):
            L, A = rng.uniform(27, 33), rng.uniform(40, 60)
            m = TRUE.with_values(K_MPa=60.0 * math.exp(scatter * rng.normal()),
                                 eta_MPa_s=6.0 * math.exp(scatter * rng.normal()))
            x = np.linspace(0, 0.3 * L, n + 1)[1:]
            v = rate * L
            r = v / (L + x)
            F = A * m.nominal_stress_MPa(np.log1p(x / L), r)
            e = np.empty(n)
            e[0] = rng.normal(0, noise_N)
            innov = rng.normal(0, noise_N * math.sqrt(1 - phi ** 2), n)
            for i in range(1, n):
                e[i] = phi * e[i - 1] + innov[i]
            out.append(FitCurve(f"SYNTHETIC-{rate:g}-{k}", f"{rate:g}", rate, x / v, x,
                                F + e, r, A, L, "crosshead"))
    return out


def _says(r: FitResult, what: str) -> bool:
    return any(what in w for w in r.warnings)


def test_white_noise_fit_reports_the_cluster_robust_interval_and_no_warning():
    r = fit(_study(1), initial=START, max_points_per_curve=None)
    for p in r.parameters.values():
        assert p.ci_method == "cluster-robust CR2 by specimen, t 17 df"
        assert p.ci95 == p.robust_ci95 and p.white_ci95 == p.asymptotic_ci95
        assert p.white_ci_method == "asymptotic" and p.white_stderr is not None
        assert p.ci95[0] < p.value < p.ci95[1]
    assert not _says(r, "residuals are correlated") and not _says(r, "scatter more")
    assert not _says(r, "not calibrated")  # 6 per rate: measured to cover >= 92 %
    assert abs(r.goodness["residual_lag1_median"]) < 0.2
    assert all(c["effective_n"] > 40 for c in r.curves)


def test_correlated_residuals_warn_and_widen_the_interval():
    r = fit(_study(2, phi=0.95), initial=START, max_points_per_curve=None)
    note = next(w for w in r.warnings if "residuals are correlated" in w)
    assert "ci95 (cluster-robust by specimen)" in note and "white_ci95" in note
    assert not _says(r, "scatter more")
    assert r.goodness["residual_lag1_median"] > 0.5
    assert all(c["effective_n"] < 30 for c in r.curves)
    for p in r.parameters.values():  # white-noise SEs understate AR(1) noise of φ = 0.95
        assert p.stderr > 1.5 * p.white_stderr


def test_specimen_scatter_is_said_and_names_the_interval_to_read():
    r = fit(_study(3, scatter=0.3), initial=START, max_points_per_curve=None)
    note = next(w for w in r.warnings if "scatter more than their noise explains" in w)
    assert "ci95 (cluster-robust by specimen)" in note and "--population" in note
    assert r.goodness["specimen_scatter_ratio"] > 100
    assert "specimens that differ" in fit_report(r)
    assert "white noise [" in fit_report(r) and "lag-1" in fit_report(r)


def test_few_specimens_keep_the_white_noise_interval_and_say_so():
    r = fit(_study(4, per_rate=1, phi=0.95), initial=START, max_points_per_curve=None)
    p = r.parameters["beta"]
    assert p.ci_method == "asymptotic" and p.robust_ci95 is None and p.white_ci95 is None
    note = next(w for w in r.warnings if "residuals are correlated" in w)
    assert "no cluster-robust interval" in note and "--bootstrap" in note


def test_fit_json_round_trip_of_the_new_fields(tmp_path):
    r = fit(_study(5, phi=0.9, scatter=0.2), initial=START, max_points_per_curve=None)
    path = tmp_path / "FIT.json"
    r.to_json(path)
    raw = json.loads(path.read_text())
    check_fit(raw)  # the reader accepts what the writer wrote
    back = FitResult.from_json(path)
    for name, p in r.parameters.items():
        q = back.parameters[name]
        assert q == p, name
        assert raw["parameters"][name]["ci_method"].startswith("cluster-robust CR2")
    assert back.curves == json.loads(json.dumps(r.curves))
    assert back.goodness["specimen_scatter_ratio"] == pytest.approx(
        r.goodness["specimen_scatter_ratio"])
    raw["curves"][0]["residual_lag1"] = 1.5
    with pytest.raises(ligfit.LigfitError, match=r"curves\[0\].residual_lag1"):
        check_fit(raw)


def test_logit_scale_written_by_a_bounded_parameter_is_read_back():
    raw = json.loads(fit(_study(6), initial=START, max_points_per_curve=None).to_json())
    raw["parameters"]["beta"]["scale"] = "logit"
    check_fit(raw)
    raw["parameters"]["beta"]["scale"] = "probit"
    with pytest.raises(ligfit.LigfitError, match="one of 'linear', 'log', 'logit'; found 'probit'"):
        check_fit(raw)


def test_bootstrap_has_percentile_and_studentized_intervals_inside_the_domain():
    r = fit(_study(7, per_rate=4, scatter=0.25), initial=START, max_points_per_curve=None,
            bootstrap=40, workers=1, seed=1)
    for p in r.parameters.values():
        assert p.bootstrap_method == "percentile"
        lo, hi = p.bootstrap_ci95
        assert 0 < lo < hi
        s_lo, s_hi = p.bootstrap_studentized_ci95
        assert (s_lo is None or s_lo > 0) and (s_hi is None or s_lo is None or s_hi > s_lo)
    assert _says(r, "bootstrap: with 40 resamples the interval ends are not stable")
    note = next(w for w in r.warnings if w.startswith("bootstrap: 4 specimen(s) per rate"))
    assert "not calibrated" in note and "78 %" in note
    # the default interval at 4 per rate: its measured coverage, in words
    note = next(w for w in r.warnings if w.startswith("ci95 (cluster-robust by specimen) is "
                                                       "not calibrated at 4 specimen(s)"))
    assert "89.5 %" in note


def test_bootstrap_end_stability_from_order_statistics():
    from ligfit.fitting.bootstrap import _stability
    from ligfit.fitting.result import FitParameter

    rng = np.random.default_rng(0)
    for B, unstable in ((40, True), (20000, False)):
        x = rng.normal(10.0, 1.0, size=(B, 1))
        lo, hi = np.percentile(x[:, 0], [2.5, 97.5])
        p = {"a": FitParameter(value=10.0, stderr=1.0, ci95=[8.0, 12.0], unit="",
                               bootstrap_ci95=[float(lo), float(hi)])}
        # a normal quantile's Monte Carlo SE at 2.5 %: 2.67/√B SD, half-width 1.96 SD
        assert bool(_stability(p, ["a"], x, B)) == unstable
        assert (2.67 / math.sqrt(B) / 1.96 > 0.1) == unstable


def test_cli_bootstrap_without_a_number_is_the_default_count():
    from ligfit.cli.parser import build_parser
    from ligfit.core.constants import DEFAULT_BOOTSTRAP

    ns = build_parser().parse_args(["fit", "study.csv", "--bootstrap"])
    assert ns.bootstrap == DEFAULT_BOOTSTRAP == 1000
    assert build_parser().parse_args(["fit", "study.csv", "--bootstrap", "50"]).bootstrap == 50


def test_a_correlation_rounding_made_beyond_one_is_not_determined():
    """A near-singular covariance can lose positive definiteness in rounding; its
    correlation entries beyond ±1 are written as null (FIT.json's reader refuses |r| > 1)."""
    from types import SimpleNamespace

    from ligfit.fitting.summary import correlation

    cov = np.array([[1.0, -1.13], [-1.13, 1.0]])
    est = SimpleNamespace(honest_cov=cov, honest_se=np.sqrt(np.diag(cov)))
    r = correlation(est, ["a", "b"])  # type: ignore[arg-type]
    assert r["a"]["a"] == 1.0 and math.isnan(r["a"]["b"]) and math.isnan(r["b"]["a"])
