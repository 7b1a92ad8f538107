"""Identifiability of a fit in words, from the singular values of its Jacobian.

The SVD of the Jacobian with columns scaled to relative changes (∂r/∂ln p) gives directions
in log-parameter space with standard errors σ/sᵢ.  A direction is *determined* when that
error is below :data:`DETERMINED_RELATIVE_SE` (10 %); the statement says how many of the free
parameters are determined and which move together along each undetermined direction
(components above :data:`DIRECTION_LOADING`).  A model's determined combinations
(:meth:`~ligfit.models.base.Model.determined_combinations`, e.g. K·ε̇^α) are reported with
their relative standard errors.  A parameter at a bound of its search, or a rate parameter
without two distinct rates (:mod:`.design`), is never called determined.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import TYPE_CHECKING, Any

import numpy as np

from ..core.formats import format_relative

if TYPE_CHECKING:  # annotations only (issue 38: the import chain)
    from ..models.base import Model
    from .design import Design

#: a direction (or combination) with relative standard error below this is "determined"
DETERMINED_RELATIVE_SE = 0.10
#: a parameter moves along an undetermined direction when its loading exceeds this
DIRECTION_LOADING = 0.3


def identifiability(J: np.ndarray, values: np.ndarray, free: list[str], s2: float,
                    model: Model, cov: np.ndarray, max_strain: float, n_rates: int,
                    design: Design | None = None
                    ) -> tuple[dict[str, Any], list[dict[str, Any]]]:
    """Statement in words from the SVD of the relative-scaled Jacobian, and determined combos.

    ``J`` holds ∂(weighted residual)/∂(parameter, natural scale) for the ``free`` model
    parameters only; ``cov`` their covariance.  ``design`` (:func:`.design.design_of`), when
    given, decides the number of distinct rates (rates within 10 % or from one crosshead speed
    are one) and which parameters are at a bound: a parameter at its bound, or a rate
    parameter without two distinct rates, is never called determined (nor is a combination
    holding it), whatever its standard error.

    Parameters
    ----------
    J : ndarray
        Jacobian (samples × free parameters), natural scale.
    values : ndarray
        The free parameters' values (their units).
    free : list of str
        Their names.
    s2 : float
        Residual variance (N², weighted).
    model : Model
        The fitted model.
    cov : ndarray
        Covariance of the free parameters (their units squared): the one the intervals
        stand on (cluster-robust for a fit over several specimens); the directions'
        relative standard errors are taken from it.
    max_strain : float
        The fit's cut-off (engineering strain), for the model's combinations.
    n_rates : int
        Distinct rates (overridden by ``design``).
    design : Design, optional
        The fit's design.

    Returns
    -------
    info : dict
        ``statement``, ``determined``, ``free``, ``singular_values``,
        ``direction_relative_se``, ``threshold_relative_se``.
    combos : list of dict
        Determined combinations: ``expression``, ``value``, ``stderr``,
        ``relative_stderr``.
    """
    k = len(free)
    if design is not None:
        n_rates = design.n_rates
    bound = dict(design.at_bound) if design is not None else {}
    rate_free = [n for n in model.rate_parameters if n in free] if n_rates < 2 else []
    # estimates the data cannot stand behind: at a bound, or a rate effect without rates
    loose = set(bound) | set(rate_free)
    scale = np.where(values != 0, np.abs(values), 1.0)
    Js = J * scale  # ∂r/∂ln p
    sigma = math.sqrt(max(s2, 0.0))
    if k == 0:
        return {"statement": "all parameters are fixed", "determined": 0, "free": 0}, []
    _, sv, vt = np.linalg.svd(Js, full_matrices=False)
    cov_log = cov / np.outer(scale, scale)
    with np.errstate(divide="ignore"):
        dir_se = np.where(sv > 0, sigma / np.where(sv > 0, sv, 1.0), np.inf)
    if not np.allclose(cov_log, 0.0):
        # each direction's relative SE from the covariance the intervals stand on (the
        # cluster-robust one where there is one; for white noise this is σ / s_i)
        along = np.sqrt(np.maximum(np.einsum("ij,jk,ik->i", vt, cov_log, vt), 0.0))
        dir_se = np.where(sv > sv[0] * 1e-14 if sv.size else False, along, np.inf)
    svd_determined = int(np.sum(dir_se < DETERMINED_RELATIVE_SE))
    rel_se = np.sqrt(np.maximum(np.diag(cov_log), 0.0))
    combos = determined_combinations(model, free, cov_log, max_strain, loose)
    alone = [n for n, r in zip(free, rel_se, strict=True)
             if r < DETERMINED_RELATIVE_SE and n not in loose]
    # a direction is not determined for a parameter the data cannot stand behind
    determined = min(svd_determined, k - len(loose & set(free)))
    if not loose and (determined == k or len(alone) == k):
        determined = k
        parts = [f"the data determine all {k} free parameters (each to better than "
                 f"{DETERMINED_RELATIVE_SE:.0%} relative standard error)"]
    else:
        parts = [_partly_determined(determined, free, alone, rel_se, combos)]
        parts += _undetermined_directions(vt, svd_determined, free, loose)
    vals = model.values()
    parts += [f"{n} is at its {bound[n]} bound ({vals[n]:.4g}), not determined: its standard "
              "error is a one-sided slope at the bound" for n in free if n in bound]
    if rate_free:
        why = (design.rate_statement() if design is not None else "") or \
            "one rate only: no rate spread"
        parts.append(f"{', '.join(rate_free)} is not determined by rate ({why})")
    info = {"statement": "; ".join(parts), "determined": determined, "free": k,
            "singular_values": [float(x) for x in sv],
            "direction_relative_se": [float(x) for x in dir_se],
            "threshold_relative_se": DETERMINED_RELATIVE_SE}
    return info, combos


def _combination_gradient(expo: Mapping[str, Any], vals: Mapping[str, float],
                          idx: Mapping[str, int], k: int) -> tuple[np.ndarray, float]:
    """∂ ln c / ∂ ln p over the ``k`` free parameters (positions ``idx``) of the combination
    c = ∏ pⁿ^e with exponents ``expo`` (a number, or (coefficient, parameter name) for
    coefficient × that parameter), and ln c itself."""
    g = np.zeros(k)
    lnv = 0.0
    for n, e in expo.items():
        if isinstance(e, tuple):
            coef, pname = e
            ev = coef * vals[pname]
            if pname in idx:  # d(ev ln p)/d ln(pname) = ev ln p
                g[idx[pname]] += ev * math.log(vals[n])
        else:
            ev = float(e)
        lnv += ev * math.log(vals[n])
        if n in idx:
            g[idx[n]] += ev
    return g, lnv


def determined_combinations(model: Model, free: list[str], cov_log: np.ndarray,
                            max_strain: float, loose: set[str]) -> list[dict[str, Any]]:
    """The model's combinations (:meth:`~ligfit.models.base.Model.determined_combinations`
    at ``max_strain``) whose relative standard error, from the covariance ``cov_log`` of the
    free parameters' logarithms, is below :data:`DETERMINED_RELATIVE_SE`; none that rests on
    a ``loose`` parameter (at a bound, or a rate effect without rates)."""
    vals = model.values()
    idx = {n: i for i, n in enumerate(free)}
    combos: list[dict[str, Any]] = []
    for expr, expo in model.determined_combinations(max_strain):
        if not set(expo) <= set(vals):
            continue
        if any(vals[n] <= 0 for n in expo):  # e.g. eta fixed at 0: no log-scale combination
            continue
        g, lnv = _combination_gradient(expo, vals, idx, len(free))
        if not np.any(g):
            continue
        if loose & (set(expo) | {e[1] for e in expo.values() if isinstance(e, tuple)}):
            continue  # rests on a parameter at a bound or a rate effect with no rate spread
        rse = math.sqrt(max(float(g @ cov_log @ g), 0.0))
        v = math.exp(lnv)
        if rse < DETERMINED_RELATIVE_SE:
            combos.append({"expression": expr, "value": v, "stderr": v * rse,
                           "relative_stderr": rse})
    return combos


def _partly_determined(determined: int, free: list[str], alone: list[str],
                       rel_se: np.ndarray, combos: list[dict[str, Any]]) -> str:
    """How many of the free parameters the data determine, and which parameters and
    combinations to better than 10 % (their relative standard errors)."""
    idx = {n: i for i, n in enumerate(free)}
    listed = [f"{n} ({format_relative(float(rel_se[idx[n]]))})" for n in alone]
    listed += [f"{c['expression']} ({format_relative(c['relative_stderr'])})" for c in combos]
    what = ("; determined to better than 10 %: " + ", ".join(listed)) if listed else \
        "; no single parameter or model combination is determined to 10 %"
    return (f"the data determine {determined} of the {len(free)} free parameters (as "
            f"independent combinations){what}")


def _undetermined_directions(vt: np.ndarray, svd_determined: int, free: list[str],
                             loose: set[str]) -> list[str]:
    """Per undetermined SVD direction (rows ``svd_determined`` on of ``vt``), which
    parameters cannot be separated or are not determined (each set said once; ``loose``
    parameters are said elsewhere)."""
    parts = []
    said: set[frozenset[str]] = set()
    for j in range(svd_determined, len(free)):
        order = np.argsort(-np.abs(vt[j]))
        movers = [free[i] for i in order if abs(vt[j, i]) > DIRECTION_LOADING
                  and free[i] not in loose]  # those are said below
        if frozenset(movers) in said:
            continue
        said.add(frozenset(movers))
        if len(movers) >= 2:
            names = ", ".join(movers[:-1]) + f" and {movers[-1]}"
            parts.append(f"{names} cannot be separated")
        elif movers:
            parts.append(f"{movers[0]} is not determined")
    return parts
