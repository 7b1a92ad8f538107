"""The summary of a global fit's optimum (:func:`ligfit.fitting.fit`): residual variance
and covariance (:class:`Estimate`), every parameter with its 95 % intervals, correlation,
identifiability, goodness per curve, information criteria and the conditions the fit was made
under (:class:`~ligfit.fitting.conditions.FitConditions`), each with its warnings in words.
:func:`ligfit.fitting.core._summarise` assembles them into the
:class:`~ligfit.fitting.result.FitResult`.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING, Any

import numpy as np

from ..core.settings import Origin
from ..stats.distributions import t_ppf
from .conditions import FitConditions
from .curves import parse_origin
from .design import at_bound, design_of
from .identifiability import identifiability
from .problem import goodness_of_fit
from .result import FitParameter
from .robust import (
    CORRELATED_LAG1,
    MIN_EXTRA_CLUSTERS,
    SCATTER_VARIANCE_RATIO,
    calibration_note,
    cluster_ids,
    residual_diagnostics,
    robust_covariance,
)
from .uncertainty import MAX_SLACK_FRACTION, covariance, domain_interval, interval_scale

if TYPE_CHECKING:  # annotations only (issue 38: the import chain)
    from ..models.base import Model, Parameter
    from .curves import FitCurve
    from .prepare import FitOptions, PreparedFit
    from .problem import _Problem
    from .robust import ClusterCovariance, ResidualDiagnostics


@dataclass(frozen=True)
class Estimate:
    """The optimum's numbers that parameters, goodness and intervals are built from.

    ``yhat`` predicted force (N); ``rss`` weighted residual sum of squares (N²); ``n``
    samples; ``n_params`` free model parameters plus slacks; ``s2`` residual variance
    rss/dof; ``jac`` ∂(weighted residual)/∂(parameter, natural scale); ``cov``, ``cond``,
    ``se`` its covariance, condition number and standard errors; ``tq`` the Student t
    quantile (0.975, dof): all under white noise.  ``robust`` is the cluster-robust
    covariance by specimen (None with too few specimens, :mod:`.robust`), ``robust_se`` and
    ``robust_tq`` (t quantile on G − 1 df) its standard errors and quantile; ``residuals``
    the per-curve diagnostics.
    """

    model: Model
    yhat: np.ndarray
    rss: float
    n: int
    n_params: int
    dof: int
    s2: float
    jac: np.ndarray
    cov: np.ndarray
    cond: float
    se: np.ndarray
    tq: float
    robust: ClusterCovariance | None = None
    robust_se: np.ndarray | None = None
    robust_tq: float = float("nan")
    residuals: ResidualDiagnostics | None = None

    @property
    def honest_cov(self) -> np.ndarray:
        """The covariance the reported intervals stand on: cluster-robust where there is
        one, else white-noise."""
        return self.cov if self.robust is None else self.robust.cov

    @property
    def honest_se(self) -> np.ndarray:
        return self.se if self.robust_se is None else self.robust_se


def estimate(prob: _Problem, sol: Any) -> Estimate:
    """Residual variance, covariance (from the Jacobian at the optimum, natural scale),
    standard errors and t quantile of the optimum ``sol.x``."""
    m = prob.model(sol.x)
    yhat = prob.predict(m, sol.x)
    r = prob.w * (yhat - prob.F)
    N = len(r)
    npar = prob.k + prob.ns
    dof = max(N - npar, 1)
    rss = float(r @ r)
    s2 = rss / dof
    J = prob.jac_params(m, sol.x)
    cov, cond, _ = covariance(J, s2)
    se = np.sqrt(np.maximum(np.diag(cov), 0.0))
    clusters = cluster_ids([c.specimen for c in prob.curves])
    rob = robust_covariance(J, r, prob.cid, clusters, prob.k)
    diag = residual_diagnostics(J, r, prob.bounds_idx, None if rob is None else rob.cov, prob.k)
    return Estimate(model=m, yhat=yhat, rss=rss, n=N, n_params=npar, dof=dof, s2=s2, jac=J,
                    cov=cov, cond=cond, se=se, tq=float(t_ppf(0.975, dof)), robust=rob,
                    robust_se=None if rob is None else
                    np.sqrt(np.maximum(np.diag(rob.cov), 0.0)),
                    robust_tq=float("nan") if rob is None else float(t_ppf(0.975, rob.dof)),
                    residuals=diag)


def parameter_estimates(prep: PreparedFit, est: Estimate, prof: Mapping[str, list[float | None]]
                ) -> tuple[dict[str, FitParameter], list[str]]:
    """Every model parameter with its value, standard error and 95 % intervals, and the
    warnings of those at a bound of their search."""
    vals = est.model.values()
    params: dict[str, FitParameter] = {}
    warn: list[str] = []
    for q in prep.prob.cls.parameter_table:
        if q.name in prep.prob.fixed:
            v = vals[q.name]
            params[q.name] = FitParameter(value=v, stderr=0.0, ci95=[v, v], unit=q.unit,
                                          fixed=True, scale=interval_scale(q),
                                          ci_method="fixed")
            continue
        i = prep.free.index(q.name)
        params[q.name], note = _free_parameter(q, vals[q.name], float(est.se[i]), est.tq,
                                               (float(prep.lo[i]), float(prep.hi[i])),
                                               prof.get(q.name))
        if est.robust is not None and est.robust_se is not None:
            params[q.name] = _robust(params[q.name], q, float(est.robust_se[i]),
                                     est.robust_tq, (float(prep.lo[i]), float(prep.hi[i])),
                                     est.robust.method)
        if note:
            warn.append(note)
    return params, warn


def _free_parameter(q: Parameter, value: float, stderr: float, tq: float,
                    search: tuple[float, float], profile: list[float | None] | None
                    ) -> tuple[FitParameter, str]:
    """One free parameter's estimate: ``value`` ± ``stderr`` (its unit), the asymptotic
    interval on its scale (t quantile ``tq``) open where it leaves the ``search`` bounds, the
    ``profile`` interval when computed, and a warning ('' if none) when at a bound."""
    scale = interval_scale(q)
    asym = domain_interval(value, stderr, tq, q.lower, q.upper, scale)
    # an end beyond the fit's own bounds (--bound) is not bounded by the data: open
    asym = [None if e is not None and not search[0] <= e <= search[1] else e for e in asym]
    ab = at_bound(value, search[0], search[1], q.default)
    note = ""
    if ab:
        bound = search[0] if ab == "lower" else search[1]
        note = (f"{q.name} is at its {ab} bound ({value:.6g}, bound {bound:g}); its interval "
                "is not meaningful: widen the bound or fix the parameter")
    if profile is not None:
        return FitParameter(value=value, stderr=stderr, ci95=list(profile), unit=q.unit,
                            at_bound=ab, scale=scale, ci_method="profile",
                            asymptotic_ci95=asym, profile_ci95=list(profile)), note
    return FitParameter(value=value, stderr=stderr, ci95=asym, unit=q.unit, at_bound=ab,
                        scale=scale, ci_method="asymptotic", asymptotic_ci95=asym), note


def _robust(p: FitParameter, q: Parameter, stderr: float, tq: float,
            search: tuple[float, float], method: str) -> FitParameter:
    """``p`` with the cluster-robust interval (standard error ``stderr``, t quantile ``tq``)
    as its ``ci95`` and ``stderr``; the white-noise ones kept as ``white_ci95`` and
    ``white_stderr`` (and ``asymptotic_ci95``, ``profile_ci95`` as before)."""
    rob = domain_interval(p.value, stderr, tq, q.lower, q.upper, p.scale)
    rob = [None if e is not None and not search[0] <= e <= search[1] else e for e in rob]
    return replace(p, ci95=rob, stderr=stderr, ci_method=method, robust_ci95=rob,
                   white_ci95=list(p.ci95), white_stderr=p.stderr,
                   white_ci_method=p.ci_method)


def correlation(est: Estimate, free: list[str]) -> dict[str, dict[str, float]]:
    """Correlation matrix of the free model parameters (slacks left out), by name, from the
    covariance the intervals stand on (:attr:`Estimate.honest_cov`)."""
    k = len(free)
    cov_p, se_p = est.honest_cov[:k, :k], est.honest_se[:k]
    with np.errstate(invalid="ignore", divide="ignore"):
        corr = cov_p / np.outer(se_p, se_p)
    # a near-singular covariance loses its positive definiteness in rounding (|r| 1.13 on a
    # study with one area typed 10x): such an entry is not determined (null), not a value
    corr = np.where(np.abs(corr) <= 1.0 + 1e-6, corr, np.nan)
    return {a: {b: float(corr[i, j]) for j, b in enumerate(free)} for i, a in enumerate(free)}


def identifiability_of(prep: PreparedFit, est: Estimate, params: Mapping[str, FitParameter],
                     max_strain: float
                     ) -> tuple[dict[str, Any], list[dict[str, Any]], list[str]]:
    """The identifiability statement (with the design and condition number), the determined
    combinations, and the warnings of the design and of undetermined parameters."""
    free, k = prep.free, len(prep.free)
    design = design_of(prep.curves, free, {n: params[n].at_bound for n in free})
    n_rates = design.n_rates  # rates within 10 % or from one crosshead speed are one
    vals = est.model.values()
    ident, combos = identifiability(est.jac[:, :k], np.array([vals[n] for n in free]), free,
                                    est.s2, est.model, est.honest_cov[:k, :k], max_strain,
                                    n_rates, design)
    ident["condition_number"] = est.cond
    ident["design"] = design.to_dict()
    warn = []
    if design.parameter_note():
        warn.append(design.parameter_note())
    if ident.get("determined", k) < k or (n_rates < 2 and "not determined by rate"
                                           in ident.get("statement", "")):
        warn.append(f"identifiability: {ident['statement']}")
    return ident, combos, warn


def curve_rows(prep: PreparedFit, est: Estimate, theta: np.ndarray, origin: str
                ) -> tuple[list[dict[str, Any]], list[str]]:
    """Goodness and origin (mm) per fitted curve, and a warning for each curve the model
    fits worse than its mean force (R² < 0)."""
    prob = prep.prob
    slacks = prob.slacks(theta)
    recorded = parse_origin(origin)[0] == "recorded"
    rows, warn = [], []
    for i, (c, a, b) in enumerate(zip(prep.curves, prob.bounds_idx[:-1], prob.bounds_idx[1:],
                                      strict=True)):
        g = goodness_of_fit(prob.F[a:b], est.yhat[a:b])
        row: dict[str, Any] = {"specimen": c.specimen, "group": c.group,
                               "strain_rate_per_s": c.strain_rate_per_s, **g,
                               "rate_definition": c.rate_definition,
                               "origin_mm": float(c.origin_mm + slacks[i]),
                               **({"protocol": c.protocol} if c.protocol != "ramp" else {}),
                               **({"ramp": c.ramp} if c.ramp is not None else {})}
        if prob.slack:
            row["origin_stderr_mm"] = float(est.se[prob.k + i])
        if est.residuals is not None:
            lag = float(est.residuals.lag1[i])
            row["residual_lag1"] = lag if math.isfinite(lag) else None
            row["effective_n"] = float(est.residuals.effective_n[i])
        if c.n_specimens > 1:
            row["n_specimens"] = c.n_specimens
        rows.append(row)
        if math.isfinite(g["r2"]) and g["r2"] < 0:
            hint = ("; see its QA figure: an elongation offset on its recorded axis (then fit "
                    "with --origin fit or preload:N), a specimen unlike the others (units, "
                    "geometry), or a shape the model cannot follow" if recorded
                    else "; see its QA figure")
            warn.append(f"curve {c.specimen} (rate {c.strain_rate_per_s:g} 1/s): R² "
                        f"{g['r2']:.3f} < 0, the model fits it worse than its mean force"
                        + hint)
    return rows, warn


def specimens_per_rate(curves: Sequence[FitCurve]) -> int:
    """The fewest specimens at any distinct rate of ``curves`` (:func:`.design.design_of`)."""
    rates = design_of(curves).rates
    return min((len({c.specimen for c in curves if r.contains(float(c.strain_rate_per_s))})
                for r in rates), default=0)


def interval_notes(est: Estimate, n_specimens: int, n_model: int, per_rate: int
                   ) -> list[str]:
    """Warnings in words when the white-noise interval is not the one to read: residuals
    correlated along the curves (median lag-1 autocorrelation ≥
    :data:`~.robust.CORRELATED_LAG1`) and specimens that scatter more than their noise
    explains (:data:`~.robust.SCATTER_VARIANCE_RATIO`), each naming the honest interval
    (``n_specimens`` specimens, ``n_model`` free model parameters); and that the cluster-
    robust ``ci95`` is not calibrated with ``per_rate`` specimens at the thinnest rate
    (:func:`~.robust.calibration_note`)."""
    d = est.residuals
    if d is None or not len(d.lag1):
        return []
    notes = []
    if est.robust is not None and calibration_note(per_rate):
        notes.append(calibration_note(per_rate))
    lag = d.lag1[np.isfinite(d.lag1)]
    honest = ("ci95 (cluster-robust by specimen) does not assume independent samples and is "
              "the interval to read" if est.robust is not None else
              f"with {n_specimens} specimen(s) there is no cluster-robust interval (it needs "
              f"at least {n_model + MIN_EXTRA_CLUSTERS}): read the bootstrap (--bootstrap "
              "200) or population (--population) intervals, and take ci95 as a lower bound "
              "on the uncertainty")
    white = "white_ci95" if est.robust is not None else "ci95"
    if lag.size and float(np.median(lag)) >= CORRELATED_LAG1:
        ess = float(np.median(d.effective_n))
        notes.append(f"residuals are correlated along the curves: median lag-1 "
                     f"autocorrelation {float(np.median(lag)):.2f}, about {ess:.3g} "
                     "effective independent samples per curve (median); the white-noise "
                     f"interval ({white}) treats every sample as independent and is too "
                     f"narrow; {honest}")
    if math.isfinite(d.scatter_ratio) and d.scatter_ratio >= SCATTER_VARIANCE_RATIO:
        notes.append(f"the specimens' own fits scatter more than their noise explains (the "
                     f"variance between specimens is up to {d.scatter_ratio:.3g}x what the "
                     "curves' noise implies): specimens differ, and the fit describes their "
                     "average curve; ci95 (cluster-robust by specimen) includes that "
                     "scatter and is the interval to read, not white_ci95; for the spread "
                     "between specimens fit with --population")
    return notes


def residual_summary(est: Estimate) -> dict[str, float]:
    """The study-level residual diagnostics for ``goodness``: ``residual_lag1_median`` (the
    median over curves of their lag-1 autocorrelation) and ``specimen_scatter_ratio``
    (:class:`~.robust.ResidualDiagnostics`; absent without a cluster-robust covariance)."""
    d = est.residuals
    if d is None or not np.isfinite(d.lag1).any():
        return {}
    out = {"residual_lag1_median": float(np.nanmedian(d.lag1))}
    if math.isfinite(d.scatter_ratio):
        out["specimen_scatter_ratio"] = d.scatter_ratio
    return out


def information_criteria(est: Estimate) -> tuple[float, float]:
    """AIC and BIC of the least-squares fit (−inf for a perfect fit, RSS = 0)."""
    N, npar, rss = est.n, est.n_params, est.rss
    aic = N * math.log(rss / N) + 2 * npar if rss > 0 else float("-inf")
    bic = N * math.log(rss / N) + npar * math.log(N) if rss > 0 else float("-inf")
    return aic, bic


def conditions(prep: PreparedFit, opts: FitOptions) -> FitConditions:
    """The conditions the fit was made under (FIT.json's ``settings``): cut-off, mode,
    origin, rates, weights, which samples, reference geometry (mm², mm)."""
    curves = prep.curves
    max_points = opts.max_points_per_curve
    rdefs = sorted({c.rate_definition for c in curves})
    samples = (f"each curve from its origin ({opts.origin}) to the failure point (else peak "
               f"force) or {opts.max_strain:g} strain, whichever comes first"
               + (f", thinned evenly to at most {max_points} samples" if max_points and
                  opts.mode == "specimen" else "")
               + ("; paper mode: average curves on a 200-point elongation grid"
                  if opts.mode == "paper" else ""))
    paper_length = None if prep.paper is None else prep.paper["length_mm"]
    weights = opts.weights
    return FitConditions(
        max_strain=opts.max_strain, mode=opts.mode, origin=Origin.parse(opts.origin),
        rate_definition=rdefs[0] if len(rdefs) == 1 else "mixed", rate_option=opts.rate,
        weights=weights if isinstance(weights, str) else dict(weights),
        fixed=tuple(sorted(opts.fixed)), optimizer="scipy least_squares (trf)",
        intervals=opts.intervals,
        strain_measure="log strain ln(1 + dL/L0); cut-off on dL/L0", samples=samples,
        reference_area_mm2=float(np.mean([c.area_mm2 for c in curves])),
        reference_length_mm=float(paper_length if paper_length is not None else
                                  np.mean([c.length_mm for c in curves])),
        rates_per_s=tuple(sorted({float(c.strain_rate_per_s) for c in curves})),
        strain_reached_by_rate=tuple((r, s) for r, s in strain_reached_by_rate(curves)),
        slack_bound_fraction=MAX_SLACK_FRACTION if opts.slack else None)


def strain_reached_by_rate(curves: Sequence[FitCurve]) -> list[list[float]]:
    """``[rate, strain]`` pairs: per fitted rate (1/s), the largest engineering strain
    ΔL/L0 its curves reached in the fit (what predictions may use without extrapolating,
    :mod:`ligfit.predict.prediction`)."""
    best: dict[float, float] = {}
    for c in curves:
        if len(c.elongation_mm):
            r = float(c.strain_rate_per_s)
            best[r] = max(best.get(r, 0.0), float(np.max(c.elongation_mm)) / c.length_mm)
    return [[r, s] for r, s in sorted(best.items())]
