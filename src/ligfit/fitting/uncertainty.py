"""Uncertainty of a fit: covariance, intervals inside the domain and profile likelihood.

Intervals (95 %)
    Asymptotic intervals are built on the scale of a parameter's domain
    (:func:`interval_scale`): ``log`` for a parameter bounded below by ≥ 0 (value ×/÷
    exp(t·SE/value)), ``logit`` for one bounded on both sides within a unit span
    (e.g. a Prony weight in [0, 0.49]), ``linear`` otherwise.  An end that would leave the
    parameter's bounds is open (``None``): the data do not bound it there; a log-scale
    interval wider than ×/÷ :data:`UNDETERMINED_FACTOR` is open on both sides.
    Profile-likelihood intervals refit the other parameters with one held at a time and
    find where the residual sum of squares has risen by s²·t²(0.975, dof); an end the
    profile does not reach inside the bounds is open.

Identifiability (:func:`identifiability`, :data:`DETERMINED_RELATIVE_SE`,
:data:`DIRECTION_LOADING`) is :mod:`ligfit.fitting.identifiability`, importable from here
too; the specimen bootstrap is :mod:`ligfit.fitting.bootstrap`.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import numpy as np
from scipy.optimize import least_squares

from ..core.errors import LigfitError
from ..io.fitschema import SCALES
from ..stats.distributions import t_ppf
from .design import AT_BOUND_RELATIVE
from .problem import _Problem

if TYPE_CHECKING:  # annotations only (issue 38: the import chain)
    from ..models.base import Model, Parameter
    from .curves import FitCurve

CORRELATION_WARN = 0.95
#: an asymptotic log-scale interval wider than ×/÷ this factor is reported open (undetermined)
UNDETERMINED_FACTOR = 1000.0
#: slack of ``origin='fit'`` is bounded by this fraction of the curve's elongation range
MAX_SLACK_FRACTION = 0.5

__all__ = ["CORRELATION_WARN", "MAX_SLACK_FRACTION", "UNDETERMINED_FACTOR", "WALK_OVERSHOOT",
           "covariance", "domain_interval", "interval", "interval_scale", "profile_intervals"]


def interval(value: float, stderr: float, t_quantile: float, positive: bool) -> list[float]:
    """Asymptotic interval: value ± t·SE, or value ×/÷ exp(t·SE/value) for a positive parameter.

    An undetermined positive parameter gets [0, inf] (written as [0, null] in JSON).
    """
    if positive and value > 0:
        with np.errstate(over="ignore"):
            f = float(np.exp(t_quantile * stderr / value))
        return [value / f, value * f]
    return [value - t_quantile * stderr, value + t_quantile * stderr]


def interval_scale(p: Parameter) -> str:
    """The scale an interval of ``p`` is built on: ``logit``, ``log`` or ``linear`` (one of
    FIT.json's declared :data:`~ligfit.io.fitschema.SCALES`)."""
    linear, log, logit = SCALES
    if math.isfinite(p.lower) and math.isfinite(p.upper) and p.upper - p.lower <= 1.0:
        return logit
    if p.lower >= 0:
        return log
    return linear


def _inside(v: float, lo: float, hi: float) -> float | None:
    return v if (math.isfinite(v) and lo <= v <= hi) else None


def domain_interval(value: float, stderr: float, t_quantile: float, lower: float,
                    upper: float, scale: str) -> list[float | None]:
    """Asymptotic 95 % interval on ``scale``, never leaving [lower, upper] (open end: None)."""
    if not (math.isfinite(stderr) and math.isfinite(value)):
        return [None, None]
    if scale == "log" and value > 0:
        with np.errstate(over="ignore"):
            f = float(np.exp(min(t_quantile * stderr / value, 700.0)))
        if f > UNDETERMINED_FACTOR:
            return [None, None]
        return [_inside(value / f, lower, upper), _inside(value * f, lower, upper)]
    if scale == "logit" and lower < value < upper:
        span = upper - lower
        u = math.log((value - lower) / (upper - value))
        su = stderr * span / ((value - lower) * (upper - value))
        lo_u, hi_u = u - t_quantile * su, u + t_quantile * su

        def back(x: float) -> float:
            return lower + span / (1.0 + math.exp(-x)) if x > -700 else lower

        ends = [back(lo_u), back(hi_u) if hi_u < 700 else upper]
        # an end indistinguishable from the bound is not bounded by the data
        tol = AT_BOUND_RELATIVE * span
        return [None if ends[0] - lower < tol else ends[0],
                None if upper - ends[1] < tol else ends[1]]
    return [_inside(value - t_quantile * stderr, lower, upper),
            _inside(value + t_quantile * stderr, lower, upper)]


def covariance(J: np.ndarray, s2: float) -> tuple[np.ndarray, float, np.ndarray]:
    """Covariance s²(JᵀJ)⁺ (pseudo-inverse), condition number, singular values."""
    if J.shape[1] == 0:
        return np.zeros((0, 0)), 1.0, np.zeros(0)
    _, sv, vt = np.linalg.svd(J, full_matrices=False)
    cond = float(sv[0] / sv[-1]) if sv[-1] > 0 else float("inf")
    inv_sv2 = np.where(sv > sv[0] * 1e-14, 1.0 / np.where(sv > 0, sv, 1.0) ** 2, 0.0)
    cov = (vt.T * inv_sv2) @ vt * s2
    return cov, cond, sv


# --- profile likelihood ------------------------------------------------------------------
def _projected_sub_fit(prob: _Problem, theta0: np.ndarray, tlo: np.ndarray, thi: np.ndarray,
                       max_nfev: int = 400
                       ) -> tuple[tuple[float, np.ndarray, bool] | None, int]:
    """The refit of :func:`_sub_fit` with the model's linear parameters solved for by linear
    least squares at each value of the others (variable projection): the same optimum, with
    one or two parameters left to search instead of three, 2-3x faster.

    Returns ((RSS, θ, converged), the model evaluations it took, finite-difference ones
    included); the first is None where projection does not apply (unloading, where the
    fibres' clipping makes the stress non-linear in them) or where the linear solution
    leaves its parameters' bounds (then the full refit decides).  ``max_nfev`` bounds the
    search's steps as in ``least_squares`` (its finite differences not counted there)."""
    lin = [n for n in prob.free if n in prob.cls.linear_parameters]
    if not lin or prob.slack or prob.cls.has_memory or np.any(prob.r < 0):
        return None, 0
    held = [n for n in prob.cls.linear_parameters if n in prob.fixed]  # their terms are known
    li = [prob.free.index(n) for n in lin]
    nl = [i for i in range(len(prob.free)) if i not in li]
    y = prob.w * prob.F
    wa = prob.w * prob.A

    def design(th_nl: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
        th = np.array(theta0, float)
        th[nl] = th_nl
        try:
            m = prob.model(th)
        except LigfitError:
            return None
        g = m.stress_gradient(prob.e, prob.r, prob.t, wrt=lin + held)
        known = sum((prob.fixed[n] * g[n] for n in held), np.zeros(len(y)))
        return np.column_stack([wa * g[n] for n in lin]), wa * known

    calls = [0]

    def fitted(th_nl: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
        calls[0] += 1
        d = design(th_nl)
        if d is None:
            return None
        D, known = d
        c = np.linalg.lstsq(D, y - known, rcond=None)[0]
        return c, D @ c + known - y

    def residuals(th_nl: np.ndarray) -> np.ndarray:
        f = fitted(th_nl)
        return np.full(len(y), 1e6) if f is None else f[1]

    x_nl = np.clip(np.asarray(theta0, float)[nl], tlo[nl] + 1e-12, thi[nl] - 1e-12)
    ok = True
    if nl:
        sol = least_squares(residuals, x_nl, jac="2-point", bounds=(tlo[nl], thi[nl]),
                            method="trf", x_scale="jac", xtol=1e-10, ftol=1e-10, gtol=1e-10,
                            max_nfev=max_nfev)
        x_nl, ok = sol.x, bool(sol.success)
    f = fitted(x_nl)
    if f is None:
        return None, calls[0]
    c, r = f
    x = np.array(theta0, float)
    x[nl] = x_nl
    full = _with_linear(prob, x, lin, c, tlo, thi)
    return (None if full is None else (float(r @ r), full, ok)), calls[0]


def _with_linear(prob: _Problem, x: np.ndarray, lin: list[str], c: np.ndarray,
                 tlo: np.ndarray, thi: np.ndarray) -> np.ndarray | None:
    """θ ``x`` with the linear parameters ``lin`` set to their least-squares values ``c``
    (their units; log scale in θ where the parameter is positive), or None when one leaves
    its domain or θ leaves [``tlo``, ``thi``]."""
    x = np.array(x, float)
    table = {p.name: p for p in prob.cls.parameter_table}
    for k, n in enumerate(lin):
        i = prob.free.index(n)
        q = table[n]
        if not q.lower <= c[k] <= q.upper or (prob.log[i] and c[k] <= 0):
            return None
        x[i] = math.log(c[k]) if prob.log[i] else c[k]
    if not (np.all(x >= tlo) and np.all(x <= thi)):
        return None
    return x


def _sub_fit(cls: type[Model], curves: Sequence[FitCurve], free: list[str],
             fixed: dict[str, float], w: np.ndarray, slack: bool, theta0: np.ndarray,
             tlo: np.ndarray, thi: np.ndarray) -> tuple[float, np.ndarray, bool]:
    prob = _Problem(cls, curves, free, fixed, w, slack)
    if len(theta0) == 0:
        r = prob.residuals(theta0)
        return float(r @ r), theta0, True
    projected, _ = _projected_sub_fit(prob, theta0, tlo, thi)
    if projected is not None:
        return projected
    sol = least_squares(prob.residuals, np.clip(theta0, tlo + 1e-12, thi - 1e-12),
                        jac=prob.jacobian, bounds=(tlo, thi), method="trf", x_scale="jac",
                        xtol=1e-10, ftol=1e-10, gtol=1e-10, max_nfev=400)
    return float(2 * sol.cost), sol.x, bool(sol.success)


def _profile_excess(prob: _Problem, curves: Sequence[FitCurve], sub_free: list[str],
                    fixed: dict[str, float], w: np.ndarray, slack: bool, theta: np.ndarray,
                    j: int, lo: np.ndarray, hi: np.ndarray, rss_min: float, target: float,
                    u: float, x0: np.ndarray) -> tuple[float, np.ndarray]:
    """√(RSS − RSS_min) − s·t with free parameter ``j`` held at ``u`` (θ scale) and the
    others refitted from ``x0``; returns it and the refit."""
    name = prob.free[j]
    pv = prob.to_params(np.concatenate([theta[:j], [u], theta[j + 1:]]))
    rss, x, _ = _sub_fit(prob.cls, curves, sub_free, {**fixed, name: pv[name]}, w, slack, x0,
                         lo, hi)
    return math.sqrt(max(rss - rss_min, 0.0)) - target, x


def _crossing(excess: Any, inside: tuple[float, float, np.ndarray], outside: tuple[float, float],
              target: float, max_refine: int, tolerance: float,
              deeper: tuple[float, float] | None = None) -> float:
    """Where ``excess`` crosses zero between an inside point (u, excess < 0, its refit) and an
    outside point (u, excess ≥ 0): regula falsi with the Illinois modification, each trial
    warm-started from the nearest inside refit.  The first trial is the root of the parabola
    through ``deeper`` (an inside point further in, if any), the inside and the outside point
    when it lies between them (a curved profile), else of the chord."""
    (ua, fa, xa), (ub, fb) = inside, outside
    bisect = not math.isfinite(fb)  # a refit that failed outright: no chord to follow
    if bisect:
        fb = 1e6 * target
    replaced = 0  # which end the last trial replaced: -1 inside, +1 outside (Illinois)
    uc = 0.5 * (ua + ub) if bisect else _first_trial((ua, fa), (ub, fb), deeper)
    fa_true, fb_true = fa, fb  # Illinois halves fa or fb; the final step uses true values
    sizes = [math.inf] * 2  # |excess| of the last trials
    for _ in range(max_refine):
        fc, xc = excess(uc, xa)
        bisect = not math.isfinite(fc)
        if bisect:
            fc = 1e6 * target
        if abs(fc) <= tolerance * target:
            # one last secant step from the trial to the other side: free, and on a flat
            # profile a small excess can still be a visible distance from the crossing
            uo, fo = (ub, fb_true) if fc < 0 else (ua, fa_true)
            return uc - fc * (uc - uo) / (fc - fo) if fc != fo else uc
        if fc < 0:
            ua, fa, xa, fa_true = uc, fc, xc, fc
            if replaced == -1:
                fb /= 2.0
            replaced = -1
        else:
            ub, fb, fb_true = uc, fc, fc
            if replaced == 1:
                fa /= 2.0
            replaced = 1
        # bisect after a non-finite value, or when two trials have not halved |excess|
        bisect = bisect or abs(fc) > 0.5 * sizes[-2]
        sizes.append(abs(fc))
        uc = 0.5 * (ua + ub) if bisect else ua + (ub - ua) * (-fa) / max(fb - fa, 1e-300)
    # not converged within max_refine trials: the outside end, so that the interval is
    # never narrower than the profile's
    return ub


def _first_trial(inside: tuple[float, float], outside: tuple[float, float],
                 deeper: tuple[float, float] | None) -> float:
    """The first trial of :func:`_crossing` between ``inside`` and ``outside`` (u, excess):
    the one root between them of the parabola through ``deeper`` (a point further in, when
    given and finite), inside and outside, else the root of the chord."""
    (ua, fa), (ub, fb) = inside, outside
    uc = ua + (ub - ua) * (-fa) / max(fb - fa, 1e-300)
    if deeper is not None and len({deeper[0], ua, ub}) == 3 and \
            all(math.isfinite(v) for v in (deeper[0], deeper[1], fa)):
        roots = np.roots(np.polyfit([deeper[0], ua, ub], [deeper[1], fa, fb], 2))
        inner = [float(r.real) for r in roots if abs(r.imag) < 1e-12
                 and min(ua, ub) < r.real < max(ua, ub)]
        if len(inner) == 1:
            uc = inner[0]
    return uc


#: A profile walk aims this far past the crossing its last two points predict, so that the
#: next point usually lies just outside: the crossing is then solved in a short bracket.
WALK_OVERSHOOT = 1.25


def _next_step(step: float, before: tuple[float, float], last: tuple[float, float],
               aimed: bool) -> tuple[float, bool]:
    """The next step of a profile walk from ``last`` (u, excess < 0), ``before`` the point
    before it, and whether it is aimed by the chord.

    Aimed: :data:`WALK_OVERSHOOT` times the distance to where the chord through the two
    points reaches zero, at least the last step and at most twice it.  Doubled instead when
    the last step was aimed and still fell short (the profile bends away from its chord: a
    concave or saturating profile), or when there is no chord to follow (the excess did not
    grow, or is not finite).  The walk so never reaches less far in two steps than one
    doubling would, and never shortens its step.
    """
    (u0, f0), (u1, f1) = before, last
    if aimed or not (math.isfinite(f0) and math.isfinite(f1)) or f1 <= f0:
        return 2.0 * step, False
    to_crossing = abs(u1 - u0) * -f1 / (f1 - f0)
    return min(2.0 * step, max(WALK_OVERSHOOT * to_crossing, step)), True


def profile_intervals(cls: type[Model], curves: Sequence[FitCurve], free: list[str],
                      fixed: dict[str, float], w: np.ndarray, slack: bool, theta: np.ndarray,
                      tlo: np.ndarray, thi: np.ndarray, rss_min: float, s2: float, dof: int,
                      se_theta: np.ndarray, max_steps: int = 12, max_refine: int = 8,
                      crossing_tolerance: float = 0.003) -> dict[str, list[float | None]]:
    """Profile-likelihood 95 % interval of every free model parameter (natural scale).

    Walks from the optimum along each parameter in θ (its optimisation scale), refitting the
    others, until RSS − RSS_min exceeds s²·t²: the first step one asymptotic SE, the next
    ones aimed a quarter past the crossing the chord through the last two points predicts,
    or doubled where an aimed step fell short (:func:`_next_step`; as far as ``max_steps``
    doublings reach, in at most twice as many steps).  The crossing inside that last step is then
    solved for (:func:`_crossing`): regula falsi (Illinois) on √(RSS − RSS_min) − s·t,
    started at the root of the parabola through the last three points of the walk, each
    trial a refit warm-started from the nearest solved point inside the interval, until
    √(RSS − RSS_min) is within ``crossing_tolerance`` (relative) of s·t (then one secant
    step) or ``max_refine`` trials are spent.  On the demo every end is within 2.7e-4
    (relative) of the crossing found by bisection to machine precision, with 39 refits for
    the 8 ends (a walk that doubled every step took 45, its ends within 3.2e-4).
    (One linear interpolation over the step, exact only for a quadratic profile, put the
    demo's upper α and K ends 17 % and 15 % too far out.)  An end not reached inside the
    bounds within ``max_steps`` is open.
    """
    thr = s2 * float(t_ppf(0.975, dof)) ** 2
    target = math.sqrt(thr)
    prob = _Problem(cls, curves, free, fixed, w, slack)
    out: dict[str, list[float | None]] = {}
    for j, name in enumerate(free):
        others = [i for i in range(len(theta)) if i != j]
        sub_free = [n for n in free if n != name]

        excess = functools.partial(_profile_excess, prob, curves, sub_free, fixed, w, slack,
                                   theta, j, tlo[others], thi[others], rss_min, target)

        ends: list[float | None] = []
        for direction in (-1.0, 1.0):
            step = float(se_theta[j]) if math.isfinite(se_theta[j]) and se_theta[j] > 0 else 0.1
            floor = 1e-6 if prob.log[j] else 1e-6 * max(abs(theta[j]), 1e-3)
            step = min(max(step, floor), 2.0 if prob.log[j] else 2.0 * max(abs(theta[j]), 1.0))
            prev_u, prev_f = float(theta[j]), -target
            deeper: tuple[float, float] | None = None
            start = theta[others]
            end: float | None = None
            # as far as max_steps doublings would reach, in at most twice as many steps
            reach = (2.0 ** max_steps - 1.0) * step
            aimed = False
            for _ in range(2 * max_steps):
                u = prev_u + direction * step
                bound = tlo[j] if direction < 0 else thi[j]
                hit_bound = (u <= bound) if direction < 0 else (u >= bound)
                if hit_bound:
                    u = float(bound)
                f, x = excess(u, start)
                if f >= 0:
                    uc = _crossing(excess, (prev_u, prev_f, start), (u, f), target,
                                   max_refine, crossing_tolerance, deeper)
                    end = prob.to_params(np.concatenate([theta[:j], [uc], theta[j + 1:]]))[name]
                    break
                if hit_bound or abs(u - theta[j]) >= reach * (1 - 1e-12):
                    break
                step, aimed = _next_step(step, (prev_u, prev_f), (u, f), aimed)
                deeper = (prev_u, prev_f)
                prev_u, prev_f, start = u, f, x
            ends.append(end)
        out[name] = ends

    return out
