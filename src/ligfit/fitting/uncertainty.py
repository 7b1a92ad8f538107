"""Uncertainty of a fit: asymptotic intervals, best-determined combinations, bootstrap."""

from __future__ import annotations

import math
from collections.abc import Sequence
from concurrent.futures import ProcessPoolExecutor
from typing import Any

import numpy as np
from scipy.optimize import least_squares

from ..models.base import Model
from .curves import FitCurve
from .problem import _Problem
from .result import FitResult

CORRELATION_WARN = 0.95


def interval(value: float, stderr: float, t_quantile: float, positive: bool) -> list[float]:
    """Asymptotic interval: value ± t·SE, or value ×/÷ exp(t·SE/value) for a positive parameter.

    An undetermined positive parameter gets [0, inf] (written as [0, null] in JSON).
    """
    if positive and value > 0:
        with np.errstate(over="ignore"):
            f = float(np.exp(t_quantile * stderr / value))
        return [value / f, value * f]
    return [value - t_quantile * stderr, value + t_quantile * stderr]



def _combinations(model: Model, cov_log: np.ndarray, free: list[str],
                  max_strain: float) -> tuple[list[dict[str, Any]], list[str]]:
    out: list[dict[str, Any]] = []
    notes: list[str] = []
    vals = model.values()
    if model.name == "devita-slaughter" and {"alpha", "K_MPa", "eta_MPa_s"} <= set(vals):
        b = vals["beta"]
        frac = float(model.recruited_fraction(np.log1p(max_strain)))  # type: ignore[attr-defined]
        idx = {n: i for i, n in enumerate(free)}
        for top in ("K_MPa", "eta_MPa_s"):
            g = np.zeros(len(free))
            if top in idx:
                g[idx[top]] = 1.0
            if "alpha" in idx:
                g[idx["alpha"]] = -b
            if "beta" in idx:
                g[idx["beta"]] = -b * math.log(vals["alpha"])
            var = float(g @ cov_log @ g)
            v = vals[top] / vals["alpha"] ** b
            out.append({"expression": f"{top} / alpha^{b:.3g}", "value": v,
                        "stderr": v * math.sqrt(max(var, 0.0)),
                        "relative_stderr": math.sqrt(max(var, 0.0))})
        if frac < 0.5:  # the small-recruitment regime of SPEC §4
            notes.append(f"only {frac:.1%} of fibres are recruited at {max_strain:.0%} strain, "
                         "so the data constrain mainly K/alpha^beta and eta/alpha^beta (see "
                         "'well determined'); alpha and K are not determined separately")
    return out, notes



def _refit(args: tuple[Any, ...]) -> np.ndarray:
    cls, curves, free, fixed, theta, tlo, thi, w = args
    prob = _Problem(cls, curves, free, fixed, w)
    sol = least_squares(prob.residuals, theta, jac=prob.jacobian, bounds=(tlo, thi),
                        method="trf", x_scale="jac", max_nfev=500)
    return np.array([prob.to_params(sol.x)[n] for n in free])


def _bootstrap(result: FitResult, prob: _Problem, curves: Sequence[FitCurve], cls: type[Model],
               free: list[str], fixed: dict[str, float], theta: np.ndarray, tlo: np.ndarray,
               thi: np.ndarray, w: np.ndarray, B: int, seed: int, workers: int) -> None:
    rng = np.random.default_rng(seed)
    by_group: dict[str, list[int]] = {}
    for i, c in enumerate(curves):
        by_group.setdefault(c.group, []).append(i)
    jobs = []
    for _ in range(B):
        idx = np.concatenate([rng.choice(v, size=len(v), replace=True)
                              for v in by_group.values()])
        jobs.append((cls, [curves[i] for i in idx], free, fixed, theta, tlo, thi, w[idx]))
    if workers > 1:
        with ProcessPoolExecutor(max_workers=workers) as ex:
            draws = np.array(list(ex.map(_refit, jobs, chunksize=max(1, B // (4 * workers)))))
    else:
        draws = np.array([_refit(j) for j in jobs])
    for i, n in enumerate(free):
        lo, hi = np.percentile(draws[:, i], [2.5, 97.5])
        result.parameters[n]["bootstrap_ci95"] = [float(lo), float(hi)]
        result.parameters[n]["bootstrap_stderr"] = float(np.std(draws[:, i], ddof=1))
    result.settings["bootstrap"] = {"resamples": B, "seed": seed,
                                    "scheme": "specimens resampled within each group"}
