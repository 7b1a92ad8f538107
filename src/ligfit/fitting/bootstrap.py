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
from typing import TYPE_CHECKING, Any

import numpy as np
from scipy.optimize import least_squares

from ..core.constants import DEFAULT_BOOTSTRAP, MIN_BOOTSTRAP
from ..core.errors import FitError
from ..core.parallel import current
from ..core.parallel import pool as worker_pool
from ..core.threads import single_blas_thread
from .conditions import BootstrapRecord
from .curves import average_fit_curves, cell_of
from .design import at_bound, design_of
from .problem import _Problem, _weights
from .robust import robust_covariance
from .uncertainty import MAX_SLACK_FRACTION

if TYPE_CHECKING:  # annotations only (issue 38: the import chain)
    from ..models.base import Model
    from .curves import FitCurve
    from .result import FitResult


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


def _refit(args: tuple[Any, ...]) -> tuple[np.ndarray, bool, np.ndarray]:
    """:func:`_refit_one` with one BLAS thread (run in the helper processes)."""
    with single_blas_thread():
        return _refit_one(args)


def _refit_one(args: tuple[Any, ...]) -> tuple[np.ndarray, bool, np.ndarray]:
    """Refit one resample (``args``: :meth:`Resampling.job`); its free parameters' values
    (their units), whether the optimiser converged, and their cluster-robust standard
    errors (their units; NaN where the resample has too few specimens for them), each drawn
    curve its own cluster.  Slacks
    start from zero."""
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
    k = len(free)
    se = np.full(k, np.nan)
    if k:
        J = prob.jacobian(sol.x)  # θ scale
        rob = robust_covariance(J, prob.residuals(sol.x), prob.cid,
                                np.arange(len(curves)), k)
        if rob is not None:  # θ scale to the parameters' own
            # exp only of the log-scaled entries (a linear one of 1e3 overflowed, unused)
            x = np.asarray(sol.x[:k], float)
            se = np.sqrt(np.maximum(np.diag(rob.cov)[:k], 0.0)) \
                * np.where(prob.log, np.exp(np.where(prob.log, x, 0.0)), 1.0)
    return np.array([prob.to_params(sol.x)[n] for n in free]), bool(sol.success), se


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
    ses = np.array([o[2] for o in outs])
    pick = ok if ok.sum() >= MIN_BOOTSTRAP else np.ones(len(ok), bool)
    use, use_se = draws[pick], ses[pick]
    params = dict(result.parameters)
    for i, n in enumerate(free):
        lo, hi = np.percentile(use[:, i], [2.5, 97.5])
        stud = _studentized(params[n], refit.cls, n, use[:, i], use_se[:, i])
        params[n] = replace(params[n], bootstrap_ci95=[float(lo), float(hi)],
                            bootstrap_studentized_ci95=stud, bootstrap_method="percentile",
                            bootstrap_stderr=float(np.std(use[:, i], ddof=1)))
    scheme, warnings = _scheme(result.warnings, widened, paper is not None)
    warnings += _stability(params, free, use, B)
    warnings += _calibration(pool)
    settings = result.settings.replace(bootstrap=BootstrapRecord(
        resamples=B, converged=int(ok.sum()), seed=seed, scheme=scheme))
    warnings += _no_spread(params, free, use)
    if ok.sum() < B:
        warnings.append(f"bootstrap: {int(ok.sum())} of {B} refits converged"
                        + ("; intervals from the converged ones" if ok.sum() >= MIN_BOOTSTRAP
                           else "; intervals from all refits"))
    warnings += _at_search_bounds(params, refit.cls, free, refit.tlo, refit.thi, use)
    return replace(result, parameters=params, settings=settings, warnings=warnings)


def _studentized(p: Any, cls: type[Model], name: str, draws: np.ndarray, se: np.ndarray
                 ) -> list[float | None] | None:
    """The bootstrap-t 95 % interval (``bootstrap_studentized_ci95``) of parameter ``name``
    (record ``p`` of the fit), or None without cluster-robust standard errors (fit or
    resamples).

    On the scale of the parameter's domain (``p.scale``: log, logit or linear, as its
    asymptotic interval), u = h(value), t*_b = (u*_b − û) / se*_b for every resample and the
    interval is [û − t*_(0.975) ŝe, û − t*_(0.025) ŝe], ŝe the fit's cluster-robust standard
    error, both carried to that scale by the delta method (Efron & Tibshirani 1993, §12.5;
    Hall 1992): second-order accurate where the percentile interval is first-order.  Back on
    the natural scale it stays inside the domain; an end beyond it is open."""
    q = {x.name: x for x in cls.parameter_table}[name]
    lo, hi = q.lower, q.upper
    value = float(p.value)
    scale = p.scale if p.scale in ("log", "logit") else "linear"
    if scale == "log" and not value > 0:
        scale = "linear"
    if scale == "logit" and not lo < value < hi:
        scale = "linear"

    def h(x: np.ndarray) -> np.ndarray:
        with np.errstate(divide="ignore", invalid="ignore"):
            if scale == "log":
                return np.log(x)
            if scale == "logit":
                return np.log((x - lo) / (hi - x))
            return x

    def dh(x: np.ndarray) -> np.ndarray:
        with np.errstate(divide="ignore", invalid="ignore"):
            if scale == "log":
                return 1.0 / x
            if scale == "logit":
                return (hi - lo) / ((x - lo) * (hi - x))
            return np.ones_like(x)

    u_b, se_b = h(draws), se * dh(draws)
    ok = np.isfinite(u_b) & np.isfinite(se_b) & (se_b > 0)
    v = np.array([value])
    u, se_fit = float(h(v)[0]), float(p.stderr * dh(v)[0])
    if p.robust_ci95 is None or ok.sum() < MIN_BOOTSTRAP or not (
            math.isfinite(u) and math.isfinite(se_fit) and se_fit > 0):
        return None
    t = (u_b[ok] - u) / se_b[ok]
    q_lo, q_hi = np.percentile(t, [2.5, 97.5])
    ends = [u - q_hi * se_fit, u - q_lo * se_fit]

    def back(x: float) -> float | None:
        if scale == "log":
            y = math.exp(x) if x < 700 else math.inf
        elif scale == "logit":
            y = lo + (hi - lo) / (1.0 + math.exp(-x)) if x > -700 else lo
        else:
            y = x
        return y if math.isfinite(y) and lo <= y <= hi else None

    return [back(ends[0]), back(ends[1])]


#: a bootstrap end is called unstable when its Monte Carlo standard error exceeds this
#: fraction of the interval's half-width
UNSTABLE_END = 0.1


def _stability(params: dict[str, Any], free: list[str], draws: np.ndarray, B: int
               ) -> list[str]:
    """A warning when an end of a bootstrap interval is not stable at ``B`` resamples: its
    Monte Carlo standard error, from the order statistics around the 2.5 and 97.5 %
    ranks (a binomial ±1 SE band of ranks), exceeds :data:`UNSTABLE_END` of the
    half-width."""
    worst = 0.0
    n = len(draws)
    if n < MIN_BOOTSTRAP:
        return []
    for i, name in enumerate(free):
        x = np.sort(draws[:, i])
        ci = params[name].bootstrap_ci95
        if not ci or None in ci or not ci[1] > ci[0]:
            continue
        half = 0.5 * (ci[1] - ci[0])
        for q in (0.025, 0.975):
            band = math.sqrt(n * q * (1 - q))
            lo = int(max(math.floor(n * q - band), 0))
            hi = int(min(math.ceil(n * q + band), n - 1))
            worst = max(worst, 0.5 * float(x[hi] - x[lo]) / half)
    if worst <= UNSTABLE_END:
        return []
    return [f"bootstrap: with {B} resamples the interval ends are not stable (an end's Monte "
            f"Carlo error is up to {100 * worst:.0f} % of the interval's half-width); use "
            f"--bootstrap {DEFAULT_BOOTSTRAP}"]


#: measured coverage of the bootstrap's 95 % intervals (benchmarks/coverage.py, scenario
#: ``scatter``, 3 rates, B = 100, 60 studies each; docs/guide "Intervals that cover"): specimens
#: per rate -> (lowest coverage over the parameters, percentile; the same, studentized).
#: Both undercover at these sizes; the fewest specimens per rate at which they cover 90 %
#: is not known (more than the largest measured)
BOOTSTRAP_MEASURED = {4: (0.783, 0.667), 6: (0.867, 0.783)}


def _calibration(pool: Sequence[FitCurve]) -> list[str]:
    """A warning when the study has no more specimens per rate than the largest study size
    at which the bootstrap was measured to undercover (:data:`BOOTSTRAP_MEASURED`)."""
    design = design_of(pool)
    per_rate = min((len({c.specimen for c in pool if r.contains(float(c.strain_rate_per_s))})
                    for r in design.rates), default=0)
    if per_rate > max(BOOTSTRAP_MEASURED):
        return []
    size = min((k for k in BOOTSTRAP_MEASURED if k >= per_rate), default=max(BOOTSTRAP_MEASURED))
    pct, stud = BOOTSTRAP_MEASURED[size]
    return [f"bootstrap: {per_rate} specimen(s) per rate: its intervals are not calibrated at "
            f"this size; in simulation with {size} specimens per rate (3 rates) the 95 % "
            f"percentile interval covered the truth in as few as {100 * pct:.0f} % of studies "
            f"(studentized: {100 * stud:.0f} %); read ci95 (cluster-robust by specimen), "
            "which covered at least 89 % there"]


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
               ) -> list[tuple[np.ndarray, bool, np.ndarray]]:
    """Every refit of ``jobs`` (:func:`_refit`), in order: across the pool of the run
    (:func:`ligfit.core.parallel.current`; ``workers`` None), in this process (1), or in a
    pool of ``workers`` processes started for them."""
    if workers is None:
        return current().map(_refit, jobs, desc="bootstrap refits", unit="resample")
    if workers > 1 and len(jobs) > 1:
        with worker_pool(jobs=workers) as p:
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
