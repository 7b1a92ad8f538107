"""Fung's quasi-linear viscoelasticity with an exponential elastic response.

References
----------
Fung Y.C. (1972) Stress-strain-history relations of soft tissues in simple
elongation. In: Biomechanics, its Foundations and Objectives, 181-208.
Abramowitch S.D., Woo S.L-Y. (2004) J Biomech Eng 126:92-97 (QLV for ligaments).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from ..core.errors import LigfitError
from .base import Model, Parameter, register


def prony_terms(time_s: np.ndarray, elastic: np.ndarray, tau: np.ndarray) -> np.ndarray:
    """hᵢ(t) = ∫ exp(−(t−s)/τᵢ) dσᵉ/ds ds for unit weights, one row per τᵢ (σᵉ piecewise linear).

    The recursion hᵢ(n) = aₙ hᵢ(n−1) + Δσᵉₙ τᵢ/Δtₙ (1 − aₙ), aₙ = exp(−Δtₙ/τᵢ), is exact for
    piecewise-linear σᵉ and is solved in O(n) with vectorised cumulative sums, in chunks
    short enough (≤ 500 τ) that the scaling factors cannot overflow.

    ``time_s`` and ``elastic`` may hold several histories of one length as rows (shape
    (m, n)); the result then has shape (len(tau), m, n), each row as if computed alone.
    """
    t = np.asarray(time_s, float)
    se = np.asarray(elastic, float)
    tau = np.asarray(tau, float)
    out = np.zeros((len(tau), *t.shape))
    if t.shape[-1] < 2:
        return out
    dt = np.diff(t, axis=-1)
    dse = np.diff(se, axis=-1)
    if np.any(dt <= 0):
        raise LigfitError("QLV needs strictly increasing time; found repeated or decreasing "
                          "time samples; resample the history")
    X = dt[None, ...] / tau.reshape((-1,) + (1,) * dt.ndim)
    with np.errstate(invalid="ignore", divide="ignore"):
        frac = np.where(X > 1e-8, -np.expm1(-X) / np.where(X > 0, X, 1.0), 1.0 - X / 2)
    B = dse[None, ...] * frac
    elapsed = np.cumsum(X, axis=-1)
    one = elapsed[..., -1] <= 600.0  # these rows in one chunk: all their terms at once
    if one.all():
        scale = np.exp(elapsed)
        out[..., 1:] = np.cumsum(B * scale, axis=-1) / scale
        return out
    if t.ndim > 1:  # some rows need chunks: each row alone
        for i in range(t.shape[0]):
            out[:, i] = prony_terms(t[i], se[i], tau)
        return out
    for k in range(len(tau)):
        h = out[k, 1:]
        el_k, b = elapsed[k], B[k]
        start, carry = 0, 0.0
        while start < len(dt):
            base = el_k[start - 1] if start else 0.0
            first = el_k[start]
            stop = max(int(np.searchsorted(el_k, first + 500.0, side="right")), start + 1)
            scale = np.exp(el_k[start:stop] - first)  # <= e^500 within a chunk
            h[start:stop] = (carry * np.exp(base - first) + np.cumsum(b[start:stop] * scale)) \
                / scale
            carry = h[stop - 1]
            start = stop
    return out


def prony_terms_and_tau_derivatives(time_s: np.ndarray, elastic: np.ndarray, tau: np.ndarray
                                    ) -> tuple[np.ndarray, np.ndarray]:
    """The terms hᵢ of :func:`prony_terms` and their exact derivatives ∂hᵢ/∂τᵢ.

    Differentiating the recursion hᵢ(n) = aₙ hᵢ(n−1) + Δσᵉₙ φ(Xₙ), Xₙ = Δtₙ/τᵢ, aₙ = e^(−Xₙ),
    φ(X) = (1 − e^(−X))/X, gives one of the same form for qᵢ = ∂hᵢ/∂τᵢ::

        qᵢ(n) = aₙ qᵢ(n−1) + (aₙ Xₙ/τᵢ) hᵢ(n−1) + Δσᵉₙ (1 − aₙ(1 + Xₙ)) / (Xₙ τᵢ)

    solved with the same cumulative sums as hᵢ (half the work of central differences, which
    need the terms at τ ± δ).  Histories that need chunks (more than 600 τ long) fall back to
    central differences of :func:`prony_terms`.
    """
    t = np.asarray(time_s, float)
    se = np.asarray(elastic, float)
    tau = np.asarray(tau, float)
    if t.shape[-1] < 2:
        z = np.zeros((len(tau), *t.shape))
        return z, z.copy()
    dt = np.diff(t, axis=-1)
    col = tau.reshape((-1,) + (1,) * dt.ndim)
    X = dt[None, ...] / col
    elapsed = np.cumsum(X, axis=-1)
    if np.any(dt <= 0) or not np.all(elapsed[..., -1] <= 600.0):
        h = prony_terms(t, se, tau)  # raises on a bad time axis
        step = 1e-5 * tau
        hh = prony_terms(t, se, np.concatenate([tau + step, tau - step]))
        k = len(tau)
        return h, (hh[:k] - hh[k:]) / (2 * step).reshape(col.shape)
    dse = np.diff(se, axis=-1)[None, ...]
    a = np.exp(-X)
    one_minus_a = -np.expm1(-X)
    small = X < 1e-4  # series, where 1 − a(1 + X) loses digits
    with np.errstate(invalid="ignore", divide="ignore"):
        # φ exactly as prony_terms takes it, so that hᵢ is its hᵢ to the last bit
        phi = np.where(X > 1e-8, one_minus_a / np.where(X > 0, X, 1.0), 1.0 - X / 2)
        psi = np.where(small, X / 2 - X * X / 3 + X ** 3 / 8,
                       (one_minus_a - X * a) / np.where(small, 1.0, X))
    scale = np.exp(elapsed)
    h = np.zeros((len(tau), *t.shape))
    h[..., 1:] = np.cumsum(dse * phi * scale, axis=-1) / scale
    source = (a * X * h[..., :-1] + dse * psi) / col
    q = np.zeros_like(h)
    q[..., 1:] = np.cumsum(source * scale, axis=-1) / scale
    return h, q


def weighted_terms(g: np.ndarray, h: np.ndarray) -> np.ndarray:
    """Σᵢ gᵢ hᵢ over the first axis of ``h`` (the terms of :func:`prony_terms`)."""
    return np.tensordot(np.asarray(g, float), h, axes=1)


def prony_convolution(time_s: np.ndarray, elastic: np.ndarray, g: np.ndarray,
                      tau: np.ndarray) -> np.ndarray:
    """σ(t) = g∞ σᵉ(t) + Σᵢ gᵢ ∫ exp(−(t−s)/τᵢ) dσᵉ/ds ds, σᵉ piecewise linear in time.

    See :func:`prony_terms` for the algorithm (and for several histories as rows).
    """
    se = np.asarray(elastic, float)
    h = prony_terms(time_s, se, np.asarray(tau, float))
    return (1.0 - np.sum(g)) * se + weighted_terms(g, h)


_ELASTIC_PARAMETERS = (
    Parameter("A_MPa", "MPa", 2.0, 1e-6, 1e5, "elastic response scale"),
    Parameter("B", "", 10.0, 1e-3, 200.0, "elastic response exponent"),
)


class _QuasiLinear(Model):
    """What both QLV forms share: σᵉ = A (e^(Bε) − 1) on engineering strain, and the stress
    at ε after a constant log-strain-rate ramp from rest (for :meth:`nominal_stress_MPa`)."""

    A_MPa: float
    B: float
    batched_history = True
    scale_parameters = ("A_MPa",)

    def relaxation(self, time_s: Any) -> np.ndarray:
        raise NotImplementedError

    def elastic_stress_MPa(self, log_strain: Any) -> np.ndarray:
        """Instantaneous elastic response σᵉ (MPa), zero in compression."""
        eng = np.expm1(np.maximum(np.asarray(log_strain, float), 0.0))
        return self.A_MPa * np.expm1(self.B * eng)

    def _elastic_and_dB(self, log_strain: Any) -> tuple[np.ndarray, np.ndarray]:
        eng = np.expm1(np.maximum(np.asarray(log_strain, float), 0.0))
        return self.A_MPa * np.expm1(self.B * eng), self.A_MPa * eng * np.exp(self.B * eng)

    def nominal_stress_MPa(self, log_strain: Any, log_strain_rate_per_s: Any) -> np.ndarray:
        """Stress at ε reached by a ramp at constant log-strain rate ε̇ from an unstrained rest.

        Zero rate gives the fully relaxed response G(∞) σᵉ(ε).
        """
        e, r = np.broadcast_arrays(np.asarray(log_strain, float),
                                   np.asarray(log_strain_rate_per_s, float))
        out = np.zeros(e.shape)
        for rate in np.unique(r):
            m = r == rate
            emax = float(e[m].max()) if e[m].size else 0.0
            if emax <= 0:
                continue
            if rate <= 0:  # infinitely slow: the fully relaxed response
                out[m] = float(self.relaxation(np.inf)) * self.elastic_stress_MPa(e[m])
                continue
            grid = np.linspace(0.0, emax, 4001)
            s = self.stress_history_MPa(grid / rate, grid)
            out[m] = np.interp(e[m], grid, s)
        return np.where(e > 0, out, 0.0)


@register
@dataclass(frozen=True)
class QLV(_QuasiLinear):
    """Fung QLV: σ(t) = ∫ G(t − s) dσᵉ(ε(s))/ds ds, engineering strain ε = e^(ε_log) − 1.

    Elastic response σᵉ = A (e^(Bε) − 1); reduced relaxation function
    G(t) = g∞ + g1 e^(−t/τ1) + g2 e^(−t/τ2), g∞ = 1 − g1 − g2.

    Parameters
    ----------
    A_MPa : float
        Elastic response scale (MPa).
    B : float
        Elastic response exponent (dimensionless).
    g1, g2 : float
        Prony weights (dimensionless, g1 + g2 < 1).
    tau1_s, tau2_s : float
        Relaxation times (s).
    """

    A_MPa: float = 2.0
    B: float = 10.0
    g1: float = 0.3
    tau1_s: float = 1.0
    g2: float = 0.2
    tau2_s: float = 100.0

    name = "qlv"
    has_memory = True
    reference = "Fung (1972); Abramowitch & Woo (2004) J Biomech Eng 126:92"
    parameter_table = _ELASTIC_PARAMETERS + (
        Parameter("g1", "", 0.3, 0.0, 0.49, "Prony weight of the short time constant"),
        Parameter("tau1_s", "s", 1.0, 1e-4, 1e4, "short relaxation time"),
        Parameter("g2", "", 0.2, 0.0, 0.49, "Prony weight of the long time constant"),
        Parameter("tau2_s", "s", 100.0, 1e-3, 1e6, "long relaxation time"),
    )

    def relaxation(self, time_s: Any) -> np.ndarray:
        """Reduced relaxation function G(t), G(0) = 1."""
        t = np.asarray(time_s, float)
        return (1 - self.g1 - self.g2 + self.g1 * np.exp(-t / self.tau1_s)
                + self.g2 * np.exp(-t / self.tau2_s))

    def stress_history_MPa(self, time_s: Any, log_strain: Any) -> np.ndarray:
        return prony_convolution(np.asarray(time_s, float), self.elastic_stress_MPa(log_strain),
                                 np.array([self.g1, self.g2]),
                                 np.array([self.tau1_s, self.tau2_s]))

    def history_gradient(self, time_s: Any, log_strain: Any) -> dict[str, np.ndarray]:
        """∂σ/∂parameter along a history, analytic in every parameter (τ through
        :func:`prony_terms_and_tau_derivatives`)."""
        t = np.asarray(time_s, float)
        se, dse_dB = self._elastic_and_dB(log_strain)
        tau = np.array([self.tau1_s, self.tau2_s])
        g = np.array([self.g1, self.g2])
        h, dh_dtau = prony_terms_and_tau_derivatives(t, se, tau)
        hB = prony_terms(t, dse_dB, tau)
        ginf = 1.0 - g.sum()
        sigma = ginf * se + weighted_terms(g, h)
        out = {"A_MPa": sigma / self.A_MPa, "B": ginf * dse_dB + weighted_terms(g, hB),
               "g1": h[0] - se, "g2": h[1] - se}
        for i, name in enumerate(("tau1_s", "tau2_s")):
            out[name] = g[i] * dh_dtau[i]
        return out


@register
@dataclass(frozen=True)
class QLVFung(_QuasiLinear):
    """Fung QLV with the continuous (box) relaxation spectrum.

    G(t) = [1 + C (E1(t/τ2) − E1(t/τ1))] / [1 + C ln(τ2/τ1)], E1 the exponential integral
    (Fung 1972).  The box spectrum C/τ on [τ1, τ2] is integrated in ln τ by Gauss-Legendre
    quadrature (8 nodes per decade), which turns G into a Prony series evaluated with the
    same O(n) recursion as :class:`QLV`; elastic response σᵉ = A (e^(Bε) − 1).

    Parameters
    ----------
    A_MPa, B : float
        Elastic response (MPa, dimensionless).
    C : float
        Magnitude of viscous effects (dimensionless).
    tau1_s, tau2_s : float
        Short and long limits of the relaxation spectrum (s), τ1 < τ2.
    """

    A_MPa: float = 2.0
    B: float = 10.0
    C: float = 0.1
    tau1_s: float = 0.05
    tau2_s: float = 500.0

    name = "qlv-fung"
    has_memory = True
    reference = "Fung (1972) continuous reduced relaxation spectrum"
    parameter_table = _ELASTIC_PARAMETERS + (
        Parameter("C", "", 0.1, 0.0, 10.0, "magnitude of viscous effects"),
        Parameter("tau1_s", "s", 0.05, 1e-5, 1e3, "short limit of the relaxation spectrum"),
        Parameter("tau2_s", "s", 500.0, 1e-3, 1e7, "long limit of the relaxation spectrum"),
    )

    def __post_init__(self) -> None:
        self._check()
        if not self.tau1_s < self.tau2_s:
            raise LigfitError(f"qlv-fung: tau1_s must be below tau2_s; found {self.tau1_s:.6g} "
                              f"and {self.tau2_s:.6g}; swap or correct them (in a fit: the "
                              "data do not separate the spectrum's two limits; hold one, e.g. "
                              "--fix tau2_s=500, or fit qlv)")

    def _box_quadrature(self) -> tuple[np.ndarray, np.ndarray]:
        """Gauss-Legendre nodes τₖ and weights of ∫ d(ln τ) over [ln τ1, ln τ2]."""
        u1, u2 = np.log(self.tau1_s), np.log(self.tau2_s)
        n = max(8, int(np.ceil(8 * (u2 - u1) / np.log(10.0))))
        x, w = np.polynomial.legendre.leggauss(n)
        return np.exp(0.5 * (u2 - u1) * x + 0.5 * (u1 + u2)), 0.5 * (u2 - u1) * w

    def prony(self) -> tuple[np.ndarray, np.ndarray, float]:
        """Time constants, weights and g∞ of the quadrature of the box spectrum."""
        tau, dlnw = self._box_quadrature()
        norm = 1.0 + self.C * np.log(self.tau2_s / self.tau1_s)
        return tau, self.C * dlnw / norm, 1.0 / norm

    def relaxation(self, time_s: Any) -> np.ndarray:
        """Reduced relaxation function from the exponential integral (exact form)."""
        from scipy.special import exp1

        t = np.maximum(np.asarray(time_s, float), 1e-300)
        num = 1.0 + self.C * (exp1(t / self.tau2_s) - exp1(t / self.tau1_s))
        return num / (1.0 + self.C * np.log(self.tau2_s / self.tau1_s))

    def stress_history_MPa(self, time_s: Any, log_strain: Any) -> np.ndarray:
        tau, g, ginf = self.prony()
        se = self.elastic_stress_MPa(log_strain)
        return ginf * se + weighted_terms(g, prony_terms(np.asarray(time_s, float), se, tau))

    def history_gradient(self, time_s: Any, log_strain: Any) -> dict[str, np.ndarray]:
        """∂σ/∂parameter: analytic in A, B, C; τ1, τ2 (which move the nodes) by differences."""
        t = np.asarray(time_s, float)
        el = np.asarray(log_strain, float)
        se, dse_dB = self._elastic_and_dB(el)
        tau, dlnw = self._box_quadrature()
        L = np.log(self.tau2_s / self.tau1_s)
        norm = 1.0 + self.C * L
        g, ginf = self.C * dlnw / norm, 1.0 / norm
        h = prony_terms(t, se, tau)
        hB = prony_terms(t, dse_dB, tau)
        out = {"A_MPa": (ginf * se + weighted_terms(g, h)) / self.A_MPa,
               "B": ginf * dse_dB + weighted_terms(g, hB),
               "C": (-L * se + weighted_terms(dlnw, h)) / norm**2}
        for name in ("tau1_s", "tau2_s"):
            v = getattr(self, name)
            step = 1e-5 * v
            hi = self.with_values(**{name: v + step}).stress_history_MPa(t, el)
            lo = self.with_values(**{name: v - step}).stress_history_MPa(t, el)
            out[name] = (hi - lo) / (2 * step)
        return out
