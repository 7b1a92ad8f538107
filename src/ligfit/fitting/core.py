"""The global multi-rate fit: :func:`fit` with multi-start (ligfit/docs/model.md, "Fitting and
prediction").

One set of parameters is fitted to curves at several strain rates at once with
:func:`scipy.optimize.least_squares` (trust-region reflective, bounds, the model's analytic
Jacobian where it has one).  Parameters with a positive lower bound are optimised on a log
scale.  Residuals are weighted so that each curve counts equally by default (a 0.003 1/s
curve has ~100× more samples than a 0.3 1/s curve at 100 Hz).  Goodness (R², RMSE, NRMSE)
is computed on exactly the samples the fit used.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
from scipy.optimize import least_squares

from ..constants import DEFAULT_MAX_STRAIN, MIN_BOOTSTRAP
from ..distributions import t_ppf
from ..errors import FitError
from ..io.study import Study
from ..models.base import Model, Parameter, get_model
from ..properties import CurveAnalysis
from ..settings import FitSettings, Origin
from ..threads import single_blas_thread
from .bootstrap import Resampling
from .bootstrap import bootstrap as _bootstrap
from .conditions import SYNTHETIC, FitConditions
from .curves import FitCurve, parse_origin
from .design import design_of
from .identifiability import identifiability
from .population import fit_population
from .prepare import FitOptions, PreparedFit, fit_options, prepare_fit, starting_points
from .problem import _goodness, _Problem
from .result import FitParameter, FitResult
from .uncertainty import (
    MAX_SLACK_FRACTION,
    _projected_sub_fit,
    at_bound,
    covariance,
    domain_interval,
    interval_scale,
    profile_intervals,
)

INTERVAL_METHODS = ("asymptotic", "profile")


def check_settings(n_starts: Any = 1, bootstrap: Any = 0, intervals: str = "asymptotic") -> None:
    """Refuse bad fit numbers before any work (exit 2 from the CLI)."""
    if isinstance(n_starts, bool) or not isinstance(n_starts, int | np.integer) or n_starts < 1:
        raise FitError(f"starts must be a whole number >= 1; found {n_starts!r}; use --starts 3")
    if isinstance(bootstrap, bool) or not isinstance(bootstrap, int | np.integer) \
            or bootstrap < 0:
        raise FitError(f"bootstrap must be a whole number >= 0; found {bootstrap!r}; use "
                       "--bootstrap 200 (or 0 for none)")
    if 0 < bootstrap < MIN_BOOTSTRAP:
        raise FitError(f"bootstrap needs at least {MIN_BOOTSTRAP} resamples for a 95 % "
                       f"interval; found {bootstrap}; use --bootstrap 200 (or 0 for none)")
    if intervals not in INTERVAL_METHODS:
        raise FitError(f"intervals must be 'asymptotic' or 'profile'; found '{intervals}'")


def fit(data: Study | Sequence[FitCurve], model: str | type[Model] = "devita-slaughter", *,
        max_strain: float = DEFAULT_MAX_STRAIN, mode: str = "specimen", rate: str = "auto",
        origin: str = "recorded", fixed: Mapping[str, float] | None = None,
        initial: Mapping[str, float] | None = None,
        bounds: Mapping[str, tuple[float, float]] | None = None, weights: Any = "curve",
        n_starts: int = 1, bootstrap: int = 0, seed: int = 0, workers: int = 2,
        analyses: Sequence[CurveAnalysis | None] | None = None,
        paper_length_mm: float | None = None, max_points_per_curve: int | None = 500,
        max_nfev: int = 400, intervals: str = "asymptotic", population: bool = False,
        per_specimen: bool = False) -> FitResult:
    """Fit one parameter set of ``model`` to curves at several strain rates at once.

    Parameters
    ----------
    data : Study or list of FitCurve
        A study (its curves are prepared with :func:`~ligfit.fitting.prepare_curves`) or
        curves already prepared.
    model : str or Model class
        Registered name (``devita-slaughter``, ``qlv``, ``blankevoort``, ``exponential``).
    max_strain : float
        Engineering-strain cut-off ΔL/L0 from the origin (default
        :data:`~ligfit.constants.DEFAULT_MAX_STRAIN`, as the reference study).
    mode : {"specimen", "paper"}
        ``specimen``: every curve with its own area and length; ``paper``: the average
        curve per (group, rate) with the study's mean area and mean length (Marieswaran 2021,
        whose 30 mm was its mean); ``paper_length_mm`` fixes the length instead.
    rate : {"auto", "measured", "crosshead"}
        Strain-rate definition (see :func:`~ligfit.fitting.prepare_curves`).
    origin : {"recorded", "preload:N", "fit"}
        Elongation origin (see :mod:`ligfit.fitting.curves`); ``fit`` estimates a slack
        s_i ≥ 0 mm per curve with the parameters.
    fixed, initial, bounds : mapping, optional
        Fixed parameter values, starting values, (lower, upper) bounds.
    weights : "curve", "point" or mapping
        ``curve`` (default): each curve has equal total weight; ``point``: every sample
        equal; a mapping of specimen, group or rate label to a relative curve weight ≥ 0.
    n_starts : int
        Multi-start: extra starts drawn by Latin hypercube within ×/÷10 of the start.
    bootstrap : int
        0, or at least 20 specimen resamples (within each group and rate) for percentile
        intervals; paper mode rebuilds the average curves for each resample.
    analyses : sequence of CurveAnalysis, optional
        Only to end each curve at its failure point (never re-computed here).
    max_points_per_curve : int or None
        Thin each specimen curve to this many samples after computing its rate.
    max_nfev : int
        Evaluation budget per start; a fit that exhausts it says so (not converged).
    intervals : {"asymptotic", "profile"}
        Which 95 % interval ``ci95`` reports; asymptotic ones are kept beside profile ones.
    population : bool
        After the global fit, fit shared shape and per-specimen scale parameters and
        describe their spread (see :mod:`ligfit.fitting.population`).
    per_specimen : bool
        After the global fit, fit every specimen's curves on their own (e.g. the ramps of a
        multi-ramp record) and report the parameter table and its spread in ``specimens``
        and ``settings.per_specimen`` (see :func:`fit_per_specimen`).
    """
    check_settings(n_starts, bootstrap, intervals)
    opts = fit_options(model, max_strain=max_strain, mode=mode, rate=rate, origin=origin,
                       fixed=fixed, initial=initial, bounds=bounds, weights=weights,
                       n_starts=n_starts, bootstrap=bootstrap, seed=seed, workers=workers,
                       paper_length_mm=paper_length_mm,
                       max_points_per_curve=max_points_per_curve, max_nfev=max_nfev,
                       intervals=intervals, population=population, per_specimen=per_specimen)
    prep = prepare_fit(data, opts, analyses)
    starts = starting_points(prep, opts)
    # tall, narrow Jacobians: one BLAS thread is faster than several (and far faster on a
    # shared machine, where threaded SVDs of a 9000 x 22 matrix take 20x longer)
    with single_blas_thread():
        best = _solve(prep.prob, starts, prep.tlo, prep.thi, opts.max_nfev)
        result = _summarise(prep, best, opts)
    return _label_synthetic(_follow_ups(result, prep, best.x, opts), data)


def fit_study(data: Study | Sequence[FitCurve], settings: FitSettings, *,
              analyses: Sequence[CurveAnalysis | None] | None = None, workers: int = 2,
              max_points_per_curve: int | None = 500, max_nfev: int = 400) -> FitResult:
    """:func:`fit` with every option from one :class:`~ligfit.settings.FitSettings`.

    The result's ``settings.options`` records ``settings``, so FIT.json
    says which model, cut-off, mode, origin, intervals, starts, ... the run used.

    Parameters
    ----------
    data : Study or list of FitCurve
        As :func:`fit`.
    settings : FitSettings
        The effective settings (built-in default < manifest < command line,
        :func:`ligfit.settings.layered`); ``intervals = "auto"`` is resolved for the model.
    analyses, workers, max_points_per_curve, max_nfev
        As :func:`fit` (how, not what, is computed).
    """
    cls = get_model(settings.model)
    res = fit(data, cls, max_strain=settings.max_strain, mode=settings.mode, rate=settings.rate,
              origin=str(settings.origin), fixed=settings.fixed, initial=settings.initial,
              bounds=settings.bounds, weights=settings.weights, n_starts=settings.starts,
              bootstrap=settings.bootstrap, seed=settings.seed, workers=workers,
              analyses=analyses, paper_length_mm=settings.length_mm,
              max_points_per_curve=max_points_per_curve, max_nfev=max_nfev,
              intervals=settings.intervals_for(len(cls.parameter_table)),
              population=settings.population, per_specimen=settings.per_specimen)
    return replace(res, settings=res.settings.replace(options=settings))


def _projected_start(prob: _Problem, theta: np.ndarray, tlo: np.ndarray, thi: np.ndarray,
                     max_nfev: int) -> tuple[np.ndarray, int]:
    """A fit's start moved to the optimum over the model's non-linear parameters, its linear
    ones (:attr:`Model.linear_parameters`) solved for by linear least squares at each step
    (variable projection, :func:`~ligfit.fitting.uncertainty._projected_sub_fit`), and the
    model evaluations that took (finite differences included; spent even where the
    projection does not apply).  The full fit from there only polishes: on the demo the
    De Vita–Slaughter fit makes 96 model evaluations for its three starts instead of 222 (α
    and β searched, K and η solved), to the same optimum (parameters within 1e-6, RMSE
    within 1e-9), and a one-rate curve no longer crawls for 200 evaluations along η.  The start
    unchanged where projection does not apply (no free linear parameter, slack, memory,
    unloading) or its linear solution leaves the bounds."""
    projected, used = _projected_sub_fit(prob, theta, tlo, thi, max_nfev)
    return (theta if projected is None else projected[1]), used


def _label_synthetic(result: FitResult, data: Any) -> FitResult:
    """A fit of a study marked SYNTHETIC says so in ``settings.data`` (and in FIT.json)."""
    if isinstance(data, Study) and data.synthetic:
        return replace(result, settings=result.settings.replace(data=SYNTHETIC))
    return result


@dataclass(frozen=True)
class _Estimate:
    """The optimum's numbers that parameters, goodness and intervals are built from.

    ``yhat`` predicted force (N); ``rss`` weighted residual sum of squares (N²); ``n``
    samples; ``n_params`` free model parameters plus slacks; ``s2`` residual variance
    rss/dof; ``jac`` ∂(weighted residual)/∂(parameter, natural scale); ``cov``, ``cond``,
    ``se`` its covariance, condition number and standard errors; ``tq`` the Student t
    quantile (0.975, dof).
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


def _solve(prob: _Problem, starts: Sequence[np.ndarray], tlo: np.ndarray, thi: np.ndarray,
           max_nfev: int) -> Any:
    """The best (lowest cost) ``least_squares`` solution over ``starts``, each first moved
    by :func:`_projected_start`; ``max_nfev`` model evaluations per start cover both stages
    (a start that exceeds them is marked not converged)."""
    best = None
    for th in starts:
        th, used = _projected_start(prob, th, tlo, thi, max_nfev)
        sol = least_squares(prob.residuals, th, jac=prob.jacobian, bounds=(tlo, thi),
                            method="trf", x_scale="jac", xtol=1e-10, ftol=1e-10,
                            gtol=1e-10, max_nfev=max(max_nfev - used, 1))
        sol.nfev = int(sol.nfev) + used  # the model evaluations of both stages
        if sol.nfev > max_nfev:  # the budget is for both stages
            sol.success, sol.status = False, 0
            sol.message = (f"the maximum number of function evaluations ({max_nfev}) is "
                           "exceeded")
        if best is None or sol.cost < best.cost:
            best = sol
    assert best is not None
    return best


def _follow_ups(result: FitResult, prep: PreparedFit, theta: np.ndarray, opts: FitOptions
                ) -> FitResult:
    """The global fit ``result`` (optimum θ ``theta``) with what was asked after it:
    bootstrap intervals, then a population fit (which replaces it) or per-specimen fits."""
    if opts.bootstrap:
        refit = Resampling(cls=opts.cls, free=prep.free, fixed=opts.fixed, theta=theta,
                           tlo=prep.tlo, thi=prep.thi, weights=opts.weights, slack=opts.slack)
        result = _bootstrap(result, refit, prep.curves, prep.specimen_curves, opts.bootstrap,
                            opts.seed, opts.workers, prep.paper)
    if opts.population:
        if opts.mode == "paper":
            raise FitError("a population fit needs the specimens' own curves; use "
                           "mode='specimen'")
        parts = fit_population(result, prep.curves, fixed=opts.fixed)
        parts["parameters"] = {k: FitParameter(**v) for k, v in parts["parameters"].items()}
        return FitResult(**parts)
    if opts.per_specimen:
        if opts.mode == "paper":
            raise FitError("a per-specimen fit needs the specimens' own curves; paper mode "
                           "fits the rate-average curves (their spread is between rates, not "
                           "specimens): use mode='specimen' (drop --mode paper)")
        result = fit_per_specimen(result, prep.curves, fixed=opts.fixed, bounds=opts.bounds,
                                  max_strain=opts.max_strain, n_starts=opts.n_starts,
                                  seed=opts.seed, max_nfev=opts.max_nfev)
    return result


def _summarise(prep: PreparedFit, sol: Any, opts: FitOptions) -> FitResult:
    """The :class:`FitResult` of the optimum ``sol``: parameters with intervals, correlation,
    identifiability, goodness per curve and overall, information criteria, the fit's
    conditions and its warnings in words."""
    est = _estimate(prep.prob, sol)
    params, warn = _parameters(prep, est, _profile(prep, sol, est, opts))
    ident, combos, notes = _identifiability(prep, est, params, opts.max_strain)
    warn.extend(notes)
    if not sol.success:
        warn.append(f"the optimiser did not converge: {sol.message}")
    warn.extend(c.note for c in prep.curves if c.note)
    curve_rows, notes = _curve_rows(prep, est, sol.x, opts.origin)
    warn.extend(notes)
    aic, bic = _information_criteria(est)
    return FitResult(model=est.model, parameters=params,
                     correlation=_correlation(est, prep.free),
                     goodness=_goodness(prep.prob.F, est.yhat), curves=curve_rows,
                     settings=_conditions(prep, opts), success=bool(sol.success),
                     message=str(sol.message), nfev=int(sol.nfev), aic=aic, bic=bic,
                     condition_number=est.cond, warnings=warn, combinations=combos,
                     identifiability=ident, data=list(prep.curves))


def _estimate(prob: _Problem, sol: Any) -> _Estimate:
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
    return _Estimate(model=m, yhat=yhat, rss=rss, n=N, n_params=npar, dof=dof, s2=s2, jac=J,
                     cov=cov, cond=cond, se=se, tq=float(t_ppf(0.975, dof)))


def _profile(prep: PreparedFit, sol: Any, est: _Estimate, opts: FitOptions
             ) -> dict[str, list[float | None]]:
    """Profile-likelihood intervals of the free parameters (their units) when
    ``intervals='profile'``, else {}."""
    k = len(prep.free)
    if opts.intervals != "profile" or not k:
        return {}
    vals = est.model.values()
    se_theta = est.se[:k] / np.where(prep.prob.log, np.array([vals[n] for n in prep.free]), 1.0)
    return profile_intervals(opts.cls, prep.curves, prep.free, opts.fixed, prep.w,
                             prep.prob.slack, sol.x, prep.tlo, prep.thi, est.rss, est.s2,
                             est.dof, se_theta)


def _parameters(prep: PreparedFit, est: _Estimate, prof: Mapping[str, list[float | None]]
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


def _correlation(est: _Estimate, free: list[str]) -> dict[str, dict[str, float]]:
    """Correlation matrix of the free model parameters (slacks left out), by name."""
    k = len(free)
    cov_p, se_p = est.cov[:k, :k], est.se[:k]
    with np.errstate(invalid="ignore", divide="ignore"):
        corr = cov_p / np.outer(se_p, se_p)
    return {a: {b: float(corr[i, j]) for j, b in enumerate(free)} for i, a in enumerate(free)}


def _identifiability(prep: PreparedFit, est: _Estimate, params: Mapping[str, FitParameter],
                     max_strain: float
                     ) -> tuple[dict[str, Any], list[dict[str, Any]], list[str]]:
    """The identifiability statement (with the design and condition number), the determined
    combinations, and the warnings of the design and of undetermined parameters."""
    free, k = prep.free, len(prep.free)
    design = design_of(prep.curves, free, {n: params[n].at_bound for n in free})
    n_rates = design.n_rates  # rates within 10 % or from one crosshead speed are one
    vals = est.model.values()
    ident, combos = identifiability(est.jac[:, :k], np.array([vals[n] for n in free]), free,
                                    est.s2, est.model, est.cov[:k, :k], max_strain, n_rates,
                                    design)
    ident["condition_number"] = est.cond
    ident["design"] = design.to_dict()
    warn = []
    if design.parameter_note():
        warn.append(design.parameter_note())
    if ident.get("determined", k) < k or (n_rates < 2 and "not determined by rate"
                                           in ident.get("statement", "")):
        warn.append(f"identifiability: {ident['statement']}")
    return ident, combos, warn


def _curve_rows(prep: PreparedFit, est: _Estimate, theta: np.ndarray, origin: str
                ) -> tuple[list[dict[str, Any]], list[str]]:
    """Goodness and origin (mm) per fitted curve, and a warning for each curve the model
    fits worse than its mean force (R² < 0)."""
    prob = prep.prob
    slacks = prob.slacks(theta)
    recorded = parse_origin(origin)[0] == "recorded"
    rows, warn = [], []
    for i, (c, a, b) in enumerate(zip(prep.curves, prob.bounds_idx[:-1], prob.bounds_idx[1:],
                                      strict=True)):
        g = _goodness(prob.F[a:b], est.yhat[a:b])
        row: dict[str, Any] = {"specimen": c.specimen, "group": c.group,
                               "strain_rate_per_s": c.strain_rate_per_s, **g,
                               "rate_definition": c.rate_definition,
                               "origin_mm": float(c.origin_mm + slacks[i]),
                               **({"protocol": c.protocol} if c.protocol != "ramp" else {}),
                               **({"ramp": c.ramp} if c.ramp is not None else {})}
        if prob.slack:
            row["origin_stderr_mm"] = float(est.se[prob.k + i])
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


def _information_criteria(est: _Estimate) -> tuple[float, float]:
    """AIC and BIC of the least-squares fit (−inf for a perfect fit, RSS = 0)."""
    N, npar, rss = est.n, est.n_params, est.rss
    aic = N * math.log(rss / N) + 2 * npar if rss > 0 else float("-inf")
    bic = N * math.log(rss / N) + npar * math.log(N) if rss > 0 else float("-inf")
    return aic, bic


def _conditions(prep: PreparedFit, opts: FitOptions) -> FitConditions:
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
    :mod:`ligfit.prediction`)."""
    best: dict[float, float] = {}
    for c in curves:
        if len(c.elongation_mm):
            r = float(c.strain_rate_per_s)
            best[r] = max(best.get(r, 0.0), float(np.max(c.elongation_mm)) / c.length_mm)
    return [[r, s] for r, s in sorted(best.items())]


def fit_per_specimen(result: FitResult, curves: Sequence[FitCurve], **kwargs: Any
                     ) -> FitResult:
    """Fit each specimen's curves on their own (one parameter set per specimen).

    Returns a copy of ``result`` with ``specimens`` (parameters with intervals, goodness) and
    ``settings.per_specimen`` (mean, SD, coefficient of variation, median, min and
    max of each parameter across specimens).  Each fit starts from the global values.
    Useful when every specimen was tested at several rates (a multi-ramp record), which is
    what removes between-specimen variation from the rate effect.
    """
    kw = dict(kwargs)
    fixed = dict(kw.pop("fixed", None) or {})
    rows = _specimen_fits(result, curves, fixed, kw)
    names = [n for n in result.model.parameter_names() if n not in fixed]
    spread = {}
    notes = list(result.warnings)
    one_rate = all(len(row["strain_rates_per_s"]) < 2 for row in rows)
    rate_params = [n for n in getattr(result.model, "rate_parameters", ()) if n in names]
    for n in names:
        spread[n] = _specimen_spread(rows, n, n in rate_params)
        note = _spread_note(n, spread[n]["undetermined_specimens"], rate_params,
                            one_rate and n in rate_params)
        if note:
            notes.append(note)
    return replace(result, specimens=rows, warnings=notes,
                   settings=result.settings.replace(
                       per_specimen={"n_specimens": len(rows), "spread": spread}))


def _specimen_fits(result: FitResult, curves: Sequence[FitCurve], fixed: dict[str, float],
                   kw: Mapping[str, Any]) -> list[dict[str, Any]]:
    """One row per specimen: its own :func:`fit` (``fixed`` held, started from ``result``'s
    values, options ``kw``), rates (1/s), parameters and goodness."""
    start = result.model.values()
    rows: list[dict[str, Any]] = []
    for sid in dict.fromkeys(c.specimen for c in curves):
        mine = [c for c in curves if c.specimen == sid]
        r = fit(mine, type(result.model), initial={k: v for k, v in start.items()
                                                   if k not in fixed}, fixed=fixed, **kw)
        rows.append({"specimen": sid, "group": mine[0].group,
                     "strain_rates_per_s": sorted({float(c.strain_rate_per_s) for c in mine}),
                     "n_curves": len(mine), "success": r.success,
                     "parameters": {k: p.to_dict() for k, p in r.parameters.items()},
                     "warnings": r.warnings, **r.goodness})
    return rows


def _specimen_spread(rows: Sequence[Mapping[str, Any]], n: str, rate_parameter: bool
                     ) -> dict[str, Any]:
    """Mean, SD, CV, median, min and max (parameter ``n``'s unit) of ``n`` across the
    specimens' fits ``rows``, and the specimens whose own data do not fix it."""
    v = np.asarray([float(row["parameters"][n]["value"]) for row in rows], dtype=np.float64)
    sd = float(np.std(v, ddof=1)) if len(v) > 1 else float("nan")
    # estimates the specimen's own data do not fix: at a limit of the parameter, or a
    # rate parameter of a specimen tested at one rate
    loose = [row["specimen"] for row in rows if row["parameters"][n].get("at_bound")
             or (rate_parameter and len(row["strain_rates_per_s"]) < 2)]
    return {"mean": float(v.mean()), "sd": sd,
            "cv": sd / float(v.mean()) if v.mean() else float("nan"),
            "median": float(np.median(v)), "min": float(v.min()), "max": float(v.max()),
            "undetermined_specimens": loose}


def _spread_note(n: str, loose: Sequence[str], rate_params: Sequence[str], one_rate: bool
                 ) -> str:
    """Why the spread of ``n`` is not a between-specimen spread ('' when it is): the
    specimens ``loose`` whose estimates are at a limit or undetermined, and (``one_rate``)
    that one rate per specimen cannot separate ``rate_params``."""
    if not loose:
        return ""
    listed = ", ".join(loose[:8]) + (f" and {len(loose) - 8} more" if len(loose) > 8 else "")
    return (f"per-specimen spread of {n}: the estimates of {listed} are at a limit "
            "or not determined by their own data, so its mean, SD and CV are not "
            "a between-specimen spread"
            + ("; every specimen was tested at one rate, which cannot separate "
               f"{', '.join(rate_params)} from the elastic parameters: test each "
               "specimen at several rates (protocol = ramps)" if one_rate else ""))
