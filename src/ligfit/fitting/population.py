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

Prediction band (:func:`population_band`): Monte-Carlo over *new specimens* — each draw takes
shape parameters from their asymptotic normal, a population mean from its sampling
distribution (covariance S/n), a between-specimen covariance scaled by (n − 1)/χ²ₙ₋₁, and
then one specimen's log scale parameters from that normal; the band is the central quantile
range of the simulated forces.  Parameter uncertainty is thus included by propagation (a
parametric predictive distribution), not only the population spread.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Sequence
from typing import Any

import numpy as np
from scipy.optimize import least_squares

from ..constants import DEFAULT_MAX_STRAIN
from ..distributions import chi2_ppf, t_ppf
from ..errors import BandWarning, ExtrapolationWarning, FitError, LigfitError
from ..models.base import Model
from ..simulate import simulate
from ..threads import single_blas_thread
from .curves import FitCurve
from .design import at_bound, design_of
from .problem import _goodness, _weights
from .record import FitRecord

SCALE_PARAMETERS = {"devita-slaughter": ("K_MPa", "eta_MPa_s"), "qlv": ("A_MPa",),
                    "qlv-fung": ("A_MPa",), "exponential": (), "blankevoort": ()}
METHOD = ("global two-stage: joint least squares (shared shape, per-specimen log scale "
          "parameters), then a log-normal of the per-specimen estimates with the mean "
          "estimation covariance subtracted (Davidian & Giltinan 1995)")


def _gradient(m: Model, c: FitCurve) -> dict[str, np.ndarray]:
    if not m.has_memory:
        return m.stress_gradient(c.log_strain, c.log_strain_rate_per_s, c.time_s)
    if hasattr(m, "history_gradient"):
        return m.history_gradient(c.time_s, c.log_strain)  # type: ignore[no-any-return]
    return m.stress_gradient(c.log_strain, c.log_strain_rate_per_s, c.time_s)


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
    scale = tuple(scale if scale is not None else SCALE_PARAMETERS.get(cls.name, ()))
    fixed = dict(fixed or {})
    names = cls.parameter_names()
    if not scale or any(s not in names for s in scale):
        raise FitError(f"population fit of {cls.name}: give per-specimen scale parameters "
                       f"among {', '.join(names)}")
    if set(scale) & set(fixed):
        raise FitError("a per-specimen scale parameter cannot be fixed; remove it from "
                       "the fixed parameters or from the scale list")
    ids = list(dict.fromkeys(c.specimen for c in curves))
    n_spec = len(ids)
    if n_spec < 3:
        raise FitError(f"a population fit needs at least 3 specimens; found {n_spec}")
    spec_of = np.array([ids.index(c.specimen) for c in curves])
    table = {p.name: p for p in cls.parameter_table}
    shared = [n for n in names if n not in scale and n not in fixed]
    slog = np.array([table[n].lower > 0 for n in shared], bool)
    v0 = base.model.values()
    k_sh, k_sc = len(shared), len(scale)
    w = _weights(curves, "curve")
    rows = np.cumsum([0] + [len(c.force_N) for c in curves])
    F = np.concatenate([c.force_N for c in curves])

    def unpack(theta: np.ndarray) -> tuple[dict[str, float], np.ndarray]:
        sh = theta[:k_sh]
        with np.errstate(over="ignore"):
            shv = np.where(slog, np.exp(sh), sh)
            sc = np.exp(theta[k_sh:].reshape(n_spec, k_sc))
        return {**fixed, **dict(zip(shared, shv.tolist(), strict=True))}, sc

    def models(theta: np.ndarray) -> list[Model]:
        common, sc = unpack(theta)
        return [cls(**common, **dict(zip(scale, sc[j].tolist(), strict=True)))
                for j in range(n_spec)]

    def predict(ms: list[Model]) -> np.ndarray:
        return np.concatenate([c.area_mm2 * ms[j].stress_along_MPa(
            c.time_s, c.log_strain, c.log_strain_rate_per_s) for c, j in
            zip(curves, spec_of, strict=True)])

    def residuals(theta: np.ndarray) -> np.ndarray:
        try:
            ms = models(theta)
        except LigfitError:
            return np.full(len(F), 1e6)
        return np.concatenate([w[i] * (p - c.force_N) for i, (c, p) in enumerate(
            zip(curves, np.split(predict(ms), rows[1:-1]), strict=True))])

    def jacobian(theta: np.ndarray) -> np.ndarray:
        J = np.zeros((len(F), k_sh + n_spec * k_sc))
        try:
            ms = models(theta)
        except LigfitError:
            return J
        common, sc = unpack(theta)
        for i, (c, j) in enumerate(zip(curves, spec_of, strict=True)):
            g = _gradient(ms[j], c)
            a, b = rows[i], rows[i + 1]
            for q, n in enumerate(shared):
                J[a:b, q] = w[i] * c.area_mm2 * g[n] * (common[n] if slog[q] else 1.0)
            for q, n in enumerate(scale):
                J[a:b, k_sh + j * k_sc + q] = w[i] * c.area_mm2 * g[n] * sc[j, q]
        return J

    lo_sh = np.array([table[n].lower for n in shared])
    hi_sh = np.array([table[n].upper for n in shared])
    tlo_sh = np.where(slog, np.log(np.maximum(lo_sh, 1e-300)), lo_sh)
    thi_sh = np.where(slog, np.log(hi_sh), hi_sh)
    sc0 = np.array([max(v0[n], 1e-6 * max(table[n].upper, 1.0), 1e-9) for n in scale])
    tlo_sc = np.array([math.log(max(table[n].lower, 1e-9 * sc0[q])) for q, n in
                       enumerate(scale)])
    thi_sc = np.log([table[n].upper for n in scale])
    theta0 = np.concatenate([np.where(slog, np.log(np.maximum([v0[n] for n in shared], 1e-300)),
                                      [v0[n] for n in shared]),
                             np.tile(np.log(sc0), n_spec)])
    tlo = np.concatenate([tlo_sh, np.tile(tlo_sc, n_spec)])
    thi = np.concatenate([thi_sh, np.tile(thi_sc, n_spec)])
    theta0 = np.clip(theta0, tlo + 1e-9, thi - 1e-9)
    # one BLAS thread: the SVDs here are small (points × 2n+2), and multi-threaded BLAS on a
    # loaded machine made them ten times slower (benchmarks/bench_population.py)
    with single_blas_thread():
        sol = least_squares(residuals, theta0, jac=jacobian, bounds=(tlo, thi), method="trf",
                            x_scale="jac", xtol=1e-10, ftol=1e-10, gtol=1e-10,
                            max_nfev=max_nfev)
        Jm = jacobian(sol.x)
        u, sv, vt = np.linalg.svd(Jm, full_matrices=False)
    r = sol.fun
    N, k = len(r), len(theta0)
    s2 = float(r @ r) / max(N - k, 1)
    inv = np.where(sv > sv[0] * 1e-12, 1.0 / sv**2, 0.0)
    cov = (vt.T * inv) @ vt * s2
    common, sc = unpack(sol.x)
    logs = np.log(sc)  # specimens × scale
    est_cov = np.mean([cov[k_sh + j * k_sc:k_sh + (j + 1) * k_sc,
                           k_sh + j * k_sc:k_sh + (j + 1) * k_sc] for j in range(n_spec)],
                      axis=0)
    S = np.atleast_2d(np.cov(logs, rowvar=False, ddof=1))
    between = S - est_cov
    ev, evec = np.linalg.eigh(between)
    between = (evec * np.maximum(ev, 0.0)) @ evec.T
    mu = logs.mean(axis=0)
    tq = float(t_ppf(0.975, n_spec - 1))
    chi_hi, chi_lo = chi2_ppf([0.975, 0.025], n_spec - 1)
    pop: dict[str, Any] = {"method": METHOD, "distribution": "log-normal",
                           "n_specimens": n_spec, "scale_parameters": list(scale),
                           "shared_parameters": shared, "parameters": {},
                           "log_mean": mu.tolist(), "log_covariance": between.tolist(),
                           "log_mean_covariance": (S / n_spec).tolist(),
                           "mean_estimation_log_covariance": est_cov.tolist()}
    warn = list(base.warnings) if not sol.success else []
    for q, n in enumerate(scale):
        sd_obs = math.sqrt(S[q, q])
        ci_obs = [sd_obs * math.sqrt((n_spec - 1) / chi_hi),
                  sd_obs * math.sqrt((n_spec - 1) / chi_lo)]
        log_sd = math.sqrt(max(between[q, q], 0.0))
        ci_sd = log_sd_interval(ci_obs, float(est_cov[q, q]), log_sd)
        half = tq * math.sqrt(S[q, q] / n_spec)
        med_ci: list[float | None] = ([math.exp(mu[q] - half), math.exp(mu[q] + half)]
                                      if half > 0 else [None, None])
        pop["parameters"][n] = {
            "median": math.exp(mu[q]), "median_ci95": med_ci,
            "log_sd": log_sd, "log_sd_ci95": ci_sd,
            "observed_log_sd": sd_obs,
            "mean_estimation_log_sd": math.sqrt(max(est_cov[q, q], 0.0)),
            "unit": table[n].unit}
        if est_cov[q, q] > 0.5 * S[q, q]:
            warn.append(f"{n}: the per-specimen estimates are too uncertain to describe the "
                        f"spread (estimation error {math.sqrt(est_cov[q, q]):.2g} vs observed "
                        f"log-SD {sd_obs:.2g}); the log-SD is not meaningful")
    if not sol.success:
        warn.append(f"the population fit did not converge: {sol.message}")
    yhat = predict(models(sol.x))
    specimens: list[dict[str, Any]] = []
    curve_rows = []
    for i, c in enumerate(curves):
        g = _goodness(c.force_N, yhat[rows[i]:rows[i + 1]])
        curve_rows.append({"specimen": c.specimen, "group": c.group,
                           "strain_rate_per_s": c.strain_rate_per_s, **g,
                           "rate_definition": c.rate_definition})
    for j, sid in enumerate(ids):
        mine = [i for i in range(len(curves)) if spec_of[i] == j]
        est = {}
        for q, n in enumerate(scale):
            se_log = math.sqrt(max(cov[k_sh + j * k_sc + q, k_sh + j * k_sc + q], 0.0))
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
                          "n_curves": len(mine), "parameters": est, **_goodness(yi, pi)})
    params: dict[str, dict[str, Any]] = {}
    median_vals = {n: pop["parameters"][n]["median"] for n in scale}
    for n in names:
        unit = table[n].unit
        if n in fixed:
            params[n] = dict(value=fixed[n], stderr=0.0, ci95=[fixed[n], fixed[n]],
                                     unit=unit, fixed=True, ci_method="fixed")
        elif n in shared:
            q = shared.index(n)
            se = math.sqrt(max(cov[q, q], 0.0))
            v = common[n]
            ab = at_bound(v, table[n].lower, table[n].upper, table[n].default)
            if slog[q]:
                params[n] = dict(value=v, stderr=v * se,
                                         ci95=_log_interval(v, se, tq, table[n].lower,
                                                            table[n].upper),
                                         unit=unit, scale="log", ci_method="asymptotic")
            else:
                params[n] = dict(value=v, stderr=se, ci95=[v - tq * se, v + tq * se],
                                         unit=unit, ci_method="asymptotic")
            if ab:
                # at a bound the local slope says nothing about the far side: open there
                ci = list(params[n]["ci95"])
                ci[0 if ab == "lower" else 1] = None
                params[n].update(at_bound=ab, ci95=ci)
                bound = table[n].lower if ab == "lower" else table[n].upper
                warn.append(f"population fit: {n} is at its {ab} bound ({v:.6g}, bound "
                            f"{bound:g}), not determined: its interval is not meaningful, and "
                            "the per-specimen scale parameters follow that bound (widen the "
                            "bound or fix the parameter)")
        else:
            p = pop["parameters"][n]
            q = scale.index(n)
            params[n] = dict(value=p["median"],
                                     stderr=p["median"] * math.sqrt(S[q, q] / n_spec),
                                     ci95=list(p["median_ci95"]), unit=unit, scale="log",
                                     ci_method="population median (Student t on log values)")
    sh_cov = cov[:k_sh, :k_sh]
    pop["shared_covariance"] = sh_cov.tolist()
    pop["shared_log_scale"] = slog.tolist()
    se_sh = np.sqrt(np.maximum(np.diag(sh_cov), 0.0))
    with np.errstate(invalid="ignore", divide="ignore"):
        corr = sh_cov / np.outer(se_sh, se_sh)
    loose = [(s_["specimen"], n, s_["parameters"][n]["at_bound"]) for s_ in specimens
             for n in scale if s_["parameters"][n]["at_bound"]]
    if loose:
        listed = ", ".join(f"{sid} ({n} at its {b} bound)" for sid, n, b in loose[:6]) + (
            f" and {len(loose) - 6} more" if len(loose) > 6 else "")
        warn.append(f"population fit: the estimates of {listed} are at a bound of their "
                    "search, not determined by their own data: the median and log-SD "
                    "include them")
    one_rate = [sid for sid in ids
                if design_of([c for c in curves if c.specimen == sid]).n_rates < 2]
    rate_sc = [n for n in cls.rate_parameters if n in scale]
    if rate_sc and len(one_rate) == n_spec:
        warn.append(f"population fit: every specimen was pulled at one rate, so its own "
                    f"{', '.join(rate_sc)} is not determined by rate (it rests on the shape of "
                    "one curve, not on a rate effect); "
                    f"the spread of {', '.join(rate_sc)} mixes specimen and rate effects: "
                    "test each specimen at several rates (protocol = ramps)")
    pop["rates_per_specimen"] = "one" if len(one_rate) == n_spec else "several"
    pop["design"] = dict(base.identifiability.get("design") or {})  # the global fit's
    pop["global_fit"] = {k: float(v) for k, v in v0.items()}
    pop["comparison_with_global"] = compare_with_global(
        v0, common, pop["parameters"], shared, n_spec, len(curves),
        {n: params[n].get("at_bound") for n in shared},
        rate_sc if len(one_rate) == n_spec else [])
    settings = base.settings.replace(population=True)
    rss = float(r @ r)
    aic = N * math.log(rss / N) + 2 * k if rss > 0 else float("-inf")
    bic = N * math.log(rss / N) + k * math.log(N) if rss > 0 else float("-inf")
    model = cls(**common, **median_vals)
    return dict(model=model, parameters=params,
                correlation={a: {b: float(corr[i, j]) for j, b in enumerate(shared)}
                             for i, a in enumerate(shared)},
                goodness=_goodness(F, yhat), curves=curve_rows, settings=settings,
                success=bool(sol.success), message=str(sol.message), nfev=int(sol.nfev),
                aic=aic, bic=bic, warnings=warn, data=list(curves), population=pop,
                specimens=specimens)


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


def population_band(result: FitRecord, fraction: float = 0.9, *,
                    strain_rate_per_s: float | None = None, max_strain: float = DEFAULT_MAX_STRAIN,
                    area_mm2: float | None = None, length_mm: float | None = None,
                    protocol: Any = None, n: int = 301, draws: int = 1000,
                    seed: int = 0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Force band within which ``fraction`` of new specimens are predicted to lie.

    Returns ``(elongation_mm, force_low_N, force_high_N)`` along the same protocol as
    :meth:`FitResult.predict`.  See the module docstring for how parameter uncertainty is
    propagated.  The band is for one specimen geometry (area, length): scatter of geometry
    between specimens is not in it.
    """
    pop = result.population
    if not pop:
        raise FitError("this fit has no population description; fit with population=True "
                       "(ligfit fit --population) to predict a band")
    if not 0 < fraction < 1:
        raise LigfitError(f"band fraction must be in (0, 1); found {fraction}")
    A, L, protocol = result.loading(strain_rate_per_s, max_strain, area_mm2=area_mm2,
                                    length_mm=length_mm, protocol=protocol, n=n,
                                    what="a band")
    # with a protocol of its own, max_strain is not the strain it reaches: rate only
    if result.extrapolation(strain_rate_per_s, max_strain if protocol is None else None):
        # the median curve already warns; the band's spread is worse off: its log-normal
        # scale parameters multiply rate and strain effects no specimen was tested at
        warnings.warn("extrapolation: a population band outside the fitted rates or strains "
                      "describes no tested condition (its width grows without bound there); "
                      "read it as an order of magnitude at most", ExtrapolationWarning,
                      stacklevel=2)
    rng = np.random.default_rng(seed)
    nsp = int(pop["n_specimens"])
    scale = list(pop["scale_parameters"])
    shared = list(pop["shared_parameters"])
    mu = np.array(pop["log_mean"], float)
    mean_cov = np.array(pop["log_mean_covariance"], float)
    between = np.array(pop["log_covariance"], float)
    sh_cov = np.array(pop.get("shared_covariance", np.zeros((len(shared),) * 2)), float)
    slog = np.array(pop.get("shared_log_scale", [True] * len(shared)), bool)
    base = result.model.values()
    sh0 = np.array([base[s] for s in shared], float)
    th0 = np.where(slog, np.log(np.maximum(sh0, 1e-300)), sh0)
    mus = rng.multivariate_normal(mu, mean_cov, size=draws, method="eigh")
    infl = (nsp - 1) / rng.chisquare(nsp - 1, size=draws)
    z = rng.multivariate_normal(np.zeros(len(mu)), between, size=draws, method="eigh")
    logs = mus + z * np.sqrt(infl)[:, None]
    ths = (rng.multivariate_normal(th0, sh_cov, size=draws, method="eigh") if len(shared)
           else np.zeros((draws, 0)))
    table = {p.name: p for p in type(result.model).parameter_table}
    forces = []
    x = None
    for d in range(draws):
        vals = dict(base)
        for q, s in enumerate(shared):
            v = float(np.exp(ths[d, q]) if slog[q] else ths[d, q])
            vals[s] = float(np.clip(v, table[s].lower, table[s].upper))
        for q, s in enumerate(scale):
            vals[s] = float(np.clip(np.exp(logs[d, q]), table[s].lower, table[s].upper))
        try:
            sim = simulate(result.model.with_values(**vals), protocol, area_mm2=A, length_mm=L)
        except LigfitError:
            continue
        x = sim.elongation_mm
        forces.append(sim.force_N)
    if x is None or len(forces) < draws // 2:
        raise FitError("the population band could not be simulated for most draws")
    arr = np.array(forces)
    lo, hi = np.quantile(arr, [(1 - fraction) / 2, (1 + fraction) / 2], axis=0)
    for w in band_caveats(result, x, lo, hi):
        warnings.warn(w, BandWarning, stacklevel=2)
    return x, lo, hi


#: A band whose high force is more than this many times its low force (where the curve
#: carries load) describes no spread ligaments have: between-specimen CVs of 15-40 % give
#: 90 % bands within a factor of about 1.5-4.
MAX_BAND_RATIO = 10.0


def band_caveats(result: FitRecord, elongation_mm: np.ndarray, force_low_N: np.ndarray,
                 force_high_N: np.ndarray) -> list[str]:
    """Why a population band should not be read as a spread of specimens: the fit's own
    warnings that a scale parameter's log-SD is not meaningful (or that the population fit
    did not converge), and a band wider than :data:`MAX_BAND_RATIO` where it carries load."""
    out = [f"the band rests on the population fit's warning: {w}" for w in result.warnings
           if "not meaningful" in w or "did not converge" in w]
    # where the band's centre (geometric mean of its ends) carries load: not at the origin
    centre = np.sqrt(np.maximum(force_low_N, 0.0) * np.maximum(force_high_N, 0.0))
    carrying = (force_low_N > 0) & (centre > 0.01 * float(np.max(centre, initial=0.0)))
    ratio = np.where(carrying, force_high_N / np.where(carrying, force_low_N, 1.0), 1.0)
    if ratio.size and float(ratio.max()) > MAX_BAND_RATIO:
        k = int(np.argmax(ratio))
        out.append(f"the band spans a factor of {ratio[k]:.3g} ({force_low_N[k]:.4g}-"
                   f"{force_high_N[k]:.4g} N at {elongation_mm[k]:.4g} mm): no spread of "
                   "specimens is that wide; the fitted specimens do not determine it (fewer "
                   "free scale parameters, or more specimens, in the population fit)")
    return out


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
    def end(v: float | None, fmt: str) -> str:
        return "open" if v is None else format(v, fmt)

    for n, p in pop["parameters"].items():
        mci, sci = p["median_ci95"], p["log_sd_ci95"]
        lines.append(f"    {n:<12} median {p['median']:.4g} {p['unit']} "
                     f"[{end(mci[0], '.4g')}, {end(mci[1], '.4g')}]   log-SD "
                     f"{p['log_sd']:.3f} [{end(sci[0], '.3f')}, {end(sci[1], '.3f')}]"
                     f"   (observed {p['observed_log_sd']:.3f}, estimation "
                     f"{p['mean_estimation_log_sd']:.3f})")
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


__all__ = ["METHOD", "SCALE_PARAMETERS", "fit_population",
           "per_specimen_table", "population_band", "population_report"]
