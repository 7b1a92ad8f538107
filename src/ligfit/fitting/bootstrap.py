"""Specimen bootstrap of a fit: percentile intervals from refits of resampled specimens.

Specimens are resampled with replacement within each (group, rate) cell
(:func:`resampling_cells`, widened to the distinct rates, or refused, when a cell holds one
specimen); each resample is refitted from the fit's optimum (in paper mode after rebuilding
the average curves), across the worker pool (:mod:`ligfit.core.parallel`).  The 2.5 and 97.5 %
percentiles of the converged refits are the interval; an interval no resample spread is open,
and one that reaches a bound of the search is said to be undetermined there.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
from scipy.optimize import least_squares

from ..core.constants import MIN_BOOTSTRAP
from ..core.errors import FitError
from ..core.parallel import current, pool
from ..core.threads import single_blas_thread
from ..models.base import Model
from .conditions import BootstrapRecord
from .curves import FitCurve, average_fit_curves, cell_of
from .design import at_bound, design_of
from .problem import _Problem, _weights
from .result import FitResult
from .uncertainty import MAX_SLACK_FRACTION


@dataclass(frozen=True)
class Resampling:
    """What every refit of a specimen bootstrap shares: the fit's problem without its curves.

    Attributes
    ----------
    cls : Model class
        The model.
    free : list of str
        Free model parameters.
    fixed : dict
        Held parameters (their units).
    theta : ndarray
        The fit's optimum θ (log scale where a parameter is positive): each refit starts
        there.
    tlo, thi : ndarray
        Bounds of θ.
    weights : "curve", "point" or mapping
        Curve weights, as :func:`ligfit.fitting.fit` (computed for each resample's curves).
    slack : bool
        Whether a slack (mm) per curve is fitted (``origin='fit'``).
    """

    cls: type[Model]
    free: list[str]
    fixed: dict[str, float]
    theta: np.ndarray
    tlo: np.ndarray
    thi: np.ndarray
    weights: Any
    slack: bool

    def job(self, sample: list[FitCurve]) -> tuple[Any, ...]:
        """The picklable arguments of :func:`_refit` for the resample ``sample``."""
        return (self.cls, sample, self.free, self.fixed, self.theta, self.tlo, self.thi,
                _weights(sample, self.weights), self.slack)


def _refit(args: tuple[Any, ...]) -> tuple[np.ndarray, bool]:
    """:func:`_refit_one` with one BLAS thread (run in the helper processes)."""
    with single_blas_thread():
        return _refit_one(args)


def _refit_one(args: tuple[Any, ...]) -> tuple[np.ndarray, bool]:
    """Refit one resample (``args``: :meth:`Resampling.job`); its free parameters' values
    (their units) and whether the optimiser converged.  Slacks start from zero."""
    cls, curves, free, fixed, theta, tlo, thi, w, slack = args
    prob = _Problem(cls, curves, free, fixed, w, slack)
    th = np.asarray(theta, float)
    if slack:  # a resample's curves are other curves: their slacks start from zero
        k = len(free)
        smax = np.array([max(MAX_SLACK_FRACTION * float(np.ptp(c.elongation_mm)), 1e-6)
                         for c in curves])
        th = np.concatenate([th[:k], np.zeros(len(curves))])
        tlo = np.concatenate([tlo[:k], np.zeros(len(curves))])
        thi = np.concatenate([thi[:k], smax])
    sol = least_squares(prob.residuals, np.clip(th, tlo + 1e-12, thi - 1e-12),
                        jac=prob.jacobian, bounds=(tlo, thi), method="trf", x_scale="jac",
                        max_nfev=500)
    return np.array([prob.to_params(sol.x)[n] for n in free]), bool(sol.success)


def bootstrap(result: FitResult, refit: Resampling, curves: Sequence[FitCurve],
              specimen_curves: Sequence[FitCurve] | None, B: int, seed: int, workers: int | None,
              paper: dict[str, Any] | None = None) -> FitResult:
    """A new result with percentile intervals from ``B`` specimen resamples.

    Specimens are resampled with replacement within each (group, rate) cell.  In paper mode
    (``specimen_curves`` and ``paper`` given) each resample rebuilds the average curves from
    its specimens before refitting; otherwise the resampled specimen curves are refitted.

    Parameters
    ----------
    result : FitResult
        The fit whose parameters get bootstrap intervals.
    refit : Resampling
        The fit's problem each resample is refitted with.
    curves : list of FitCurve
        The fitted curves.
    specimen_curves : list of FitCurve or None
        Paper mode: the specimen curves averaged.
    B : int
        Resamples (at least :data:`~ligfit.core.constants.MIN_BOOTSTRAP`).
    seed : int
        Random seed.
    workers : int or None
        Processes for the refits: None, the pool of the run
        (:func:`ligfit.core.parallel.current`, this process alone outside one); 1, this
        process; more, a pool of that many started for them.
    paper : dict, optional
        Paper mode's average-curve settings (``max_strain``, ``length_mm`` in mm,
        ``area_mm2`` in mm², ``n`` grid points).
    """
    if B < MIN_BOOTSTRAP:
        raise FitError(f"bootstrap needs at least {MIN_BOOTSTRAP} resamples for a 95 % "
                       f"interval; found {B}; use --bootstrap 200 (or 0 for none)")
    pool = list(specimen_curves) if specimen_curves is not None else list(curves)
    cells, widened = resampling_cells(pool, paper is not None)
    jobs = [refit.job(sample) for sample in _resamples(pool, cells, B, seed, paper)]
    free = refit.free
    outs = _refit_all(jobs, workers)
    draws = np.array([o[0] for o in outs])
    ok = np.array([o[1] for o in outs])
    use = draws[ok] if ok.sum() >= MIN_BOOTSTRAP else draws
    params = dict(result.parameters)
    for i, n in enumerate(free):
        lo, hi = np.percentile(use[:, i], [2.5, 97.5])
        params[n] = replace(params[n], bootstrap_ci95=[float(lo), float(hi)],
                            bootstrap_stderr=float(np.std(use[:, i], ddof=1)))
    scheme, warnings = _scheme(result.warnings, widened, paper is not None)
    settings = result.settings.replace(bootstrap=BootstrapRecord(
        resamples=B, converged=int(ok.sum()), seed=seed, scheme=scheme))
    warnings += _no_spread(params, free, use)
    if ok.sum() < B:
        warnings.append(f"bootstrap: {int(ok.sum())} of {B} refits converged"
                        + ("; intervals from the converged ones" if ok.sum() >= MIN_BOOTSTRAP
                           else "; intervals from all refits"))
    warnings += _at_search_bounds(params, refit.cls, free, refit.tlo, refit.thi, use)
    return replace(result, parameters=params, settings=settings, warnings=warnings)


def _resamples(pool: Sequence[FitCurve], cells: Sequence[Sequence[int]], B: int, seed: int,
               paper: dict[str, Any] | None) -> list[list[FitCurve]]:
    """``B`` resamples of ``pool``: its specimens drawn with replacement within each cell
    (indices into ``pool``), in paper mode rebuilt into average curves."""
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(B):
        idx = np.concatenate([rng.choice(v, size=len(v), replace=True) for v in cells])
        sample = [pool[i] for i in idx]
        if paper is not None:
            sample = average_fit_curves(sample, paper["max_strain"], paper["length_mm"],
                                        paper["area_mm2"], paper["n"])
        out.append(sample)
    return out


def _refit_all(jobs: list[tuple[Any, ...]], workers: int | None
               ) -> list[tuple[np.ndarray, bool]]:
    """Every refit of ``jobs`` (:func:`_refit`), in order: across the pool of the run
    (:func:`ligfit.core.parallel.current`; ``workers`` None), in this process (1), or in a
    pool of ``workers`` processes started for them."""
    if workers is None:
        return current().map(_refit, jobs, desc="bootstrap refits", unit="resample")
    if workers > 1 and len(jobs) > 1:
        with pool(jobs=workers) as p:
            return p.map(_refit, jobs, desc="bootstrap refits", unit="resample")
    return [_refit(j) for j in jobs]


def _scheme(warnings: Sequence[str], widened: str, paper: bool) -> tuple[str, list[str]]:
    """The resampling scheme in words, and the fit's ``warnings`` with why the cells were
    widened (``widened``: '' when they were not)."""
    scheme = ("specimens resampled within each (group, rate); average curves rebuilt from "
              "each resample" if paper else
              "specimens resampled within each (group, rate)")
    out = list(warnings)
    if widened:
        scheme = ("specimens resampled within each distinct rate (rates within 10 % or from "
                  "one crosshead speed merged, groups pooled)")
        out.append(f"bootstrap: {widened}; the specimens were resampled within each "
                   "distinct rate instead (groups pooled), so the intervals include the "
                   "spread between those cells")
    return scheme, out


def _no_spread(params: dict[str, Any], free: list[str], use: np.ndarray) -> list[str]:
    """Open the bootstrap interval (in ``params``) of each parameter every resample gave the
    same value, and say so."""
    warnings = []
    for i, n in enumerate(free):
        if np.ptp(use[:, i]) <= 1e-12 * max(abs(float(np.median(use[:, i]))), 1e-300):
            # every resample gave the same value: no spread was measured, the interval is open
            params[n] = replace(params[n], bootstrap_ci95=[None, None])
            warnings.append(f"bootstrap: every resample gave {n} = {float(use[0, i]):.4g}, so "
                            "the resamples measure no spread of it: its bootstrap interval "
                            "is open")
    return warnings


def _at_search_bounds(params: dict[str, Any], cls: type[Model], free: list[str],
                      tlo: np.ndarray, thi: np.ndarray, use: np.ndarray) -> list[str]:
    """A warning for each parameter whose refits end at a bound of the search (θ bounds
    ``tlo``, ``thi``) in at least 2.5 % of the resamples ``use``: its percentile interval
    reaches that bound, a degenerate end rather than a measured spread."""
    k = len(free)
    lo_nat, hi_nat = _natural(cls, free, tlo[:k]), _natural(cls, free, thi[:k])
    table = {p.name: p for p in cls.parameter_table}
    warnings = []
    for i, n in enumerate(free):
        at = sum(at_bound(float(v), float(lo_nat[i]), float(hi_nat[i]), table[n].default)
                 is not None for v in use[:, i])
        ci = params[n].bootstrap_ci95 or [float("nan")] * 2
        if at >= max(1, int(0.025 * len(use))):
            # an interval opened by _no_spread (every resample at one value) has no ends
            ends = ("is open" if None in ci else
                    f"[{ci[0]:.4g}, {ci[1]:.4g}] reaches that bound: its end there is not "
                    "determined by the data")
            warnings.append(f"bootstrap: {n} ends at a bound of its search in {at} of "
                            f"{len(use)} resamples, so its bootstrap interval {ends}")
    return warnings


def resampling_cells(pool: Sequence[FitCurve], paper: bool = False
                     ) -> tuple[list[list[int]], str]:
    """The cells a specimen bootstrap resamples within, and why they were widened ('').

    Cells are the (group, rate) cells of ``pool``.  When one holds a single specimen, every
    resample of it is the original (a zero-width interval, as ``bootstrap [3488, 3488]``), so
    the cells are widened to the distinct rates of :func:`.design.design_of` (groups pooled)
    when each of those holds at least two specimens; otherwise, and in paper mode (whose
    average curves are rebuilt per cell), the bootstrap is refused with a
    :class:`~ligfit.core.errors.FitError`."""
    design = design_of(pool)
    cells: dict[tuple[str, float], list[int]] = {}
    for i, c in enumerate(pool):
        cells.setdefault(cell_of(c), []).append(i)
    single = design.one_specimen_cells
    if not single:
        return list(cells.values()), ""
    listed = ", ".join(f"{r:g} 1/s" if g == f"{r:g}" else f"{g} at {r:g} 1/s"
                       for g, r in single[:6]) + (
        f" and {len(single) - 6} more" if len(single) > 6 else "")
    what = (f"{len(single)} of the {len(cells)} (group, rate) cells hold one specimen "
            f"({listed}), so every resample of them is the original and would give a "
            "zero-width interval")
    thin = design.one_specimen_rates
    if paper or thin:
        why = ("paper mode rebuilds each cell's average curve from its own specimens"
               if paper and not thin else
               "the distinct rate(s) " + ", ".join(r.label for r in thin)
               + " hold one specimen even with the groups pooled")
        raise FitError(f"bootstrap: {what}; {why}: a specimen bootstrap needs at least two "
                       "specimens per rate; test more specimens, or drop --bootstrap (use the "
                       "asymptotic or --intervals profile intervals)")
    widened = [[i for i, c in enumerate(pool) if r.contains(float(c.strain_rate_per_s))]
               for r in design.rates]
    return widened, what


def _natural(cls: type[Model], free: list[str], theta: np.ndarray) -> np.ndarray:
    """θ (the optimiser's scale: log for positive parameters) back to the parameters' own
    values, with ±inf kept."""
    table = {p.name: p for p in cls.parameter_table}
    out = np.empty(len(free))
    for i, n in enumerate(free):  # log scale exactly where _Problem uses it (lower > 0)
        t = float(theta[i])
        out[i] = math.exp(t) if table[n].lower > 0 and np.isfinite(t) else t
    return out
