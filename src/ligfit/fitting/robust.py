"""Intervals for the design of a multi-specimen fit: a cluster-robust covariance by specimen,
and the residual diagnostics that say when the white-noise interval is not to be read
(ligfit/docs/statistics.md, "Intervals of a fit over several specimens").

The white-noise covariance s²(JᵀJ)⁻¹ of a least-squares fit assumes that every sample's
error is independent with one variance.  Force–elongation curves break both: a curve's
residuals are correlated along it (the model misfits in smooth waves; a sample's error is
mostly its neighbour's), and specimens differ, so one specimen's whole curve lies above or
below the fit.  Both make the errors of one specimen's samples dependent and the errors of
different specimens independent: the design of a clustered sample (Liang & Zeger 1986).
The sandwich

    V = B M B,   B = (JᵀJ)⁻¹,   M = Σ_g J_gᵀ A_g r_g r_gᵀ A_g J_g

sums the score J_gᵀ r_g of each specimen g (its rows of the weighted Jacobian J and residual
r), so it holds whatever the correlation within a specimen, and it is consistent for the
parameters of the average curve when specimens differ.  With a few dozen specimens it is
too small; the CR2 correction A_g = (I − H_gg)^(−1/2), H_gg = J_g B J_gᵀ (Bell & McCaffrey
2002) makes it unbiased for independent homoscedastic errors, and Student t quantiles on
G − 1 degrees of freedom (G specimens) replace the normal ones (Cameron & Miller 2015, §VI).
H_gg has rank at most p (free parameters), so A_g is computed from a thin SVD of J_g B^(1/2):
no n_g × n_g matrix is formed.

It costs one SVD per specimen of the Jacobian the fit already has: no refit.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

#: the cluster-robust covariance is the default when the fit has at least this many
#: specimens beyond its free parameters (the meat Σ s_g s_gᵀ has rank at most G − 1, since
#: the scores sum to zero at the optimum; with G ≤ p it is singular)
MIN_EXTRA_CLUSTERS = 2
#: a curve's residuals are called correlated when the median over curves of their lag-1
#: autocorrelation reaches this (white noise of 60-500 samples: |lag-1| < 0.15 in 95 %)
CORRELATED_LAG1 = 0.5
#: the specimens' own fits are said to scatter more than the noise explains when the
#: cluster-robust variance exceeds the one the curves' own (correlation-corrected) noise
#: implies by this factor, for the best-determined parameter combination
SCATTER_VARIANCE_RATIO = 6.0

#: measured coverage of the cluster-robust 95 % ``ci95`` (benchmarks/coverage.py, 3 rates,
#: 200 studies per scenario; README "Intervals that cover"): specimens per rate -> the lowest
#: coverage over the parameters and the scenarios white, AR(1), scatter, both
ROBUST_MEASURED = {4: 0.895, 6: 0.92}
#: the fewest specimens per rate at which it covered at least 92 % in every scenario
ROBUST_CALIBRATED_PER_RATE = 6


def calibration_note(per_rate: int) -> str:
    """Why ``ci95`` (cluster-robust) is not calibrated with ``per_rate`` specimens at the
    thinnest rate ('' from :data:`ROBUST_CALIBRATED_PER_RATE` up)."""
    if per_rate >= ROBUST_CALIBRATED_PER_RATE:
        return ""
    good = ROBUST_MEASURED[ROBUST_CALIBRATED_PER_RATE]
    measured = [k for k in ROBUST_MEASURED if k <= per_rate]
    if measured:
        k = max(measured)
        seen = (f"in simulation with {k} specimens per rate (3 rates) it covered the truth in "
                f"as few as {100 * ROBUST_MEASURED[k]:.1f} % of studies (nominal 95 %)")
    else:
        k = min(ROBUST_MEASURED)
        seen = (f"its coverage was not measured below {k} specimens per rate, where it was "
                f"as low as {100 * ROBUST_MEASURED[k]:.1f} % (nominal 95 %)")
    return (f"ci95 (cluster-robust by specimen) is not calibrated at {per_rate} specimen(s) "
            f"per rate: {seen}, and at least {100 * good:.0f} % with "
            f"{ROBUST_CALIBRATED_PER_RATE} per rate; read it as somewhat narrow, or test more "
            "specimens")


@dataclass(frozen=True)
class ClusterCovariance:
    """The cluster-robust covariance of a fit (natural parameter scale).

    ``cov`` (p × p, free model parameters then slacks), ``n_clusters`` G, ``dof`` the t
    degrees of freedom G − 1, ``method`` in words (``cluster-robust CR2 by specimen, t 17
    df``)."""

    cov: np.ndarray
    n_clusters: int
    dof: int
    method: str


def cluster_ids(labels: Sequence[str]) -> np.ndarray:
    """Integer cluster index of each curve from its specimen label (first seen = 0)."""
    seen: dict[str, int] = {}
    return np.array([seen.setdefault(str(s), len(seen)) for s in labels], dtype=np.int64)


def cluster_robust(J: np.ndarray, r: np.ndarray, rows: np.ndarray, n_clusters: int,
                   kind: str = "CR2") -> np.ndarray:
    """Cluster-robust covariance B M B of least-squares estimates.

    Parameters
    ----------
    J : ndarray (n, p)
        Jacobian of the weighted residuals at the optimum (any parameter scale; the result
        is on the same scale).
    r : ndarray (n,)
        Weighted residuals at the optimum.
    rows : ndarray (n,) of int
        Cluster index of every row, 0 .. n_clusters − 1.
    n_clusters : int
        G.
    kind : {"CR2", "CR1", "CR0"}
        CR2 (Bell & McCaffrey 2002): each cluster's residuals multiplied by
        (I − H_gg)^(−1/2); CR1: the plain sum scaled by G/(G − 1) · (n − 1)/(n − p)
        (Stata's default); CR0: the plain sum.

    Returns
    -------
    ndarray (p, p)
    """
    n, p = J.shape
    if p == 0:
        return np.zeros((0, 0))
    root_b = _root_bread(J)
    scores = np.zeros((n_clusters, p))
    order = np.argsort(rows, kind="stable")
    edges = np.searchsorted(rows[order], np.arange(n_clusters + 1))
    for g in range(n_clusters):
        idx = order[edges[g]:edges[g + 1]]
        if idx.size == 0:
            continue
        Jg, rg = J[idx], r[idx]
        if kind == "CR2":
            # H_gg = Q S² Qᵀ with Q S Wᵀ the thin SVD of J_g B^(1/2); then
            # (I − H_gg)^(−1/2) r = r + Q ((1 − S²)^(−1/2) − 1) Qᵀ r
            q, s, _ = np.linalg.svd(Jg @ root_b, full_matrices=False)
            h = s ** 2
            # a direction only this cluster informs (h → 1) carries no residual: leave it
            f = np.where(h < 1.0 - 1e-9, 1.0 / np.sqrt(np.maximum(1.0 - h, 1e-300)) - 1.0,
                         0.0)
            rg = rg + q @ (f * (q.T @ rg))
        scores[g] = Jg.T @ rg
    meat = scores.T @ scores
    if kind == "CR1" and n_clusters > 1 and n > p:
        meat *= n_clusters / (n_clusters - 1) * (n - 1) / (n - p)
    bread = root_b @ root_b.T
    return bread @ meat @ bread


def _root_bread(J: np.ndarray) -> np.ndarray:
    """R with R Rᵀ = (JᵀJ)⁺, from the SVD of J with its columns scaled to unit length (so
    that parameters of different units do not decide what is negligible; the cut-off of
    :func:`~.uncertainty.covariance`, 1e-14 of the largest singular value)."""
    norms = np.sqrt(np.einsum("ij,ij->j", J, J))
    norms = np.where(norms > 0, norms, 1.0)
    _, sv, vt = np.linalg.svd(J / norms, full_matrices=False)
    keep = sv > sv[0] * 1e-14 if sv.size and sv[0] > 0 else np.zeros(len(sv), bool)
    inv_sv = np.where(keep, 1.0 / np.where(keep, sv, 1.0), 0.0)
    return (vt.T * inv_sv) / norms[:, None]


def robust_covariance(J: np.ndarray, r: np.ndarray, curve_rows: np.ndarray,
                      curve_cluster: np.ndarray, n_model: int) -> ClusterCovariance | None:
    """The CR2 covariance by specimen of a fit, or None when the fit has too few specimens
    for it (fewer than ``n_model`` + :data:`MIN_EXTRA_CLUSTERS`).

    ``curve_rows`` is the curve index of every row of ``J``; ``curve_cluster`` the cluster
    (specimen) index of every curve; ``n_model`` the free model parameters (slacks, one per
    curve, are parameters of one cluster each and do not count)."""
    G = int(curve_cluster.max()) + 1 if curve_cluster.size else 0
    if G < n_model + MIN_EXTRA_CLUSTERS:
        return None
    cov = cluster_robust(J, r, curve_cluster[curve_rows], G, "CR2")
    return ClusterCovariance(cov=cov, n_clusters=G, dof=G - 1,
                             method=f"cluster-robust CR2 by specimen, t {G - 1} df")


def lag1_autocorrelation(e: np.ndarray) -> float:
    """Lag-1 autocorrelation Σ e_i e_(i+1) / Σ e_i² of residuals about their mean (NaN with
    fewer than 3 samples or no variation)."""
    e = np.asarray(e, float)
    if e.size < 3:
        return float("nan")
    d = e - e.mean()
    den = float(d @ d)
    return float(d[:-1] @ d[1:]) / den if den > 0 else float("nan")


def effective_samples(n: int, lag1: float) -> float:
    """Effective sample size of a mean of ``n`` AR(1)-correlated samples with lag-1
    autocorrelation ``lag1``: n (1 − ρ) / (1 + ρ), within [1, n] (n for ρ ≤ 0 or NaN)."""
    if not math.isfinite(lag1) or lag1 <= 0:
        return float(n)
    return float(min(max(n * (1.0 - lag1) / (1.0 + lag1), 1.0), n))


@dataclass(frozen=True)
class ResidualDiagnostics:
    """What the residuals say about the white-noise interval.

    ``lag1`` and ``effective_n`` per curve: the lag-1 autocorrelation of the curve's
    residuals after its own (linearised) fit, and its effective sample size
    n (1 − ρ) / (1 + ρ); ``scatter_ratio`` the largest ratio of the cluster-robust variance
    of a parameter combination to the variance the curves' own noise implies (NaN without
    a cluster-robust covariance)."""

    lag1: np.ndarray
    effective_n: np.ndarray
    scatter_ratio: float


def residual_diagnostics(J: np.ndarray, r: np.ndarray, bounds: np.ndarray,
                         robust: np.ndarray | None, k: int) -> ResidualDiagnostics:
    """Lag-1 autocorrelation and effective sample size of each curve, and how much more the
    specimens scatter than their noise explains.

    Each curve's own fit is the Gauss–Newton step δ_g = argmin ‖r_g − J_g δ‖ from the global
    optimum (the specimen's parameters to first order, no refit); its residuals
    e_g = r_g − J_g δ_g are the curve's noise, free of the specimen's own deviation.  Their
    lag-1 autocorrelation ρ_g and variance s_g² give the variance the noise alone implies,

        V_noise = B Σ_g κ_g s_g² J_gᵀ J_g B,   κ_g = (1 + ρ_g) / (1 − ρ_g)

    (the long-run variance factor of AR(1) noise; where ρ_g ≥ :data:`CORRELATED_LAG1` the
    larger of ρ_g and the lag-1 of the global residuals r_g, since a curve's own fit takes
    up the slow part of correlated noise and biases ρ_g low), to compare with the cluster-robust
    ``robust`` (same scale as ``J``): the largest generalized eigenvalue of (robust,
    V_noise) over the first ``k`` (model) parameters is ``scatter_ratio``, about 1 when
    the specimens differ by their noise only.

    Parameters
    ----------
    J, r : ndarray
        Weighted Jacobian (n × p) and residuals (n) at the optimum.
    bounds : ndarray of int
        Curve c is rows bounds[c]:bounds[c + 1].
    robust : ndarray (p × p) or None
        The cluster-robust covariance on the scale of ``J``.
    k : int
        Model parameters (the first columns; slacks follow).
    """
    n_curves = len(bounds) - 1
    lag1 = np.full(n_curves, np.nan)
    ess = np.zeros(n_curves)
    p = J.shape[1]
    noise_meat = np.zeros((p, p))
    for c in range(n_curves):
        a, b = int(bounds[c]), int(bounds[c + 1])
        Jg, rg = J[a:b], r[a:b]
        if b - a == 0:
            continue
        if p:
            delta, _, rank, _ = np.linalg.lstsq(Jg, rg, rcond=1e-10)
            e = rg - Jg @ delta
        else:
            e, rank = rg, 0
        lag1[c] = lag1_autocorrelation(e)
        ess[c] = effective_samples(b - a, float(lag1[c]))
        if b - a > rank and p:
            s2 = float(e @ e) / (b - a - rank)
            rho = float(lag1[c]) if math.isfinite(lag1[c]) else 0.0
            if rho >= CORRELATED_LAG1:
                # correlated noise: after the curve's own fit its variance and lag-1 are
                # biased low (the fit takes up the slow part of the noise), so the noise is
                # taken as all the global fit leaves (r_g): the test then calls specimens
                # different only when correlated noise could not explain their spread
                glob = lag1_autocorrelation(rg)
                rho = max(rho, glob) if math.isfinite(glob) else rho
                s2 = max(s2, float(rg @ rg) / (b - a))
            rho = min(max(rho, 0.0), 0.999)
            noise_meat += (1.0 + rho) / (1.0 - rho) * s2 * (Jg.T @ Jg)
    ratio = float("nan")
    if robust is not None and k:
        root = _root_bread(J)
        bread = root @ root.T
        v_noise = (bread @ noise_meat @ bread)[:k, :k]
        v_rob = np.asarray(robust, float)[:k, :k]
        d = np.sqrt(np.maximum(np.diag(v_noise), 0.0))
        if np.all(d > 0):
            vn, vr = v_noise / np.outer(d, d), v_rob / np.outer(d, d)
            w, u = np.linalg.eigh(vn)
            ok = w > w.max() * 1e-10
            if np.any(ok):  # the noise's well-defined directions
                half = u[:, ok] / np.sqrt(w[ok])
                ratio = float(np.linalg.eigvalsh(half.T @ vr @ half).max())
    return ResidualDiagnostics(lag1=lag1, effective_n=ess, scatter_ratio=ratio)


__all__ = ["CORRELATED_LAG1", "MIN_EXTRA_CLUSTERS", "ROBUST_CALIBRATED_PER_RATE",
           "ROBUST_MEASURED", "SCATTER_VARIANCE_RATIO", "calibration_note",
           "ClusterCovariance", "ResidualDiagnostics", "cluster_ids", "cluster_robust",
           "effective_samples", "lag1_autocorrelation", "residual_diagnostics", "robust_covariance"]
