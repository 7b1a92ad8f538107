"""The global multi-rate fit (SPEC §5): :func:`fit` with multi-start."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from scipy import stats as sps
from scipy.optimize import least_squares

from ..errors import FitError
from ..io.study import Study
from ..models.base import Model, get_model
from ..properties import CurveAnalysis, analyze_study
from .curves import FitCurve, paper_curves, prepare_curves
from .problem import _goodness, _Problem, _weights
from .result import FitResult
from .uncertainty import CORRELATION_WARN, _bootstrap, _combinations, interval


def fit(data: Study | Sequence[FitCurve], model: str | type[Model] = "devita-slaughter", *,
        max_strain: float = 0.3, mode: str = "specimen", rate: str = "auto",
        fixed: Mapping[str, float] | None = None, initial: Mapping[str, float] | None = None,
        bounds: Mapping[str, tuple[float, float]] | None = None, weights: Any = "curve",
        n_starts: int = 1, bootstrap: int = 0, seed: int = 0, workers: int = 2,
        analyses: Sequence[CurveAnalysis] | None = None, paper_length_mm: float = 30.0,
        max_points_per_curve: int | None = 500, max_nfev: int = 400,
        population: bool = False, per_specimen: bool = False) -> FitResult:
    """Fit one parameter set of ``model`` to curves at several strain rates at once.

    Parameters
    ----------
    data : Study or list of FitCurve
    model : str or Model class
        Registered name (``devita-slaughter``, ``qlv``, ``blankevoort``, ``exponential``).
    max_strain : float
        Engineering-strain cut-off ΔL/L0 (default 0.3, as the reference study).
    mode : {"specimen", "paper"}
        ``specimen``: every curve with its own area and length; ``paper``: the average
        curve per rate with the study-average area and L0 = 30 mm (Marieswaran 2021).
    rate : {"auto", "measured", "crosshead"}
        Strain-rate definition (see :func:`prepare_curves`).
    fixed, initial, bounds : mapping, optional
        Fixed parameter values, starting values, (lower, upper) bounds.
    weights : "curve", "point" or mapping
        ``curve`` (default): each curve has equal total weight; ``point``: every sample
        equal; a mapping of specimen, group or rate label to a relative curve weight.
    n_starts : int
        Multi-start: extra starts drawn by Latin hypercube within ×/÷10 of the start.
    bootstrap : int
        Number of specimen resamples (stratified by group) for percentile intervals.
    max_points_per_curve : int or None
        Thin each specimen curve to this many samples after computing its rate.
    max_nfev : int
        Evaluation budget per start; a fit that exhausts it says so (not converged).
    population : bool
        After the global fit, fit shared shape and per-specimen scale parameters and
        describe their spread (see :mod:`ligfit.fitting.population`).
    per_specimen : bool
        After the global fit, fit every specimen's curves on their own (e.g. the ramps of a
        multi-ramp record) and report the parameter table and its spread in ``specimens``
        and ``settings["per_specimen"]`` (see :func:`ligfit.fitting.population.per_specimen`).
    """
    cls = get_model(model) if isinstance(model, str) else model
    if not 0 < max_strain <= 5:
        raise FitError(f"max_strain must be in (0, 5]; found {max_strain}")
    if isinstance(data, Study):
        res = list(analyses) if analyses is not None else analyze_study(data)
        if mode == "paper":
            curves = paper_curves(data, res, max_strain, paper_length_mm)
        elif mode == "specimen":
            curves = prepare_curves(data, res, max_strain, rate, max_points_per_curve,
                                    history=cls.has_memory)
        else:
            raise FitError(f"mode must be 'specimen' or 'paper'; found '{mode}'")
    else:
        curves = list(data)
    if not curves:
        raise FitError("no curves to fit")
    fixed = dict(fixed or {})
    names = cls.parameter_names()
    for k in list(fixed) + list(initial or {}) + list(bounds or {}):
        if k not in names:
            raise FitError(f"'{k}' is not a parameter of {cls.name}; its parameters are "
                           f"{', '.join(names)}")
    free = [n for n in names if n not in fixed]
    table = {p.name: p for p in cls.parameter_table}
    start = {p.name: p.default for p in cls.parameter_table}
    start.update(initial or {})
    start.update(fixed)
    w = _weights(curves, weights)
    prob = _Problem(cls, curves, free, fixed, w)
    lo = np.array([(bounds or {}).get(n, (table[n].lower, table[n].upper))[0] for n in free])
    hi = np.array([(bounds or {}).get(n, (table[n].lower, table[n].upper))[1] for n in free])
    for n, a, b in zip(free, lo, hi, strict=True):
        if not table[n].lower <= a < b <= table[n].upper:
            raise FitError(f"bounds of {n} must satisfy {table[n].lower:g} <= low < high <= "
                           f"{table[n].upper:g}; found ({a:g}, {b:g}); narrow them")
    tlo = np.where(prob.log, np.log(np.maximum(lo, 1e-300)), lo)
    thi = np.where(prob.log, np.log(hi), hi)
    theta0 = np.clip(prob.to_theta(start), tlo + 1e-9, thi - 1e-9)
    starts = [theta0]
    if n_starts > 1:
        qmc = sps.qmc.LatinHypercube(d=len(free), seed=seed).random(n_starts - 1)
        span = np.where(prob.log, math.log(10.0), np.maximum(np.abs(theta0), 1.0))
        for row in qmc:
            starts.append(np.clip(theta0 + (2 * row - 1) * span, tlo + 1e-9, thi - 1e-9))
    best = None
    for th in starts:
        sol = least_squares(prob.residuals, th, jac=prob.jacobian, bounds=(tlo, thi),
                            method="trf", x_scale="jac", xtol=1e-10, ftol=1e-10, gtol=1e-10,
                            max_nfev=max_nfev)
        if best is None or sol.cost < best.cost:
            best = sol
    assert best is not None
    result = _summarise(prob, best, cls, curves, free, fixed, max_strain, mode, rate, weights)
    if bootstrap:
        _bootstrap(result, prob, curves, cls, free, fixed, best.x, tlo, thi, w, bootstrap, seed,
                   workers)
    if population:
        if mode == "paper":
            raise FitError("a population fit needs the specimens' own curves; use "
                           "mode='specimen'")
        from .population import fit_population

        return fit_population(result, curves, fixed=fixed)
    if per_specimen:
        from .population import fit_per_specimen

        fit_per_specimen(result, curves, fixed=fixed, bounds=bounds, max_strain=max_strain,
                         n_starts=n_starts, seed=seed, max_nfev=max_nfev)
    return result


def _summarise(prob: _Problem, sol: Any, cls: type[Model], curves: Sequence[FitCurve],
               free: list[str], fixed: dict[str, float], max_strain: float, mode: str,
               rate: str, weights: Any) -> FitResult:
    m = prob.model(sol.x)
    yhat = prob.predict(m)
    r = prob.w * (yhat - prob.F)
    N, k = len(r), len(free)
    dof = max(N - k, 1)
    s2 = float(r @ r) / dof
    Jp = prob.jac_params(m)
    u, sv, vt = np.linalg.svd(Jp, full_matrices=False)
    cond = float(sv[0] / sv[-1]) if sv[-1] > 0 else float("inf")
    inv_sv2 = np.where(sv > sv[0] * 1e-14, 1.0 / sv**2, 0.0)
    cov = (vt.T * inv_sv2) @ vt * s2
    se = np.sqrt(np.maximum(np.diag(cov), 0.0))
    tq = float(sps.t.ppf(0.975, dof))
    vals = m.values()
    table = {p.name: p for p in cls.parameter_table}
    params: dict[str, dict[str, Any]] = {}
    for name in cls.parameter_names():
        if name in fixed:
            params[name] = {"value": vals[name], "stderr": 0.0, "ci95": [vals[name]] * 2,
                            "unit": table[name].unit, "fixed": True}
        else:
            i = free.index(name)
            v = vals[name]
            params[name] = {"value": v, "stderr": float(se[i]),
                            "ci95": interval(v, float(se[i]), tq, bool(prob.log[i])),
                            "unit": table[name].unit, "fixed": False}
    with np.errstate(invalid="ignore", divide="ignore"):
        corr = cov / np.outer(se, se)
    correlation = {a: {b: float(corr[i, j]) for j, b in enumerate(free)}
                   for i, a in enumerate(free)}
    warn: list[str] = []
    vals_free = np.array([vals[n] for n in free])
    rel_se = np.abs(se) / np.where(vals_free != 0, np.abs(vals_free), 1.0)
    unidentifiable = False
    for i, a in enumerate(free):
        for j in range(i + 1, k):
            r_ij = corr[i, j]
            if abs(r_ij) < CORRELATION_WARN:
                continue
            if abs(r_ij) >= 0.999 or max(rel_se[i], rel_se[j]) > 0.1:
                unidentifiable = True
                warn.append(f"{a} and {free[j]} are not separately identifiable: correlation "
                            f"{r_ij:+.3f}")
            else:
                warn.append(f"{a} and {free[j]} are strongly correlated ({r_ij:+.3f}) but each "
                            f"is determined (relative SE {rel_se[i]:.1%}, {rel_se[j]:.1%})")
    if cond > 1e8:
        unidentifiable = True
        warn.append(f"the Jacobian is ill-conditioned (condition number {cond:.2g})")
    scale = np.where(prob.log, vals_free, 1.0)
    cov_log = cov / np.outer(scale, scale)
    combos, notes = _combinations(m, cov_log, free, max_strain) if unidentifiable else ([], [])
    warn.extend(notes)
    if not sol.success:
        warn.append(f"the optimiser did not converge: {sol.message}")
    for p_name in free:
        p = table[p_name]
        v = vals[p_name]
        if np.isclose(v, p.lower, rtol=1e-6) or np.isclose(v, p.upper, rtol=1e-6):
            warn.append(f"{p_name} is at its bound ({v:g}); its interval is not meaningful")
    curve_rows = []
    for c, a, b in zip(curves, prob.bounds_idx[:-1], prob.bounds_idx[1:], strict=True):
        g = _goodness(prob.F[a:b], yhat[a:b])
        curve_rows.append({"specimen": c.specimen, "group": c.group,
                           "strain_rate_per_s": c.strain_rate_per_s, **g,
                           "rate_definition": c.rate_definition,
                           **({"protocol": c.protocol} if c.protocol != "ramp" else {}),
                           **({"ramp": c.ramp} if c.ramp is not None else {})})
    good = _goodness(prob.F, yhat)
    rss = float(r @ r)
    aic = N * math.log(rss / N) + 2 * k if rss > 0 else float("-inf")
    bic = N * math.log(rss / N) + k * math.log(N) if rss > 0 else float("-inf")
    rdefs = sorted({c.rate_definition for c in curves})
    settings = {"max_strain": max_strain, "mode": mode,
                "rate_definition": rdefs[0] if len(rdefs) == 1 else "mixed",
                "rate_option": rate, "weights": weights if isinstance(weights, str) else
                dict(weights), "fixed": sorted(fixed), "optimizer": "scipy least_squares (trf)",
                "strain_measure": "log strain ln(1 + dL/L0); cut-off on dL/L0",
                "reference_area_mm2": float(np.mean([c.area_mm2 for c in curves])),
                "reference_length_mm": float(np.mean([c.length_mm for c in curves])),
                "rates_per_s": sorted({float(c.strain_rate_per_s) for c in curves})}
    return FitResult(model=m, parameters=params, correlation=correlation, goodness=good,
                     curves=curve_rows, settings=settings, success=bool(sol.success),
                     message=str(sol.message), nfev=int(sol.nfev), aic=aic, bic=bic,
                     condition_number=cond, warnings=warn, combinations=combos,
                     data=list(curves))
