"""What a global fit is asked and the problem it solves, checked before any optimisation
(:func:`ligfit.fitting.fit`): :class:`FitOptions` (its options as one record),
:func:`prepare_fit` (curves by mode, free parameters, start values, weights, search bounds,
every input refused in the order a user meets it) and :func:`starting_points` (the
multi-start).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from ..core.constants import MAX_STRAIN_LIMIT
from ..core.errors import FitError
from ..io.study import Study
from ..models.base import get_model
from ..stats.distributions import latin_hypercube
from .bootstrap import resampling_cells
from .curves import (
    average_fit_curves,
    parse_origin,
    prepare_curves,
    specimen_curves_for_averaging,
    study_geometry,
)
from .problem import _Problem, _weights, weight_key_check
from .starts import start_values
from .uncertainty import MAX_SLACK_FRACTION

if TYPE_CHECKING:  # annotations only (issue 38: the import chain)
    from ..models.base import Model
    from ..properties.curve_analysis import CurveAnalysis
    from .curves import FitCurve


@dataclass(frozen=True)
class FitOptions:
    """What :func:`fit` was asked to do, as one checked record (the keyword arguments of
    :func:`fit`, which travel together through preparation, solving and summary).

    Attributes
    ----------
    cls : Model class
        The model fitted.
    max_strain : float
        Engineering-strain cut-off ΔL/L0 (fraction).
    mode, rate, origin, intervals : str
        As :func:`fit`.
    fixed, initial : dict
        Held parameter values and start values (parameter units).
    bounds : dict
        (lower, upper) of parameters given bounds (parameter units).
    weights : "curve", "point" or mapping
        Curve weights, as :func:`fit`.
    n_starts, bootstrap, seed, workers, max_nfev : int
        Starts, specimen resamples, random seed, bootstrap processes, evaluations per start.
    paper_length_mm : float or None
        Paper mode's resting length (mm), None for the study's mean.
    max_points_per_curve : int or None
        Samples kept per specimen curve.
    population, per_specimen : bool
        The follow-up fits asked for.
    """

    cls: type[Model]
    max_strain: float
    mode: str
    rate: str
    origin: str
    fixed: dict[str, float]
    initial: dict[str, float]
    bounds: dict[str, tuple[float, float]]
    weights: Any
    n_starts: int
    bootstrap: int
    seed: int
    workers: int
    paper_length_mm: float | None
    max_points_per_curve: int | None
    max_nfev: int
    intervals: str
    population: bool
    per_specimen: bool

    @property
    def slack(self) -> bool:
        """Whether a slack (mm) per curve is fitted with the parameters (``origin='fit'``)."""
        return parse_origin(self.origin)[0] == "fit"


@dataclass(frozen=True)
class PreparedFit:
    """The least-squares problem :func:`fit` solves, with what it was built from.

    Attributes
    ----------
    curves : list of FitCurve
        The fitted curves.
    specimen_curves : list of FitCurve or None
        Paper mode: the specimen curves the average curves were built from.
    paper : dict or None
        Paper mode: ``max_strain``, ``length_mm`` (mm), ``area_mm2`` (mm²) and ``n`` (grid
        points) of the average curves.
    free : list of str
        Free model parameters, in the model's order.
    start, default_start : dict
        Start values (the model's defaults updated by the data's and the caller's) and the
        model's defaults alone (parameter units).
    auto : dict
        Start values the data gave (:func:`~ligfit.fitting.starts.start_values`); when
        there are any, the model's defaults are a start too.
    w : ndarray
        Weight per curve.
    prob : _Problem
        Residuals and Jacobian.
    lo, hi : ndarray
        Bounds of the free parameters (their units).
    tlo, thi : ndarray
        Bounds of θ (log scale where the parameter is positive; slacks in mm last).
    """

    curves: list[FitCurve]
    specimen_curves: list[FitCurve] | None
    paper: dict[str, Any] | None
    free: list[str]
    start: dict[str, float]
    default_start: dict[str, float]
    auto: dict[str, float]
    w: np.ndarray
    prob: _Problem
    lo: np.ndarray
    hi: np.ndarray
    tlo: np.ndarray
    thi: np.ndarray


def fit_options(model: str | type[Model], **kw: Any) -> FitOptions:
    """The checked :class:`FitOptions` of a :func:`fit` call (``kw``: its keyword arguments).

    Raises
    ------
    FitError
        An unknown model, ``max_strain`` outside (0, 10], or an origin not understood.
    """
    cls = get_model(model) if isinstance(model, str) else model
    if not 0 < kw["max_strain"] <= MAX_STRAIN_LIMIT:
        raise FitError(f"max_strain must be in (0, {MAX_STRAIN_LIMIT:g}]; found "
                       f"{kw['max_strain']}")
    parse_origin(kw["origin"])
    return FitOptions(cls=cls, **{**kw, "fixed": dict(kw["fixed"] or {}),
                                  "initial": dict(kw["initial"] or {}),
                                  "bounds": dict(kw["bounds"] or {})})


def _fit_curves(data: Study | Sequence[FitCurve], opts: FitOptions,
                analyses: Sequence[CurveAnalysis | None] | None
                ) -> tuple[list[FitCurve], list[FitCurve] | None, dict[str, Any] | None]:
    """The curves to fit (a study's prepared by ``opts.mode``), paper mode's specimen curves
    and its average-curve settings (None in specimen mode)."""
    if not isinstance(data, Study):
        return list(data), None, None
    if opts.mode == "paper":
        area, L = study_geometry(data)
        L = float(opts.paper_length_mm) if opts.paper_length_mm is not None else L
        if not (math.isfinite(L) and L > 0):
            raise FitError(f"the paper-mode length must be positive; found {L}")
        specimen_curves = specimen_curves_for_averaging(data, analyses, opts.max_strain, L,
                                                        opts.origin)
        paper = {"max_strain": opts.max_strain, "length_mm": L, "area_mm2": area, "n": 200}
        curves = average_fit_curves(specimen_curves, opts.max_strain, L, area, 200)
        return curves, specimen_curves, paper
    if opts.mode == "specimen":
        return prepare_curves(data, analyses, opts.max_strain, opts.rate,
                              opts.max_points_per_curve, origin=opts.origin,
                              history=opts.cls.has_memory), None, None
    raise FitError(f"mode must be 'specimen' or 'paper'; found '{opts.mode}'")


def _free_parameters(opts: FitOptions) -> list[str]:
    """The model's parameters not held fixed; refuses an unknown parameter name and a fit
    with nothing left to fit."""
    cls, names = opts.cls, opts.cls.parameter_names()
    for k in list(opts.fixed) + list(opts.initial) + list(opts.bounds):
        if k not in names:
            raise FitError(f"'{k}' is not a parameter of {cls.name}; its parameters are "
                           f"{', '.join(names)}")
    free = [n for n in names if n not in opts.fixed]
    if not free and not opts.slack:
        raise FitError(f"every parameter of {cls.name} is fixed, so there is nothing to fit; "
                       "free at least one (remove a --fix) or use 'ligfit predict'")
    return free


def _check_fixed(opts: FitOptions) -> None:
    """Refuse a fixed value outside its parameter's domain."""
    table = {p.name: p for p in opts.cls.parameter_table}
    for k, v in opts.fixed.items():
        if not (math.isfinite(float(v)) and table[k].lower <= float(v) <= table[k].upper):
            raise FitError(f"fixed {k} = {v} is outside its domain [{table[k].lower:g}, "
                           f"{table[k].upper:g}]; give a value in range")


def _search_bounds(opts: FitOptions, prob: _Problem, curves: Sequence[FitCurve]
                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """``(lo, hi, tlo, thi)``: the free parameters' bounds (their units; ``bounds`` or the
    domain) and θ's (log scale where positive; with ``origin='fit'`` each curve's slack in
    [0, :data:`MAX_SLACK_FRACTION` × its elongation range] mm)."""
    table = {p.name: p for p in opts.cls.parameter_table}
    free = prob.free
    lo = np.array([opts.bounds.get(n, (table[n].lower, table[n].upper))[0] for n in free])
    hi = np.array([opts.bounds.get(n, (table[n].lower, table[n].upper))[1] for n in free])
    for n, a, b in zip(free, lo, hi, strict=True):
        if not table[n].lower <= a < b <= table[n].upper:
            raise FitError(f"bounds of {n} must satisfy {table[n].lower:g} <= low < high <= "
                           f"{table[n].upper:g}; found ({a:g}, {b:g}); narrow them")
    tlo = np.where(prob.log, np.log(np.maximum(lo, 1e-300)), lo)
    thi = np.where(prob.log, np.log(hi), hi)
    if prob.slack:
        smax = np.array([MAX_SLACK_FRACTION * float(np.ptp(c.elongation_mm)) for c in curves])
        tlo = np.concatenate([tlo, np.zeros(len(curves))])
        thi = np.concatenate([thi, np.maximum(smax, 1e-6)])
    return lo, hi, tlo, thi


def prepare_fit(data: Study | Sequence[FitCurve], opts: FitOptions,
             analyses: Sequence[CurveAnalysis | None] | None) -> PreparedFit:
    """Curves, free parameters, start values, weights and bounds of a fit, every input
    checked before any optimisation (the checks in the order users meet them)."""
    curves, specimen_curves, paper = _fit_curves(data, opts, analyses)
    if not curves:
        raise FitError("no curves to fit")
    if opts.bootstrap:  # a design with a one-specimen cell is refused before any work
        resampling_cells(specimen_curves if specimen_curves is not None else curves,
                         paper is not None)
    free = _free_parameters(opts)
    if isinstance(opts.weights, Mapping):
        weight_key_check(curves, opts.weights)
    _check_fixed(opts)
    start = {p.name: p.default for p in opts.cls.parameter_table}
    default_start = dict(start, **opts.fixed)
    # relaxation records: QLV starts from their Prony fits and the ramps' elastic law
    auto = start_values(opts.cls.name, curves, opts.fixed, opts.initial)
    start.update(auto)
    start.update(opts.initial)
    start.update(opts.fixed)
    w = _weights(curves, opts.weights)
    prob = _Problem(opts.cls, curves, free, opts.fixed, w, opts.slack)
    lo, hi, tlo, thi = _search_bounds(opts, prob, curves)
    return PreparedFit(curves=curves, specimen_curves=specimen_curves, paper=paper, free=free,
                       start=start, default_start=default_start, auto=auto, w=w, prob=prob,
                       lo=lo, hi=hi, tlo=tlo, thi=thi)


def starting_points(prep: PreparedFit, opts: FitOptions) -> list[np.ndarray]:
    """The starts θ₀ of the multi-start: the start values; the model's defaults when the
    data gave starts; and ``n_starts − 1`` Latin-hypercube draws within ×/÷10 (log scale)
    or ± max(|θ₀|, 1) (linear) of θ₀, inside the bounds."""
    prob, tlo, thi = prep.prob, prep.tlo, prep.thi
    theta0 = np.clip(prob.to_theta(prep.start), tlo + 1e-9, thi - 1e-9)
    starts = [theta0]
    if prep.auto:  # the model's defaults too: the best optimum of both is kept
        starts.append(np.clip(prob.to_theta(prep.default_start), tlo + 1e-9, thi - 1e-9))
    if opts.n_starts > 1 and prep.free:
        qmc = latin_hypercube(opts.n_starts - 1, len(prep.free), opts.seed)
        nk = len(prep.free)
        span = np.where(prob.log, math.log(10.0), np.maximum(np.abs(theta0[:nk]), 1.0))
        for row in qmc:
            th = theta0.copy()
            th[:nk] = np.clip(theta0[:nk] + (2 * row - 1) * span, tlo[:nk] + 1e-9, thi[:nk] - 1e-9)
            starts.append(th)
    return starts
