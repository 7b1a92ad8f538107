"""The global multi-rate fit: :func:`fit` with multi-start (ligfit/docs/model.md, "Fitting and
prediction").

One set of parameters is fitted to curves at several strain rates at once with
:func:`scipy.optimize.least_squares` (trust-region reflective, bounds, the model's analytic
Jacobian where it has one).  Parameters with a positive lower bound are optimised on a log
scale.  Residuals are weighted so that each curve counts equally by default (a 0.003 1/s
curve has ~100× more samples than a 0.3 1/s curve at 100 Hz).  Goodness (R², RMSE, NRMSE)
is computed on exactly the samples the fit used.

A fit runs in steps, one function each: :func:`~.prepare.fit_options` and
:func:`~.prepare.prepare_fit` check the options and build the problem
(:class:`~.prepare.PreparedFit`), :func:`~.prepare.starting_points` the multi-start,
:func:`_solve` the least squares, :func:`_summarise` the result (with :mod:`.summary`), and
:func:`_follow_ups` the bootstrap, population or per-specimen fits asked for after it.
"""

from __future__ import annotations

import inspect
from collections.abc import Mapping, Sequence
from dataclasses import replace
from typing import TYPE_CHECKING, Any

import numpy as np
from scipy.optimize import least_squares

from ..core.constants import DEFAULT_MAX_STRAIN, MIN_BOOTSTRAP
from ..core.errors import FitError
from ..core.settings import FitSettings
from ..core.threads import single_blas_thread
from ..io.study import Study
from ..models.base import get_model
from ..properties.table import geometry_outliers
from .bootstrap import Resampling
from .bootstrap import bootstrap as _bootstrap
from .conditions import SYNTHETIC
from .influence import (
    ROBUST_METHOD,
    influence_rows,
    influence_warning,
    leave_one_out,
    population_outliers,
    robust_refit,
)
from .population import fit_population
from .prepare import fit_options, prepare_fit, starting_points
from .problem import goodness_of_fit
from .result import FitParameter, FitResult
from .summary import (
    conditions,
    correlation,
    curve_rows,
    estimate,
    identifiability_of,
    information_criteria,
    interval_notes,
    parameter_estimates,
    residual_summary,
    specimens_per_rate,
)
from .uncertainty import _projected_sub_fit, profile_intervals

if TYPE_CHECKING:  # annotations only (issue 38: the import chain)
    from ..models.base import Model
    from ..properties.curve_analysis import CurveAnalysis
    from .curves import FitCurve
    from .prepare import FitOptions, PreparedFit
    from .problem import _Problem
    from .summary import Estimate

INTERVAL_METHODS = ("asymptotic", "profile")
#: the keyword arguments of :func:`fit` that a FitSettings carries (``fit(data, settings)``
#: refuses them; :func:`fit_study` passes the others)
_SETTINGS_KEYWORDS = ("max_strain", "mode", "rate", "origin", "fixed", "initial", "bounds",
                      "weights", "n_starts", "bootstrap", "seed", "paper_length_mm",
                      "intervals", "population", "per_specimen", "influence")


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


def fit(data: Study | Sequence[FitCurve],
        model: str | type[Model] | FitSettings = "devita-slaughter", *,
        max_strain: float = DEFAULT_MAX_STRAIN, mode: str = "specimen", rate: str = "auto",
        origin: str = "recorded", fixed: Mapping[str, float] | None = None,
        initial: Mapping[str, float] | None = None,
        bounds: Mapping[str, tuple[float, float]] | None = None, weights: Any = "curve",
        n_starts: int = 1, bootstrap: int = 0, seed: int = 0, workers: int | None = None,
        analyses: Sequence[CurveAnalysis | None] | None = None,
        paper_length_mm: float | None = None, max_points_per_curve: int | None = 500,
        max_nfev: int = 400, intervals: str = "asymptotic", population: bool = False,
        per_specimen: bool = False, influence: bool = True) -> FitResult:
    """Fit one parameter set of ``model`` to curves at several strain rates at once.

    Parameters
    ----------
    data : Study or list of FitCurve
        A study (its curves are prepared with :func:`~ligfit.fitting.prepare_curves`) or
        curves already prepared.
    model : str, Model class or FitSettings
        Registered name (``devita-slaughter``, ``qlv``, ``blankevoort``, ``exponential``);
        or every option at once as one :class:`~ligfit.core.settings.FitSettings`
        (``fit(study, FitSettings(model="qlv", max_strain=0.2))``, what ``ligfit fit``
        runs: :func:`fit_study`), when none of the keyword arguments it carries may be given.
    max_strain : float
        Engineering-strain cut-off ΔL/L0 from the origin (default
        :data:`~ligfit.core.constants.DEFAULT_MAX_STRAIN`, as the reference study).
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
    influence : bool
        With three or more specimens (specimen mode): refit without each specimen, report
        its influence (``influence``, one warning naming the influential ones) and, when a
        specimen's misfit is far beyond the others', replace the least-squares result by
        the specimen-reweighted one (``robust``; see :mod:`ligfit.fitting.influence`).
        Off for the refits of validations and comparisons.
    """
    if isinstance(model, FitSettings):
        passed = locals()  # the arguments, compared with the signature's own defaults
        given = [k for k in _SETTINGS_KEYWORDS
                 if passed[k] != inspect.signature(fit).parameters[k].default]
        if given:
            raise TypeError(f"fit(data, FitSettings(...)) takes every option from the settings; "
                            f"found {', '.join(given)} given as well: put "
                            f"{'it' if len(given) == 1 else 'them'} in the FitSettings "
                            "(settings.replace(...))")
        return fit_study(data, model, analyses=analyses, workers=workers,
                         max_points_per_curve=max_points_per_curve, max_nfev=max_nfev)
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
        if influence and opts.mode == "specimen":
            result, prep, best = _influence(result, prep, best, opts,
                                            _plausibility_flags(data, prep, analyses))
    return _label_synthetic(_follow_ups(result, prep, best.x, opts), data)


def _plausibility_flags(data: Study | Sequence[FitCurve], prep: PreparedFit,
                        analyses: Sequence[CurveAnalysis | None] | None
                        ) -> dict[str, list[str]]:
    """What the properties' plausibility checks said of each fitted specimen (its
    "implausible ..." notes: area, length, units, failure stress and strain), by id."""
    fitted = {c.specimen for c in prep.curves}
    out: dict[str, list[str]] = {}
    if not isinstance(data, Study):
        return out
    notes: list[list[str]] = [[] for _ in data.specimens]
    if analyses is not None and len(analyses) == len(data.specimens):
        notes = [[w for w in (a.warnings if a is not None else ()) if w.startswith(
            "implausible")] for a in analyses]
    for k, extra in enumerate(geometry_outliers(data)):
        notes[k] += [w for w in extra if w not in notes[k]]
    for sp, ws in zip(data.specimens, notes, strict=True):
        if ws and sp.id in fitted:
            out[sp.id] = [w.split(": cm²")[0].split("; ")[0] for w in ws]
    return out


def _influence(result: FitResult, prep: PreparedFit, best: Any, opts: FitOptions,
               flags: dict[str, list[str]]) -> tuple[FitResult, PreparedFit, Any]:
    """The least-squares ``result`` with each specimen's influence, and the robust refit in
    its place when that down-weights a specimen (:mod:`.influence`); returns the result and
    the problem and solution the follow-up fits start from."""
    los = leave_one_out(prep, best.x, opts.weights)
    if not los:
        return result, prep, best
    rows = influence_rows(los, result.parameters, prep.free)
    rob = robust_refit(prep, best, los, opts.max_nfev)
    weights = rob.weights if rob is not None else None
    warn = influence_warning(rows, result.parameters, flags, weights)
    for r in rows:
        r["robust_weight"] = 1.0 if weights is None else weights[r["specimen"]]
        r["flagged"] = "; ".join(flags.get(r["specimen"], []))
    robust: dict[str, Any] = {}
    if rob is not None:
        ls = result
        result = _summarise(rob.prep, rob.sol, opts)
        full = [c for c in prep.curves if weights is not None and weights[c.specimen] == 1.0]
        robust = {"method": ROBUST_METHOD, "weights": dict(rob.weights),
                  "down_weighted": {k: w for k, w in rob.weights.items() if w < 1.0},
                  "started_without": rob.started_without, "iterations": rob.iterations,
                  "nfev": rob.nfev,
                  "goodness_full_weight": _goodness_of(rob.prep, rob.sol.x, full),
                  "least_squares": {"parameters": {k: p.to_dict()
                                                   for k, p in ls.parameters.items()},
                                    "goodness": dict(ls.goodness),
                                    "curves": [{k: c[k] for k in ("specimen",
                                                                  "strain_rate_per_s", "r2",
                                                                  "rmse_N") if k in c}
                                               for c in ls.curves]}}
        kept = [c for c in prep.curves if rob.weights[c.specimen] > 0]
        # the reference geometry of predictions: of the specimens the result stands on
        result = replace(result, settings=result.settings.replace(
            reference_area_mm2=float(np.mean([c.area_mm2 for c in kept])),
            reference_length_mm=float(np.mean([c.length_mm for c in kept]))))
        prep, best = rob.prep, rob.sol
    result = replace(result, influence=rows, robust=robust,
                     warnings=[*result.warnings, *([warn] if warn else [])])
    return result, prep, best


def _goodness_of(prep: PreparedFit, theta: np.ndarray, curves: Sequence[FitCurve]
                 ) -> dict[str, float]:
    """R², RMSE, NRMSE and n of the samples of ``curves`` at ``theta``."""
    prob = prep.prob
    yhat = prob.predict(prob.model(theta), theta)
    ids = {id(c) for c in curves}
    m = np.isin(prob.cid, [i for i, c in enumerate(prep.curves) if id(c) in ids])
    return goodness_of_fit(prob.F[m], yhat[m])


def fit_study(data: Study | Sequence[FitCurve], settings: FitSettings, *,
              analyses: Sequence[CurveAnalysis | None] | None = None,
              workers: int | None = None,
              max_points_per_curve: int | None = 500, max_nfev: int = 400) -> FitResult:
    """:func:`fit` with every option from one :class:`~ligfit.core.settings.FitSettings`.

    The result's ``settings.options`` records ``settings``, so FIT.json
    says which model, cut-off, mode, origin, intervals, starts, ... the run used.

    Parameters
    ----------
    data : Study or list of FitCurve
        As :func:`fit`.
    settings : FitSettings
        The effective settings (built-in default < manifest < command line,
        :func:`ligfit.core.settings.layered`); ``intervals = "auto"`` is resolved for the model.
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


def _profile(prep: PreparedFit, sol: Any, est: Estimate, opts: FitOptions
             ) -> dict[str, list[float | None]]:
    """Profile-likelihood intervals of the free parameters (their units) when
    ``intervals='profile'``, else {} (:func:`profile_intervals` is called through this
    module, where tests watch its arguments)."""
    k = len(prep.free)
    if opts.intervals != "profile" or not k:
        return {}
    vals = est.model.values()
    se_theta = est.se[:k] / np.where(prep.prob.log, np.array([vals[n] for n in prep.free]), 1.0)
    return profile_intervals(opts.cls, prep.curves, prep.free, opts.fixed, prep.w,
                             prep.prob.slack, sol.x, prep.tlo, prep.thi, est.rss, est.s2,
                             est.dof, se_theta)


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
        parts.setdefault("influence", result.influence)
        parts.setdefault("robust", result.robust)
        # the global fit's influence warning stays; the population's own outliers join it
        carried = [w for w in result.warnings if w.startswith("influential specimen")]
        flags = {r["specimen"]: [r["flagged"]] for r in result.influence if r.get("flagged")}
        own = population_outliers(parts.get("specimens") or [],
                                  list((parts.get("population") or {}).get(
                                      "scale_parameters") or []), flags)
        parts["warnings"] = [*parts.get("warnings", []),
                             *[w for w in carried if w not in parts.get("warnings", [])],
                             *([own] if own else [])]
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
    est = estimate(prep.prob, sol)
    params, warn = parameter_estimates(prep, est, _profile(prep, sol, est, opts))
    ident, combos, notes = identifiability_of(prep, est, params, opts.max_strain)
    warn.extend(notes)
    if not sol.success:
        warn.append(f"the optimiser did not converge: {sol.message}")
    warn.extend(c.note for c in prep.curves if c.note)
    rows, notes = curve_rows(prep, est, sol.x, opts.origin)
    warn.extend(notes)
    warn.extend(interval_notes(est, len({c.specimen for c in prep.curves}), len(prep.free),
                               specimens_per_rate(prep.curves)))
    aic, bic = information_criteria(est)
    return FitResult(model=est.model, parameters=params,
                     correlation=correlation(est, prep.free),
                     goodness={**goodness_of_fit(prep.prob.F, est.yhat), **residual_summary(est)},
                     curves=rows,
                     settings=conditions(prep, opts), success=bool(sol.success),
                     message=str(sol.message), nfev=int(sol.nfev), aic=aic, bic=bic,
                     condition_number=est.cond, warnings=warn, combinations=combos,
                     identifiability=ident, data=list(prep.curves))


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
