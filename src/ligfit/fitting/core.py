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
from dataclasses import replace
from typing import Any

import numpy as np
from scipy.optimize import least_squares

from ..constants import DEFAULT_MAX_STRAIN
from ..distributions import latin_hypercube, t_ppf
from ..errors import FitError
from ..io.study import Study
from ..models.base import Model, get_model
from ..properties import CurveAnalysis
from ..settings import FitSettings, Origin
from ..threads import single_blas_thread
from .conditions import SYNTHETIC, FitConditions
from .curves import (
    FitCurve,
    average_fit_curves,
    parse_origin,
    prepare_curves,
    specimen_curves_for_averaging,
    study_geometry,
)
from .design import design_of
from .population import fit_population
from .problem import _goodness, _Problem, _weights, weight_key_check
from .result import FitParameter, FitResult
from .starts import start_values
from .uncertainty import (
    MAX_SLACK_FRACTION,
    MIN_BOOTSTRAP,
    _projected_sub_fit,
    at_bound,
    covariance,
    domain_interval,
    identifiability,
    interval_scale,
    profile_intervals,
    resampling_cells,
)
from .uncertainty import bootstrap as _bootstrap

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
    cls = get_model(model) if isinstance(model, str) else model
    if not 0 < max_strain <= 5:
        raise FitError(f"max_strain must be in (0, 5]; found {max_strain}")
    okind, _ = parse_origin(origin)
    slack = okind == "fit"
    specimen_curves: list[FitCurve] | None = None
    paper: dict[str, Any] | None = None
    if isinstance(data, Study):
        if mode == "paper":
            area, L = study_geometry(data)
            L = float(paper_length_mm) if paper_length_mm is not None else L
            if not (math.isfinite(L) and L > 0):
                raise FitError(f"the paper-mode length must be positive; found {L}")
            specimen_curves = specimen_curves_for_averaging(data, analyses, max_strain, L, origin)
            paper = {"max_strain": max_strain, "length_mm": L, "area_mm2": area, "n": 200}
            curves = average_fit_curves(specimen_curves, max_strain, L, area, 200)
        elif mode == "specimen":
            curves = prepare_curves(data, analyses, max_strain, rate, max_points_per_curve,
                                    origin=origin, history=cls.has_memory)
        else:
            raise FitError(f"mode must be 'specimen' or 'paper'; found '{mode}'")
    else:
        curves = list(data)
    if not curves:
        raise FitError("no curves to fit")
    if bootstrap:  # a design with a one-specimen cell is refused before any work
        resampling_cells(specimen_curves if specimen_curves is not None else curves,
                         paper is not None)
    fixed = dict(fixed or {})
    names = cls.parameter_names()
    for k in list(fixed) + list(initial or {}) + list(bounds or {}):
        if k not in names:
            raise FitError(f"'{k}' is not a parameter of {cls.name}; its parameters are "
                           f"{', '.join(names)}")
    free = [n for n in names if n not in fixed]
    if not free and not slack:
        raise FitError(f"every parameter of {cls.name} is fixed, so there is nothing to fit; "
                       "free at least one (remove a --fix) or use 'ligfit predict'")
    if isinstance(weights, Mapping):
        weight_key_check(curves, weights)
    table = {p.name: p for p in cls.parameter_table}
    for k, v in fixed.items():
        if not (math.isfinite(float(v)) and table[k].lower <= float(v) <= table[k].upper):
            raise FitError(f"fixed {k} = {v} is outside its domain [{table[k].lower:g}, "
                           f"{table[k].upper:g}]; give a value in range")
    start = {p.name: p.default for p in cls.parameter_table}
    default_start = dict(start, **fixed)
    # relaxation records: QLV starts from their Prony fits and the ramps' elastic law
    auto = start_values(cls.name, curves, fixed, initial)
    start.update(auto)
    start.update(initial or {})
    start.update(fixed)
    w = _weights(curves, weights)
    prob = _Problem(cls, curves, free, fixed, w, slack)
    lo = np.array([(bounds or {}).get(n, (table[n].lower, table[n].upper))[0] for n in free])
    hi = np.array([(bounds or {}).get(n, (table[n].lower, table[n].upper))[1] for n in free])
    for n, a, b in zip(free, lo, hi, strict=True):
        if not table[n].lower <= a < b <= table[n].upper:
            raise FitError(f"bounds of {n} must satisfy {table[n].lower:g} <= low < high <= "
                           f"{table[n].upper:g}; found ({a:g}, {b:g}); narrow them")
    tlo = np.where(prob.log, np.log(np.maximum(lo, 1e-300)), lo)
    thi = np.where(prob.log, np.log(hi), hi)
    if slack:
        smax = np.array([MAX_SLACK_FRACTION * float(np.ptp(c.elongation_mm)) for c in curves])
        tlo = np.concatenate([tlo, np.zeros(len(curves))])
        thi = np.concatenate([thi, np.maximum(smax, 1e-6)])
    theta0 = np.clip(prob.to_theta(start), tlo + 1e-9, thi - 1e-9)
    starts = [theta0]
    if auto:  # the model's defaults too: the best optimum of both is kept
        starts.append(np.clip(prob.to_theta(default_start), tlo + 1e-9, thi - 1e-9))
    if n_starts > 1 and free:
        qmc = latin_hypercube(n_starts - 1, len(free), seed)
        nk = len(free)
        span = np.where(prob.log, math.log(10.0), np.maximum(np.abs(theta0[:nk]), 1.0))
        for row in qmc:
            th = theta0.copy()
            th[:nk] = np.clip(theta0[:nk] + (2 * row - 1) * span, tlo[:nk] + 1e-9, thi[:nk] - 1e-9)
            starts.append(th)
    best = None
    # tall, narrow Jacobians: one BLAS thread is faster than several (and far faster on a
    # shared machine, where threaded SVDs of a 9000 x 22 matrix take 20x longer)
    with single_blas_thread():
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
        result = _summarise(prob, best, cls, curves, free, fixed, lo, hi, max_strain, mode,
                            rate, weights, origin, intervals, tlo, thi, w,
                            None if paper is None else paper["length_mm"],
                            max_points_per_curve)
    if bootstrap:
        def weights_fn(cs: Sequence[FitCurve]) -> np.ndarray:
            return _weights(cs, weights)

        result = _bootstrap(result, cls, curves, specimen_curves, free, fixed, best.x, tlo,
                            thi, weights_fn, slack, bootstrap, seed, workers, paper)
    if population:
        if mode == "paper":
            raise FitError("a population fit needs the specimens' own curves; use "
                           "mode='specimen'")
        parts = fit_population(result, curves, fixed=fixed)
        parts["parameters"] = {k: FitParameter(**v) for k, v in parts["parameters"].items()}
        return _label_synthetic(FitResult(**parts), data)
    if per_specimen:
        if mode == "paper":
            raise FitError("a per-specimen fit needs the specimens' own curves; paper mode "
                           "fits the rate-average curves (their spread is between rates, not "
                           "specimens): use mode='specimen' (drop --mode paper)")
        result = fit_per_specimen(result, curves, fixed=fixed, bounds=bounds,
                                  max_strain=max_strain, n_starts=n_starts, seed=seed,
                                  max_nfev=max_nfev)
    return _label_synthetic(result, data)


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


def _summarise(prob: _Problem, sol: Any, cls: type[Model], curves: Sequence[FitCurve],
               free: list[str], fixed: dict[str, float], lo: np.ndarray, hi: np.ndarray,
               max_strain: float, mode: str, rate: str, weights: Any, origin: str,
               intervals: str, tlo: np.ndarray, thi: np.ndarray, w: np.ndarray,
               paper_length: float | None, max_points: int | None) -> FitResult:
    m = prob.model(sol.x)
    yhat = prob.predict(m, sol.x)
    r = prob.w * (yhat - prob.F)
    N, k = len(r), len(free)
    npar = k + prob.ns
    dof = max(N - npar, 1)
    rss = float(r @ r)
    s2 = rss / dof
    J = prob.jac_params(m, sol.x)
    cov, cond, _ = covariance(J, s2)
    se = np.sqrt(np.maximum(np.diag(cov), 0.0))
    tq = float(t_ppf(0.975, dof))
    vals = m.values()
    table = {p.name: p for p in cls.parameter_table}
    prof: dict[str, list[float | None]] = {}
    if intervals == "profile" and k:
        se_theta = se[:k] / np.where(prob.log, np.array([vals[n] for n in free]), 1.0)
        prof = profile_intervals(cls, curves, free, fixed, w, prob.slack, sol.x, tlo, thi,
                                 rss, s2, dof, se_theta)
    params: dict[str, FitParameter] = {}
    warn: list[str] = []
    for name in cls.parameter_names():
        q = table[name]
        scale = interval_scale(q)
        if name in fixed:
            params[name] = FitParameter(value=vals[name], stderr=0.0,
                                        ci95=[vals[name], vals[name]], unit=q.unit, fixed=True,
                                        scale=scale, ci_method="fixed")
            continue
        i = free.index(name)
        v = vals[name]
        asym = domain_interval(v, float(se[i]), tq, q.lower, q.upper, scale)
        # an end beyond the fit's own bounds (--bound) is not bounded by the data: open
        asym = [None if e is not None and not float(lo[i]) <= e <= float(hi[i]) else e
                for e in asym]
        ab = at_bound(v, float(lo[i]), float(hi[i]), q.default)
        if ab:
            bound = lo[i] if ab == "lower" else hi[i]
            warn.append(f"{name} is at its {ab} bound ({v:.6g}, bound {bound:g}); its interval "
                        "is not meaningful: widen the bound or fix the parameter")
        if name in prof:
            pr = prof[name]
            params[name] = FitParameter(value=v, stderr=float(se[i]), ci95=list(pr),
                                        unit=q.unit, at_bound=ab, scale=scale,
                                        ci_method="profile", asymptotic_ci95=asym,
                                        profile_ci95=list(pr))
        else:
            params[name] = FitParameter(value=v, stderr=float(se[i]), ci95=asym, unit=q.unit,
                                        at_bound=ab, scale=scale, ci_method="asymptotic",
                                        asymptotic_ci95=asym)
    cov_p = cov[:k, :k]
    se_p = se[:k]
    with np.errstate(invalid="ignore", divide="ignore"):
        corr = cov_p / np.outer(se_p, se_p)
    correlation = {a: {b: float(corr[i, j]) for j, b in enumerate(free)}
                   for i, a in enumerate(free)}
    design = design_of(curves, free, {n: params[n].at_bound for n in free})
    n_rates = design.n_rates  # rates within 10 % or from one crosshead speed are one
    vals_free = np.array([vals[n] for n in free])
    ident, combos = identifiability(J[:, :k], vals_free, free, s2, m, cov_p, max_strain,
                                    n_rates, design)
    ident["condition_number"] = cond
    ident["design"] = design.to_dict()
    if design.parameter_note():
        warn.append(design.parameter_note())
    if ident.get("determined", k) < k or (n_rates < 2 and "not determined by rate"
                                           in ident.get("statement", "")):
        warn.append(f"identifiability: {ident['statement']}")
    if not sol.success:
        warn.append(f"the optimiser did not converge: {sol.message}")
    warn.extend(c.note for c in curves if c.note)
    slacks = prob.slacks(sol.x)
    okind, _ = parse_origin(origin)
    curve_rows = []
    for i, (c, a, b) in enumerate(zip(curves, prob.bounds_idx[:-1], prob.bounds_idx[1:],
                                      strict=True)):
        g = _goodness(prob.F[a:b], yhat[a:b])
        row: dict[str, Any] = {"specimen": c.specimen, "group": c.group,
                               "strain_rate_per_s": c.strain_rate_per_s, **g,
                               "rate_definition": c.rate_definition,
                               "origin_mm": float(c.origin_mm + slacks[i]),
                               **({"protocol": c.protocol} if c.protocol != "ramp" else {}),
                               **({"ramp": c.ramp} if c.ramp is not None else {})}
        if prob.slack:
            row["origin_stderr_mm"] = float(se[k + i])
        if c.n_specimens > 1:
            row["n_specimens"] = c.n_specimens
        curve_rows.append(row)
        if math.isfinite(g["r2"]) and g["r2"] < 0:
            hint = ("; see its QA figure: an elongation offset on its recorded axis (then fit "
                    "with --origin fit or preload:N), a specimen unlike the others (units, "
                    "geometry), or a shape the model cannot follow" if okind == "recorded"
                    else "; see its QA figure")
            warn.append(f"curve {c.specimen} (rate {c.strain_rate_per_s:g} 1/s): R² "
                        f"{g['r2']:.3f} < 0, the model fits it worse than its mean force"
                        + hint)
    good = _goodness(prob.F, yhat)
    aic = N * math.log(rss / N) + 2 * npar if rss > 0 else float("-inf")
    bic = N * math.log(rss / N) + npar * math.log(N) if rss > 0 else float("-inf")
    rdefs = sorted({c.rate_definition for c in curves})
    samples = (f"each curve from its origin ({origin}) to the failure point (else peak force) "
               f"or {max_strain:g} strain, whichever comes first"
               + (f", thinned evenly to at most {max_points} samples" if max_points and
                  mode == "specimen" else "")
               + ("; paper mode: average curves on a 200-point elongation grid"
                  if mode == "paper" else ""))
    settings = FitConditions(
        max_strain=max_strain, mode=mode, origin=Origin.parse(origin),
        rate_definition=rdefs[0] if len(rdefs) == 1 else "mixed", rate_option=rate,
        weights=weights if isinstance(weights, str) else dict(weights), fixed=tuple(sorted(fixed)),
        optimizer="scipy least_squares (trf)", intervals=intervals,
        strain_measure="log strain ln(1 + dL/L0); cut-off on dL/L0", samples=samples,
        reference_area_mm2=float(np.mean([c.area_mm2 for c in curves])),
        reference_length_mm=float(paper_length if paper_length is not None else
                                  np.mean([c.length_mm for c in curves])),
        rates_per_s=tuple(sorted({float(c.strain_rate_per_s) for c in curves})),
        strain_reached_by_rate=tuple((r, s) for r, s in strain_reached_by_rate(curves)),
        slack_bound_fraction=MAX_SLACK_FRACTION if okind == "fit" else None)
    return FitResult(model=m, parameters=params, correlation=correlation, goodness=good,
                     curves=curve_rows, settings=settings, success=bool(sol.success),
                     message=str(sol.message), nfev=int(sol.nfev), aic=aic, bic=bic,
                     condition_number=cond, warnings=warn, combinations=combos,
                     identifiability=ident, data=list(curves))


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
    ids = list(dict.fromkeys(c.specimen for c in curves))
    rows: list[dict[str, Any]] = []
    start = result.model.values()
    kw = dict(kwargs)
    fixed = dict(kw.pop("fixed", None) or {})
    for sid in ids:
        mine = [c for c in curves if c.specimen == sid]
        r = fit(mine, type(result.model), initial={k: v for k, v in start.items()
                                                   if k not in fixed}, fixed=fixed, **kw)
        rows.append({"specimen": sid, "group": mine[0].group,
                     "strain_rates_per_s": sorted({float(c.strain_rate_per_s) for c in mine}),
                     "n_curves": len(mine), "success": r.success,
                     "parameters": {k: p.to_dict() for k, p in r.parameters.items()},
                     "warnings": r.warnings, **r.goodness})
    names = [n for n in result.model.parameter_names() if n not in fixed]
    spread = {}
    notes = list(result.warnings)
    one_rate = all(len(row["strain_rates_per_s"]) < 2 for row in rows)
    rate_params = [n for n in getattr(result.model, "rate_parameters", ()) if n in names]
    for n in names:
        v = np.asarray([float(row["parameters"][n]["value"]) for row in rows], dtype=np.float64)
        sd = float(np.std(v, ddof=1)) if len(v) > 1 else float("nan")
        # estimates the specimen's own data do not fix: at a limit of the parameter, or a
        # rate parameter of a specimen tested at one rate
        loose = [row["specimen"] for row in rows if row["parameters"][n].get("at_bound")
                 or (n in rate_params and len(row["strain_rates_per_s"]) < 2)]
        spread[n] = {"mean": float(v.mean()), "sd": sd,
                     "cv": sd / float(v.mean()) if v.mean() else float("nan"),
                     "median": float(np.median(v)), "min": float(v.min()), "max": float(v.max()),
                     "undetermined_specimens": loose}
        if loose:
            listed = ", ".join(loose[:8]) + (f" and {len(loose) - 8} more" if len(loose) > 8
                                             else "")
            notes.append(f"per-specimen spread of {n}: the estimates of {listed} are at a limit "
                         "or not determined by their own data, so its mean, SD and CV are not "
                         "a between-specimen spread"
                         + ("; every specimen was tested at one rate, which cannot separate "
                            f"{', '.join(rate_params)} from the elastic parameters: test each "
                            "specimen at several rates (protocol = ramps)" if one_rate and
                            n in rate_params else ""))
    return replace(result, specimens=rows, warnings=notes,
                   settings=result.settings.replace(
                       per_specimen={"n_specimens": len(rows), "spread": spread}))
