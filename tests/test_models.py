"""Constitutive models against independent references: quadrature, closed forms, formulas."""

from __future__ import annotations

import mpmath as mp
import numpy as np
import pytest

import ligfit
from ligfit.core.errors import LigfitError
from ligfit.models import REGISTRY, get_model
from ligfit.models.base import Model
from ligfit.models.loading import (
    ConstantCrosshead,
    ConstantLogRate,
    LandingPulse,
    Measured,
    smooth_derivative,
)

mp.mp.dps = 40


def devita_quadrature(e: float, rate: float, a: float, b: float, K: float, eta: float) -> float:
    """P = int_0^e [K (e - x) + eta rate] f(x) dx by tanh-sinh quadrature at 60 digits."""
    with mp.workdps(60):
        return _quad(e, rate, a, b, K, eta)


def _quad(e: float, rate: float, a: float, b: float, K: float, eta: float) -> float:
    e, a, b, K, eta, rate = (mp.mpf(v) for v in (e, a, b, K, eta, rate))

    def f(x: mp.mpf) -> mp.mpf:
        z = (x / a) ** b
        return (K * (e - x) + eta * rate) * b / x * z * mp.exp(-z)

    # split where the density peaks so steep shapes are resolved
    mode = a * ((b - 1) / b) ** (1 / b) if b > 1 else a / 10
    pts = [0, e / 2, e] if mode >= e else [0, mode / 2, mode, (mode + e) / 2, e]
    return float(mp.quad(f, pts))


@pytest.mark.slow
def test_devita_closed_form_matches_quadrature_to_1e_10():
    rng = np.random.default_rng(7)
    worst = 0.0
    for _ in range(120):
        b = float(rng.uniform(0.5, 10))
        a = float(np.exp(rng.uniform(np.log(0.02), np.log(3))))
        e = float(np.exp(rng.uniform(np.log(1e-6), np.log(2))))
        r = float(rng.choice([0.0, rng.uniform(0, 10)]))
        m = ligfit.DeVitaSlaughter(alpha=a, beta=b, K_MPa=1000.0, eta_MPa_s=70.0)
        ref = devita_quadrature(e, r, a, b, 1000.0, 70.0)
        got = float(m.nominal_stress_MPa(e, r))
        if ref > 1e-280:
            worst = max(worst, abs(got - ref) / ref)
    assert worst <= 1e-10, worst


def test_devita_beta_2_erf_form_and_small_strain_asymptotics():
    from scipy.special import erf

    m = ligfit.DeVitaSlaughter(alpha=1.14, beta=2.0, K_MPa=1000.0, eta_MPa_s=0.0)
    e = np.array([1e-3, 0.05, 0.3, 1.0])
    G = e - 1.14 * np.sqrt(np.pi) / 2 * erf(e / 1.14)
    np.testing.assert_allclose(m.nominal_stress_MPa(e, 0.0), 1000.0 * G, rtol=1e-9)
    # small strain: F ~ z, so P ~ K e^(b+1) / ((b+1) a^b) + eta rate (e/a)^b
    m2 = ligfit.DeVitaSlaughter(alpha=0.5, beta=3.0, K_MPa=200.0, eta_MPa_s=40.0)
    e = 1e-4
    approx = 200 * e**4 / (4 * 0.5**3) + 40 * 0.1 * (e / 0.5) ** 3
    assert float(m2.nominal_stress_MPa(e, 0.1)) == pytest.approx(approx, rel=1e-6)
    assert float(m2.nominal_stress_MPa(0.0, 1.0)) == 0.0
    assert float(m2.nominal_stress_MPa(-0.1, 1.0)) == 0.0


def test_published_parameters_give_the_spec_sanity_forces():
    """SPEC §4: "about" 220-340 N at 9 mm and 670-1030 N at 14 mm with the group mean areas.

    The SPEC's range is approximate: with the log-strain rate of constant crosshead speed
    0.003 1/s gives 1032 N at 14 mm and 0.3 1/s gives 350 N at 9 mm, so 5 % is allowed
    beyond its ends.
    """
    import pandas as pd

    from .conftest import PUBLISHED

    d = pd.read_csv(PUBLISHED / "marieswaran2021_specimens.csv")
    areas = d.groupby("strain_rate_per_s")["area_mm2_inferred"].mean()
    m = ligfit.DeVitaSlaughter()  # alpha 1.14, beta 2, K 1000 MPa, eta 70 MPa s
    for rate, A in areas.items():
        v = rate * 30.0
        for dl, lo, hi in ((9.0, 220, 340), (14.0, 670, 1030)):
            F = float(m.force_N(dl, v / (30.0 + dl), area_mm2=A, length_mm=30.0))
            assert 0.95 * lo <= F <= 1.05 * hi, (rate, dl, F)


def test_devita_parameter_derivatives_match_finite_differences():
    m = ligfit.DeVitaSlaughter(alpha=0.4, beta=2.7, K_MPa=350.0, eta_MPa_s=25.0)
    e = np.linspace(0.005, 0.6, 40)
    r = np.linspace(0.001, 3.0, 40)
    g = m.stress_gradient(e, r)
    for name in m.parameter_names():
        v = getattr(m, name)
        h = 1e-6 * v
        fd = (m.with_values(**{name: v + h}).nominal_stress_MPa(e, r)
              - m.with_values(**{name: v - h}).nominal_stress_MPa(e, r)) / (2 * h)
        np.testing.assert_allclose(g[name], fd, rtol=1e-6, atol=1e-12 * np.abs(fd).max())
    # the optimiser's cheaper gradient (forward difference in the order of γ): the same
    # analytic columns, beta within 1e-5 of the finite differences (1e-6 of the column's
    # largest value where it changes sign); ``wrt`` keeps only the parameters asked for
    gs = m.stress_gradient(e, r, search=True)
    for name in ("alpha", "K_MPa", "eta_MPa_s"):
        np.testing.assert_array_equal(gs[name], g[name])
    fd_beta = (m.with_values(beta=2.7 + 2.7e-6).nominal_stress_MPa(e, r)
               - m.with_values(beta=2.7 - 2.7e-6).nominal_stress_MPa(e, r)) / 5.4e-6
    np.testing.assert_allclose(gs["beta"], fd_beta, rtol=1e-5, atol=1e-6 * np.abs(fd_beta).max())
    part = m.stress_gradient(e, r, wrt=["K_MPa", "eta_MPa_s"])
    assert sorted(part) == ["K_MPa", "eta_MPa_s"]
    np.testing.assert_array_equal(part["K_MPa"], g["K_MPa"])
    # tangent stiffness = dP/de at fixed rate
    h = 1e-7
    fd = (m.nominal_stress_MPa(e + h, r) - m.nominal_stress_MPa(e - h, r)) / (2 * h)
    np.testing.assert_allclose(m.tangent_stiffness_MPa(e, r), fd, rtol=1e-5)


def test_unloading_is_clipped_per_fibre_never_negative():
    m = ligfit.DeVitaSlaughter(alpha=0.2, beta=2.0, K_MPa=500.0, eta_MPa_s=100.0)
    e, r = 0.1, -0.3  # printed formula would give K G + eta r F < 0 here
    K, eta = 500.0, 100.0
    printed = float(ligfit.DeVitaSlaughter(0.2, 2.0, 500.0, 0.0).nominal_stress_MPa(e, 0)) \
        + eta * r * float(m.recruited_fraction(e))
    assert printed < 0
    got = float(m.nominal_stress_MPa(e, r))
    # independent: integrate only fibres whose stress K(e - x) + eta r is positive
    c = e + eta * r / K
    ref = float(mp.quad(lambda x: (K * (e - x) + eta * r) * 2 / x * (x / 0.2) ** 2
                        * mp.exp(-((x / 0.2) ** 2)), [0, c])) if c > 0 else 0.0
    assert got >= 0 and got == pytest.approx(ref, rel=1e-10, abs=1e-14)


def test_registry_lookup_and_did_you_mean():
    assert get_model("devita-slaughter") is ligfit.DeVitaSlaughter
    with pytest.raises(LigfitError, match="did you mean 'blankevoort'"):
        get_model("blankevort")


@pytest.mark.parametrize("name", sorted(REGISTRY))
def test_model_contract(name):
    cls = get_model(name)
    m = cls.default()
    assert m.name == name and m.reference
    table = cls.parameter_table
    assert [p.name for p in table] == list(m.values())
    for p in table:
        assert p.lower <= p.default <= p.upper and p.meaning
    assert isinstance(hash(m), int)  # frozen
    from dataclasses import FrozenInstanceError

    with pytest.raises(FrozenInstanceError):
        m.__setattr__(table[0].name, 1.0)
    # zero stress at zero strain, non-negative and increasing along a constant-rate ramp
    sim = ligfit.simulate(m, ConstantCrosshead(0.03, max_strain=0.3, n=200), area_mm2=50,
                          length_mm=30)
    assert sim.force_N[0] == pytest.approx(0.0, abs=1e-9)
    assert np.all(sim.force_N >= 0) and np.all(np.diff(sim.force_N) >= -1e-9)
    assert sim.force_N[-1] > 0
    # force = A x stress
    np.testing.assert_allclose(sim.force_N, 50 * sim.stress_MPa)
    # out-of-range parameters are refused
    with pytest.raises(LigfitError):
        cls(**{**m.values(), table[0].name: table[0].lower - 1.0})
    # gradients agree with central differences along the ramp
    g = m.history_gradient(sim.time_s, sim.log_strain) if hasattr(m, "history_gradient") \
        else m.stress_gradient(sim.log_strain, sim.log_strain_rate_per_s, sim.time_s)
    for p in table:
        v = getattr(m, p.name)
        h = 1e-6 * max(abs(v), 1e-3)
        hi, lo = min(v + h, p.upper), max(v - h, p.lower)
        sp = m.with_values(**{p.name: hi}).stress_along_MPa(sim.time_s, sim.log_strain,
                                                             sim.log_strain_rate_per_s)
        sm = m.with_values(**{p.name: lo}).stress_along_MPa(sim.time_s, sim.log_strain,
                                                             sim.log_strain_rate_per_s)
        np.testing.assert_allclose(g[p.name], (sp - sm) / (hi - lo), rtol=1e-4,
                                   atol=1e-7 * max(1.0, np.abs(sp).max()))


def test_qlv_ramp_matches_direct_numerical_convolution():
    m = ligfit.QLV(A_MPa=1.5, B=12.0, g1=0.3, tau1_s=0.5, g2=0.2, tau2_s=20.0)
    t = np.linspace(0, 4.0, 4001)
    e = np.log1p(0.08 * t)  # constant crosshead speed, 8 %/s nominal
    got = m.stress_history_MPa(t, e)
    # direct O(n²) convolution sigma(t) = sum G(t - s_k) d sigma_e(s_k), midpoint rule
    se = m.elastic_stress_MPa(e)
    dse = np.diff(se)
    mid = 0.5 * (t[1:] + t[:-1])
    ref = np.array([np.sum(m.relaxation(tn - mid[:n]) * dse[:n]) for n, tn in enumerate(t)])
    np.testing.assert_allclose(got[1:], ref[1:], rtol=2e-5)


def test_qlv_relaxes_under_a_hold():
    m = ligfit.QLV()
    t = np.concatenate([np.linspace(0, 1, 200), np.linspace(1.01, 500, 400)])
    e = np.log1p(np.minimum(t, 1.0) * 0.1)
    s = m.stress_history_MPa(t, e)
    # reference: sigma(t) = int_0^1 G(t - u) d sigma_e/du du over the ramp, fine midpoint rule
    u = np.linspace(0, 1, 200001)
    dse = np.diff(m.elastic_stress_MPa(np.log1p(0.1 * u)))
    um = 0.5 * (u[1:] + u[:-1])
    for k in (199, 300, len(t) - 1):
        ref = np.sum(m.relaxation(t[k] - um) * dse)
        assert s[k] == pytest.approx(ref, rel=1e-5)
    ginf = 1 - m.g1 - m.g2
    assert s[199] > s[-1] > ginf * float(m.elastic_stress_MPa(e[-1]))


def test_blankevoort_matches_opensim_formula():
    m = ligfit.Blankevoort(E_MPa=80.0, transition_strain=0.06, damping_MPa_s=0.5)
    eng = np.array([-0.01, 0.0, 0.03, 0.06, 0.1])
    el = np.log1p(eng)
    rate_eng = 0.2
    rl = rate_eng / (1 + eng)
    spring = np.where(eng <= 0, 0, np.where(eng <= 0.06, 0.5 * 80 * eng**2 / 0.06,
                                            80 * (eng - 0.03)))
    damp = np.where(eng > 0, 0.5 * rate_eng, 0.0)
    np.testing.assert_allclose(m.nominal_stress_MPa(el, rl), spring + damp, rtol=1e-12,
                               atol=1e-15)
    assert float(m.nominal_stress_MPa(np.log1p(0.05), -5.0)) == pytest.approx(
        0.5 * 80 * 0.05**2 / 0.06)  # no damping while shortening


def test_protocol_strain_rates_match_closed_forms():
    L = 32.0
    t, dL, r = ConstantCrosshead(0.3, max_strain=0.3, n=50).history(L)
    v = 0.3 * L
    np.testing.assert_allclose(dL, v * t)
    np.testing.assert_allclose(r, v / (L + v * t))
    assert r[-1] == pytest.approx(0.3 / 1.3)
    t, dL, r = ConstantLogRate(0.1, max_strain=0.5, n=50).history(L)
    np.testing.assert_allclose(np.log1p(dL / L), 0.1 * t, atol=1e-12)
    np.testing.assert_allclose(r, 0.1)
    tt = np.linspace(0, 2, 2001)
    dl = 3.0 * np.sin(tt) + 0.01 * np.random.default_rng(1).normal(size=tt.size)
    _, _, r = Measured(tt, dl).history(L)
    exact = 3.0 * np.cos(tt) / (L + 3.0 * np.sin(tt))
    assert np.median(np.abs(r - exact)) < 0.003  # noise of 0.01 mm is not amplified
    t, dL, r = LandingPulse().history(30.0)
    assert dL.max() == pytest.approx(0.055 * 30.0, rel=1e-3)
    assert t[np.argmax(dL)] == pytest.approx(0.06, abs=1e-3)
    fd = np.gradient(np.log1p(dL / 30.0), t)  # numerical derivative of the positions
    away = np.abs(t - 0.06) > 1e-3  # central differences straddle the curvature jump at the peak
    np.testing.assert_allclose(r[away][1:-1], fd[away][1:-1], atol=2e-3 * np.abs(r).max())
    d = smooth_derivative(t, dL)  # smoothing differentiator on a smooth record
    assert np.median(np.abs(d / (30.0 + dL) - r)) < 0.01 * np.abs(r).max()


def test_force_n_uses_log_strain_of_elongation():
    m = ligfit.DeVitaSlaughter()
    F = m.force_N(np.array([3.0, 9.0]), 0.01, area_mm2=60.0, length_mm=30.0)
    np.testing.assert_allclose(F, 60.0 * m.nominal_stress_MPa(np.log1p(np.array([0.1, 0.3])),
                                                              0.01))


def test_base_model_is_abstract():
    with pytest.raises(NotImplementedError):
        Model.nominal_stress_MPa(ligfit.DeVitaSlaughter(), 0.1, 0.1)


def test_qlv_long_histories_and_huge_steps_stay_finite_and_match_one_chunk():
    m = ligfit.QLV(tau1_s=1e-3, tau2_s=1.0)
    t = np.concatenate([np.linspace(0, 1, 50), [5.0, 2000.0], np.linspace(2001, 2400, 50)])
    e = np.log1p(0.05 * np.minimum(t, 3.0))
    s = m.stress_history_MPa(t, e)
    assert np.isfinite(s).all()
    ginf = 1 - m.g1 - m.g2
    assert s[-1] == pytest.approx(ginf * float(m.elastic_stress_MPa(e[-1])), rel=1e-12)
    # the chunked path (elapsed >> 600 tau) agrees with the one-chunk path where both apply
    t2 = np.linspace(0, 3, 3000)
    e2 = np.log1p(0.05 * t2)
    fast = ligfit.QLV(tau1_s=0.1, tau2_s=1.0).stress_history_MPa(t2, e2)  # elapsed 30 tau
    slow = ligfit.QLV(tau1_s=0.001, tau2_s=1.0).stress_history_MPa(t2, e2)  # 3000 tau
    assert np.isfinite(slow).all() and np.isfinite(fast).all()
    ref = [np.sum(ligfit.QLV(tau1_s=0.001, tau2_s=1.0).relaxation(t2[k] - 0.5 * (
        t2[1:k + 1] + t2[:k])) * np.diff(ligfit.QLV().elastic_stress_MPa(e2[:k + 1])))
        for k in (100, 2999)]
    np.testing.assert_allclose(slow[[100, 2999]], ref, rtol=1e-3)


def test_qlv_fung_quadrature_matches_the_exponential_integral_form():
    m = ligfit.QLVFung(A_MPa=1.0, B=10.0, C=0.3, tau1_s=0.01, tau2_s=100.0)
    tau, g, ginf = m.prony()
    t = np.logspace(-3, 3, 200)
    prony = ginf + (g[:, None] * np.exp(-t[None, :] / tau[:, None])).sum(axis=0)
    np.testing.assert_allclose(prony, m.relaxation(t), rtol=2e-4)
    assert float(m.relaxation(np.inf)) == pytest.approx(1 / (1 + 0.3 * np.log(1e4)))
    # ramp response against direct convolution with the exact G(t)
    tt = np.linspace(0, 3, 3001)
    e = np.log1p(0.1 * tt)
    got = m.stress_history_MPa(tt, e)
    dse = np.diff(m.elastic_stress_MPa(e))
    mid = 0.5 * (tt[1:] + tt[:-1])
    for k in (300, 1500, 3000):
        ref = np.sum(m.relaxation(tt[k] - mid[:k]) * dse[:k])
        assert got[k] == pytest.approx(ref, rel=5e-4)


@pytest.mark.slow
def test_qlv_histories_computed_as_rows_match_one_curve_at_a_time():
    # the fit hands a QLV model all curves at once, as rows padded to one length; each row
    # must be what the curve gives alone: the SYNTHETIC demo study's curves, of unequal
    # lengths, with time constants that let all rows be computed at once (elapsed time
    # <= 600 tau) and with a short one that makes the recursion go in chunks, row by row
    from ligfit.datasets import demo_study_path
    from ligfit.fitting.curves import prepare_curves
    from ligfit.fitting.problem import _Problem, _weights
    from ligfit.models.qlv import QLVFung

    st = ligfit.load_study(demo_study_path())
    curves = prepare_curves(st, max_strain=0.3, history=True)
    assert len({len(c.force_N) for c in curves}) > 1
    span = max(float(c.time_s[-1] - c.time_s[0]) for c in curves)
    w = _weights(curves, "curve")
    for tau1 in (span / 500, span / 5000):  # all rows at once; in chunks
        for cls, kw in ((ligfit.QLV, dict(A_MPa=0.62, B=8.1, g1=0.13, tau1_s=tau1, g2=0.35,
                                          tau2_s=10 * span)),
                        (QLVFung, dict(A_MPa=0.62, B=8.1, C=3.6, tau1_s=tau1,
                                       tau2_s=10 * span))):
            rows = _Problem(cls, curves, list(kw), {}, w)
            alone = _Problem(cls, curves, list(kw), {}, w)
            alone._rows = None
            assert rows._rows is not None
            th = rows.to_theta(kw)
            m = cls(**kw)
            np.testing.assert_allclose(rows.predict(m, th), alone.predict(m, th), rtol=1e-14,
                                       atol=1e-14)
            J1, J2 = rows.jacobian(th), alone.jacobian(th)
            np.testing.assert_allclose(J1, J2, rtol=0, atol=1e-10 * np.abs(J2).max())


def test_qlv_tau_derivative_of_its_terms_matches_the_closed_form_of_a_ramp():
    """For a linear ramp σᵉ = c t the Prony term is h = c τ (1 − e^(−t/τ)) exactly, so
    ∂h/∂τ = c (1 − e^(−x) (1 + x)), x = t/τ (hand calculation); the recursion's derivative
    must give it on an uneven time axis.  A history over 600 τ long takes the central-
    difference path, which must agree with the closed form too."""
    from ligfit.models.qlv import prony_terms, prony_terms_and_tau_derivatives

    rng = np.random.default_rng(1)
    t = np.cumsum(np.r_[0.0, rng.uniform(0.001, 0.05, size=299)])
    c = 2.5
    tau = np.array([0.3, 1.0, 10.0])
    h, q = prony_terms_and_tau_derivatives(t, c * t, tau)
    np.testing.assert_array_equal(h, prony_terms(t, c * t, tau))  # the same terms
    for i, T in enumerate(tau):
        x = t / T
        exact = c * (-np.expm1(-x) - x * np.exp(-x))
        np.testing.assert_allclose(q[i], exact, rtol=1e-12, atol=1e-15)
    # rows of several histories, as the fits batch them, and a long history (> 600 τ)
    rows = np.vstack([t, 2 * t])
    _, qr = prony_terms_and_tau_derivatives(rows, c * rows, tau[:1])
    np.testing.assert_allclose(qr[0, 0], q[0], rtol=1e-12, atol=1e-15)
    _, ql = prony_terms_and_tau_derivatives(t, c * t, np.array([0.01]))
    x = t / 0.01
    np.testing.assert_allclose(ql[0], c * (-np.expm1(-x) - x * np.exp(-x)), rtol=1e-6)
