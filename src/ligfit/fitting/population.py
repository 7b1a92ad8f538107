"""Population fit: shared shape parameters, per-specimen scale parameters, and their spread.

Estimation route: a **two-stage** method (Davidian & Giltinan 1995, *Nonlinear Models for
Repeated Measurement Data*, §5.3, "global two-stage"):

1. *Joint least squares.*  All curves are fitted at once with the shape parameters shared
   (De Vita–Slaughter: α, β) and the scale parameters per specimen (K_i, η_i; a specimen
   with several curves — a multi-ramp record — has one K_i, η_i for all of them).  Scale
   parameters are optimised on the log scale; the asymptotic covariance of all parameters
   comes from the Jacobian, scaled by the residual variance.
2. *Distribution.*  The per-specimen log scale parameters are described by a bivariate
   normal, i.e. the scale parameters by a **log-normal** (positive, multiplicative scatter,
   as reported for ligament moduli): the median is exp(mean log pᵢ), the log-SD the SD of
   log pᵢ.  The observed covariance of the log pᵢ contains each estimate's own error, so
   the mean estimation covariance is subtracted (the global-two-stage correction), clipped
   at zero.  Intervals: Student t for the log median, χ² for the log-SD.

Why not a full mixed-effects (marginal likelihood) fit: with curves of hundreds of samples
each specimen's K_i, η_i are determined to a few per cent, so the two-stage estimate is
nearly efficient, exact in its algebra, fast (one least-squares problem) and easy to check.

The joint problem is :mod:`ligfit.fitting.population_problem`; the prediction band of new
specimens (:func:`population_band`, :func:`band_caveats`) is :mod:`ligfit.predict.band`
(both importable from here too).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
from scipy.optimize import least_squares

from ..core.errors import FitError
from ..core.formats import interval_text, number_text
from ..core.threads import single_blas_thread
from ..models.base import REGISTRY, get_model
from ..stats.distributions import chi2_ppf, t_ppf
from .design import at_bound, design_of
from .population_problem import population_problem
from .problem import goodness_of_fit

if TYPE_CHECKING:  # annotations only (issue 38: the import chain)
    from ..models.base import Parameter
    from .curves import FitCurve
    from .population_problem import PopulationProblem
    from .record import FitRecord


def check_population_model(name: str) -> None:
    """Refuse (before any work) a population fit of a model that declares no per-specimen
    scale parameters (:attr:`ligfit.models.base.Model.scale_parameters`).

    Raises
    ------
    FitError
        Naming the models that declare them.
    """
    if not get_model(name).scale_parameters:
        able = ", ".join(k for k, m in REGISTRY.items() if m.scale_parameters)
        raise FitError(f"a population fit (--population, [fit] population = true) of {name} "
                       "is not possible: ligfit declares no per-specimen scale parameter for "
                       f"it; the models it declares them for are {able}: fit {name} without "
                       "--population, or one of those with it")


METHOD = ("global two-stage: joint least squares (shared shape, per-specimen log scale "
          "parameters), then a log-normal of the per-specimen estimates with the mean "
          "estimation covariance subtracted (Davidian & Giltinan 1995)")


def fit_population(base: FitRecord, curves: Sequence[FitCurve], *,
                   scale: Sequence[str] | None = None, fixed: dict[str, float] | None = None,
                   max_nfev: int = 200) -> dict[str, Any]:
    """Population fit started from a global fit ``base`` of the same ``curves``.

    Parameters
    ----------
    base : FitRecord
        The one-parameter-set fit (its values start the joint fit).
    curves : list of FitCurve
        Curves, grouped into specimens by ``FitCurve.specimen``.
    scale : sequence of str, optional
        Per-specimen parameters (default for De Vita–Slaughter: K_MPa, eta_MPa_s).
    fixed : dict, optional
        Parameters held fixed (shared).

    Returns
    -------
    dict
        The fields of a :class:`~ligfit.fitting.result.FitResult` (``parameters`` as plain
        dicts of :class:`~ligfit.fitting.result.FitParameter` fields): ``model`` at the shared
        values and the population median scale parameters, ``population`` (median, log-SD,
        intervals, log covariance, method) and ``specimens`` (per-specimen estimates).
        :func:`ligfit.fitting.fit` with ``population=True`` builds the FitResult.
    """
    cls = type(base.model)
    prob = population_problem(cls, curves, tuple(scale if scale is not None else
                                                 cls.scale_parameters),
                              dict(fixed or {}))
    v0 = base.model.values()
    sol, cov = _solve(prob, v0, max_nfev)
    common, sc = prob.unpack(sol.x)
    spread = _spread(prob, sc, cov)
    pop, warn = _distribution(prob, spread)
    warn = (list(base.warnings) if not sol.success else []) + warn
    if not sol.success:
        warn.append(f"the population fit did not converge: {sol.message}")
    yhat = prob.predict(prob.models(sol.x))
    specimens = _specimen_rows(prob, sc, cov, yhat, prob.scale_bounds(v0))
    params, notes = _parameters(prob, cov, common, pop, spread)
    warn.extend(notes)
    sh_cov = cov[:prob.k_sh, :prob.k_sh]
    pop["shared_covariance"] = sh_cov.tolist()
    pop["shared_log_scale"] = prob.slog.tolist()
    notes, rate_sc = _design_notes(prob, specimens)
    warn.extend(notes)
    pop["rates_per_specimen"] = "several" if rate_sc is None else "one"
    pop["design"] = dict(base.identifiability.get("design") or {})  # the global fit's
    pop["global_fit"] = {k: float(v) for k, v in v0.items()}
    pop["comparison_with_global"] = compare_with_global(
        v0, common, pop["parameters"], prob.shared, prob.n_spec, len(prob.curves),
        {n: params[n].get("at_bound") for n in prob.shared}, rate_sc or [])
    aic, bic = _information_criteria(sol.fun, len(sol.x))
    median_vals = {n: pop["parameters"][n]["median"] for n in prob.scale}
    return dict(model=cls(**common, **median_vals), parameters=params,
                correlation=_correlation(sh_cov, prob.shared),
                goodness=goodness_of_fit(prob.F, yhat), curves=_curve_rows(prob, yhat),
                settings=base.settings.replace(population=True),
                success=bool(sol.success), message=str(sol.message), nfev=int(sol.nfev),
                aic=aic, bic=bic, warnings=warn, data=list(curves), population=pop,
                specimens=specimens)


@dataclass(frozen=True)
class _Spread:
    """The per-specimen log scale parameters and their spread (stage 2 of the two-stage
    method).

    ``logs`` specimens × scale array of ln pᵢ; ``mu`` their mean; ``observed`` their sample
    covariance S; ``estimation`` the mean estimation covariance of one specimen's ln pᵢ;
    ``between`` S minus that, clipped to positive semi-definite; ``tq`` Student t
    (0.975, n − 1); ``chi_hi``, ``chi_lo`` χ² (0.975 and 0.025, n − 1).
    """

    logs: np.ndarray
    mu: np.ndarray
    observed: np.ndarray
    estimation: np.ndarray
    between: np.ndarray
    tq: float
    chi_hi: float
    chi_lo: float


def _solve(prob: PopulationProblem, start: Mapping[str, float], max_nfev: int
           ) -> tuple[Any, np.ndarray]:
    """The joint least-squares solution from ``start`` (the global fit's values) and the
    asymptotic covariance of θ (pseudo-inverse of JᵀJ times the residual variance)."""
    theta0, tlo, thi = prob.search(start)
    # one BLAS thread: the SVDs here are small (points × 2n+2), and multi-threaded BLAS on a
    # loaded machine made them ten times slower (benchmarks/bench_population.py)
    with single_blas_thread():
        sol = least_squares(prob.residuals, theta0, jac=prob.jacobian, bounds=(tlo, thi),
                            method="trf", x_scale="jac", xtol=1e-10, ftol=1e-10, gtol=1e-10,
                            max_nfev=max_nfev)
        Jm = prob.jacobian(sol.x)
        u, sv, vt = np.linalg.svd(Jm, full_matrices=False)
    r = sol.fun
    N, k = len(r), len(theta0)
    s2 = float(r @ r) / max(N - k, 1)
    inv = np.where(sv > sv[0] * 1e-12, 1.0 / sv**2, 0.0)
    return sol, (vt.T * inv) @ vt * s2


def _spread(prob: PopulationProblem, sc: np.ndarray, cov: np.ndarray) -> _Spread:
    """Mean, observed covariance and between-specimen covariance (the mean estimation
    covariance subtracted, clipped at zero) of the specimens' log scale parameters ``sc``."""
    n_spec, k_sh, k_sc = prob.n_spec, prob.k_sh, prob.k_sc
    logs = np.log(sc)  # specimens × scale
    est_cov = np.mean([cov[k_sh + j * k_sc:k_sh + (j + 1) * k_sc,
                           k_sh + j * k_sc:k_sh + (j + 1) * k_sc] for j in range(n_spec)],
                      axis=0)
    S = np.atleast_2d(np.cov(logs, rowvar=False, ddof=1))
    between = S - est_cov
    ev, evec = np.linalg.eigh(between)
    between = (evec * np.maximum(ev, 0.0)) @ evec.T
    chi_hi, chi_lo = chi2_ppf([0.975, 0.025], n_spec - 1)
    return _Spread(logs=logs, mu=logs.mean(axis=0), observed=S, estimation=est_cov,
                   between=between, tq=float(t_ppf(0.975, n_spec - 1)), chi_hi=chi_hi,
                   chi_lo=chi_lo)


def _distribution(prob: PopulationProblem, spread: _Spread) -> tuple[dict[str, Any], list[str]]:
    """The ``population`` record (method, log mean and covariances, and per scale parameter
    the median with its interval and the log-SD with its interval) and a warning for each
    scale parameter whose per-specimen estimates are too uncertain for a spread."""
    n_spec, S, est_cov, mu = prob.n_spec, spread.observed, spread.estimation, spread.mu
    table = {p.name: p for p in prob.cls.parameter_table}
    pop: dict[str, Any] = {"method": METHOD, "distribution": "log-normal",
                           "n_specimens": n_spec, "scale_parameters": list(prob.scale),
                           "shared_parameters": prob.shared, "parameters": {},
                           "log_mean": mu.tolist(), "log_covariance": spread.between.tolist(),
                           "log_mean_covariance": (S / n_spec).tolist(),
                           "mean_estimation_log_covariance": est_cov.tolist()}
    warn = []
    for q, n in enumerate(prob.scale):
        sd_obs = math.sqrt(S[q, q])
        ci_obs = [sd_obs * math.sqrt((n_spec - 1) / spread.chi_hi),
                  sd_obs * math.sqrt((n_spec - 1) / spread.chi_lo)]
        log_sd = math.sqrt(max(spread.between[q, q], 0.0))
        half = spread.tq * math.sqrt(S[q, q] / n_spec)
        med_ci: list[float | None] = ([math.exp(mu[q] - half), math.exp(mu[q] + half)]
                                      if half > 0 else [None, None])
        pop["parameters"][n] = {
            "median": math.exp(mu[q]), "median_ci95": med_ci,
            "log_sd": log_sd, "log_sd_ci95": log_sd_interval(ci_obs, float(est_cov[q, q]),
                                                             log_sd),
            "observed_log_sd": sd_obs,
            "mean_estimation_log_sd": math.sqrt(max(est_cov[q, q], 0.0)),
            "unit": table[n].unit}
        if est_cov[q, q] > 0.5 * S[q, q]:
            warn.append(f"{n}: the per-specimen estimates are too uncertain to describe the "
                        f"spread (estimation error {math.sqrt(est_cov[q, q]):.2g} vs observed "
                        f"log-SD {sd_obs:.2g}); the log-SD is not meaningful")
    return pop, warn


def _curve_rows(prob: PopulationProblem, yhat: np.ndarray) -> list[dict[str, Any]]:
    """Goodness of every curve under its specimen's model (``yhat``: stacked force, N)."""
    rows = prob.rows
    return [{"specimen": c.specimen, "group": c.group, "strain_rate_per_s": c.strain_rate_per_s,
             **goodness_of_fit(c.force_N, yhat[rows[i]:rows[i + 1]]),
             "rate_definition": c.rate_definition} for i, c in enumerate(prob.curves)]


def _specimen_rows(prob: PopulationProblem, sc: np.ndarray, cov: np.ndarray, yhat: np.ndarray,
                   log_bounds: tuple[np.ndarray, np.ndarray]) -> list[dict[str, Any]]:
    """Per specimen: its scale parameters (value, standard error, 95 % interval, whether at
    a bound of the search ``log_bounds``), rates and goodness over its curves."""
    curves, rows = prob.curves, prob.rows
    table = {p.name: p for p in prob.cls.parameter_table}
    tlo_sc, thi_sc = log_bounds
    specimens: list[dict[str, Any]] = []
    for j, sid in enumerate(prob.ids):
        mine = [i for i in range(len(curves)) if prob.spec_of[i] == j]
        est = {}
        for q, n in enumerate(prob.scale):
            t = prob.scale_index(j, q)
            se_log = math.sqrt(max(cov[t, t], 0.0))
            v_j = float(sc[j, q])
            # an undetermined specimen (e.g. a curve in the wrong unit) has a huge log-SE:
            # its interval is open (None), never an overflow
            est[n] = {"value": v_j, "stderr": v_j * se_log,
                      "ci95": _log_interval(v_j, se_log, 1.96, table[n].lower,
                                            table[n].upper),
                      "unit": table[n].unit,
                      "at_bound": at_bound(v_j, math.exp(float(tlo_sc[q])),
                                           math.exp(float(thi_sc[q])), table[n].default)}
        yi = np.concatenate([curves[i].force_N for i in mine])
        pi = np.concatenate([yhat[rows[i]:rows[i + 1]] for i in mine])
        specimens.append({"specimen": sid, "group": curves[mine[0]].group,
                          "strain_rates_per_s": sorted({float(curves[i].strain_rate_per_s)
                                                        for i in mine}),
                          "n_curves": len(mine), "parameters": est, **goodness_of_fit(yi, pi)})
    return specimens


def _parameters(prob: PopulationProblem, cov: np.ndarray, common: Mapping[str, float],
                pop: Mapping[str, Any], spread: _Spread
                ) -> tuple[dict[str, dict[str, Any]], list[str]]:
    """The result's parameters (:class:`~ligfit.fitting.result.FitParameter` fields): fixed
    ones, shared ones at the joint fit's values, scale ones at the population median; and a
    warning for each shared parameter at a bound."""
    table = {p.name: p for p in prob.cls.parameter_table}
    params: dict[str, dict[str, Any]] = {}
    warn = []
    for n in prob.cls.parameter_names():
        unit = table[n].unit
        if n in prob.fixed:
            v = prob.fixed[n]
            params[n] = dict(value=v, stderr=0.0, ci95=[v, v], unit=unit, fixed=True,
                             ci_method="fixed")
        elif n in prob.shared:
            q = prob.shared.index(n)
            params[n], note = _shared_parameter(table[n], common[n],
                                                math.sqrt(max(cov[q, q], 0.0)),
                                                bool(prob.slog[q]), spread.tq)
            if note:
                warn.append(note)
        else:
            p = pop["parameters"][n]
            q = prob.scale.index(n)
            params[n] = dict(value=p["median"],
                             stderr=p["median"] * math.sqrt(spread.observed[q, q] / prob.n_spec),
                             ci95=list(p["median_ci95"]), unit=unit, scale="log",
                             ci_method="population median (Student t on log values)")
    return params, warn


def _shared_parameter(q: Parameter, v: float, se: float, log: bool, tq: float
                      ) -> tuple[dict[str, Any], str]:
    """A shared parameter's fields: value ``v`` (its unit), standard error from ``se`` (of
    ln v when ``log``), interval with t quantile ``tq``, open on the side of a bound it is
    at; and the warning ('' if none) that it is at a bound."""
    n, unit = q.name, q.unit
    ab = at_bound(v, q.lower, q.upper, q.default)
    out: dict[str, Any]
    if log:
        out = dict(value=v, stderr=v * se, ci95=_log_interval(v, se, tq, q.lower, q.upper),
                   unit=unit, scale="log", ci_method="asymptotic")
    else:
        out = dict(value=v, stderr=se, ci95=[v - tq * se, v + tq * se], unit=unit,
                   ci_method="asymptotic")
    if not ab:
        return out, ""
    # at a bound the local slope says nothing about the far side: open there
    ci = list(out["ci95"])
    ci[0 if ab == "lower" else 1] = None
    out.update(at_bound=ab, ci95=ci)
    bound = q.lower if ab == "lower" else q.upper
    return out, (f"population fit: {n} is at its {ab} bound ({v:.6g}, bound "
                 f"{bound:g}), not determined: its interval is not meaningful, and "
                 "the per-specimen scale parameters follow that bound (widen the "
                 "bound or fix the parameter)")


def _design_notes(prob: PopulationProblem, specimens: Sequence[Mapping[str, Any]]
                  ) -> tuple[list[str], list[str] | None]:
    """Warnings on what the specimens' data cannot determine: estimates at a bound of their
    search, and rate parameters of specimens all pulled at one rate.  Also the rate scale
    parameters when every specimen was pulled at one rate (None when some had several)."""
    warn = []
    loose = [(s_["specimen"], n, s_["parameters"][n]["at_bound"]) for s_ in specimens
             for n in prob.scale if s_["parameters"][n]["at_bound"]]
    if loose:
        listed = ", ".join(f"{sid} ({n} at its {b} bound)" for sid, n, b in loose[:6]) + (
            f" and {len(loose) - 6} more" if len(loose) > 6 else "")
        warn.append(f"population fit: the estimates of {listed} are at a bound of their "
                    "search, not determined by their own data: the median and log-SD "
                    "include them")
    one_rate = [sid for sid in prob.ids
                if design_of([c for c in prob.curves if c.specimen == sid]).n_rates < 2]
    rate_sc = [n for n in prob.cls.rate_parameters if n in prob.scale]
    if len(one_rate) != prob.n_spec:
        return warn, None
    if rate_sc:
        warn.append(f"population fit: every specimen was pulled at one rate, so its own "
                    f"{', '.join(rate_sc)} is not determined by rate (it rests on the shape of "
                    "one curve, not on a rate effect); "
                    f"the spread of {', '.join(rate_sc)} mixes specimen and rate effects: "
                    "test each specimen at several rates (protocol = ramps)")
    return warn, rate_sc


def _correlation(cov: np.ndarray, names: Sequence[str]) -> dict[str, dict[str, float]]:
    """Correlation matrix of the parameters ``names`` from their covariance ``cov``."""
    se = np.sqrt(np.maximum(np.diag(cov), 0.0))
    with np.errstate(invalid="ignore", divide="ignore"):
        corr = cov / np.outer(se, se)
    return {a: {b: float(corr[i, j]) for j, b in enumerate(names)} for i, a in enumerate(names)}


def _information_criteria(residuals: np.ndarray, k: int) -> tuple[float, float]:
    """AIC and BIC of the joint fit (``k`` parameters; −inf for a perfect fit)."""
    N, rss = len(residuals), float(residuals @ residuals)
    aic = N * math.log(rss / N) + 2 * k if rss > 0 else float("-inf")
    bic = N * math.log(rss / N) + k * math.log(N) if rss > 0 else float("-inf")
    return aic, bic


#: a population median this many times the global fit's value (or its inverse) is "far"
FAR_FROM_GLOBAL = 1.5


def log_sd_interval(observed_ci: Sequence[float], estimation_var: float, log_sd: float
                    ) -> list[float | None]:
    """95 % interval of the between-specimen log-SD from that of the observed log-SD
    (χ²) with the mean estimation variance subtracted.

    An end below the estimation error is clipped at 0 (the data do not exclude no spread);
    when even the upper end is, the spread is not determined at all: both ends are open
    (None), never a zero-width [0, 0] beside a positive estimate.  An upper end below the
    estimate itself (the estimate comes from the clipped covariance matrix) is open too."""
    lo2 = observed_ci[0] ** 2 - estimation_var
    hi2 = observed_ci[1] ** 2 - estimation_var
    if not (math.isfinite(hi2) and hi2 > 0):
        return [None, None]
    hi = math.sqrt(hi2)
    return [math.sqrt(max(lo2, 0.0)), hi if hi >= log_sd else None]


def compare_with_global(global_values: dict[str, float], shared_values: dict[str, float],
                        pop_params: dict[str, Any], shared: Sequence[str], n_spec: int,
                        n_curves: int, shared_at_bound: dict[str, str | None],
                        one_rate_scale: Sequence[str]) -> str:
    """Why the population medians differ from the global fit's values ('' when every scale
    parameter is within :data:`FAR_FROM_GLOBAL` of it): which fit is the average of what."""
    far = []
    for n, p in pop_params.items():
        g = float(global_values.get(n, float("nan")))
        m = float(p["median"])
        if g > 0 and m > 0 and max(m / g, g / m) > FAR_FROM_GLOBAL:
            far.append(f"{n} {m:.4g} against {g:.4g} {p['unit']} ({m / g:.3g}×)".strip())
    if not far:
        return ""
    sh_pop = ", ".join(f"{n} {shared_values[n]:.4g}" for n in shared)
    sh_glob = ", ".join(f"{n} {global_values[n]:.4g}" for n in shared)
    text = (f"the population medians differ from the global fit: {'; '.join(far)}. They are "
            f"averages of different things: the global fit is one parameter set fitted to all "
            f"{n_curves} curves at once (each curve equal weight; {sh_glob}), a compromise "
            "between the curves; a population median is the median of the "
            f"{n_spec} specimens' own estimates, each fitted to that specimen's curves with "
            f"the shape shared at the population fit's values ({sh_pop})")
    bound = [f"{n} ({b} bound)" for n, b in shared_at_bound.items() if b]
    if bound:
        text += (f"; {', '.join(bound)} is at its bound in the population fit, and the scale "
                 "parameters trade off with it")
    if one_rate_scale:
        text += (f"; every specimen was pulled at one rate, so each specimen's "
                 f"{', '.join(one_rate_scale)} is fitted to its curve's shape, not to a rate "
                 "effect, while the global fit takes it from the differences between rates")
    return text + ": compare the predicted curves, not the parameters"


#: a log-scale interval wider than this factor either side is open (None), as in
#: :data:`ligfit.fitting.uncertainty.UNDETERMINED_FACTOR` (not imported: uncertainty
#: imports the result type, which imports this module)
_OPEN_FACTOR = 1000.0


def _log_interval(value: float, se_log: float, t_quantile: float, lower: float,
                  upper: float) -> list[float | None]:
    """``value ×/÷ exp(t·se_log)`` inside [lower, upper]; an end that is undetermined (factor
    above :data:`_OPEN_FACTOR`, or outside the domain) is None, never an overflow."""
    if not (math.isfinite(value) and value > 0 and math.isfinite(se_log)):
        return [None, None]
    z = t_quantile * se_log
    if z > math.log(_OPEN_FACTOR):
        return [None, None]
    f = math.exp(z)
    return [v if lower <= v <= upper else None for v in (value / f, value * f)]


def per_specimen_table(result: FitRecord) -> str:
    """Plain-text table of a per-specimen fit and the spread of its parameters."""
    names = list((result.settings.per_specimen or {})["spread"])
    head = f"    {'specimen':<16} {'rates (1/s)':<20} " + " ".join(f"{n:>12}" for n in names) \
        + "   NRMSE"
    lines = ["[[Per-specimen fits]]", head]
    sp = (result.settings.per_specimen or {})["spread"]
    loose = {n: set(sp[n].get("undetermined_specimens", ())) for n in names}
    for s in result.specimens:
        rates = ",".join(f"{r:.3g}" for r in s["strain_rates_per_s"])
        vals = " ".join(f"{s['parameters'][n]['value']:>11.5g}"
                        + ("*" if s["specimen"] in loose[n] else " ") for n in names)
        lines.append(f"    {s['specimen']:<16} {rates:<20} {vals}   {s['nrmse']:.3g}")
    for stat in ("mean", "sd", "cv"):
        lines.append(f"    {stat:<16} {'':<20} " + " ".join(
            f"{sp[n][stat]:>11.4g}" + ("*" if loose[n] else " ") for n in names))
    if any(loose.values()):
        lines.append("    * at a limit or not determined by the specimen's own data (see the "
                     "notes): a spread marked * is not a between-specimen spread")
    for s in result.specimens:  # at-bound wins over any standard error: said in words
        for n in names:
            p = s["parameters"][n]
            if p.get("at_bound"):
                lines.append(f"    {s['specimen']}: {n} is at its {p['at_bound']} bound "
                             f"({float(p['value']):.4g}), not determined")
    return "\n".join(lines)


def population_report(result: FitRecord) -> str:
    """Plain-text summary of a population fit: distribution and per-specimen table."""
    pop = result.population
    lines = ["[[Population]] " + pop["method"],
             f"    {pop['n_specimens']} specimens; shared: {', '.join(pop['shared_parameters'])}"]
    for n, p in pop["parameters"].items():
        lines.append(f"    {n:<12} median {p['median']:.4g} {p['unit']} "
                     f"{interval_text(p['median_ci95'])}   log-SD "
                     f"{number_text(p['log_sd'], '.3f')} {interval_text(p['log_sd_ci95'], '.3f')}"
                     f"   (observed {number_text(p['observed_log_sd'], '.3f')}, estimation "
                     f"{number_text(p['mean_estimation_log_sd'], '.3f')})")
    for n, p in result.parameters.items():
        if n in pop.get("shared_parameters", ()) and p.at_bound:
            lines.append(f"    {n} (shared) is at its {p.at_bound} bound ({p.value:.4g}): not "
                         "determined")
    if pop.get("comparison_with_global"):
        lines.append("[[Population vs global fit]]")
        lines.append(f"    {pop['comparison_with_global']}")
    lines.append("[[Specimens]]")
    for s in result.specimens:
        vals = "  ".join(f"{k} {v['value']:.4g} ± {v['stderr']:.2g}"
                         + (f" (at its {v['at_bound']} bound)" if v.get("at_bound") else "")
                         for k, v in s["parameters"].items())
        rates = ",".join(f"{r:g}" for r in s["strain_rates_per_s"])
        lines.append(f"    {s['specimen']:<16} rate {rates:<10} {vals}  NRMSE {s['nrmse']:.3g}")
    return "\n".join(lines)


__all__ = ["METHOD", "check_population_model", "fit_population", "per_specimen_table",
           "population_report"]
