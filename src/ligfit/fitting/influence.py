"""Influence of each specimen on a global fit, and the specimen-level robust refit
(ligfit/docs/model.md, "One specimen against the rest").

A least-squares fit on forces lets one wrong specimen (an area typed 10x too large, a curve
in the wrong unit, a specimen of another tissue) move every fitted number.  Two tools:

* :func:`leave_one_out`: for each specimen, the fit of the others, started from the optimum
  of all (warm start; the linear parameters solved for first, as the main fit does), so
  each costs a few model evaluations.  :func:`influence_rows` turns them into, per
  specimen, the change of each free parameter in units of its standard error, whether that
  change is larger than the parameter's whole 95 % interval (for a parameter the fit
  determines: an interval narrower than its value), and the R² of the other curves with
  and without it.  A specimen is *influential* when it changes a parameter by more than
  its interval or its removal lifts the others' R² by more than :data:`R2_LIFT`.
* :func:`robust_refit`: iteratively reweighted least squares at the specimen level.  Each
  specimen's misfit is its NRMSE (RMS residual / its force range) divided by the median of
  all specimens'; a Hampel weight (1 up to :data:`HAMPEL` ``a``, then ``a/u``, falling
  linearly to 0 at ``c``) multiplies its curve weights.  The iterations start from the fit
  without the specimen whose removal lifts the others' R² most (when that lift exceeds
  :data:`R2_LIFT`), else from the least-squares optimum: one gross outlier captures the
  least-squares fit so that its own misfit looks typical, and only a start without it
  shows it.  When no weight falls below 1 the least-squares fit is the result, unchanged.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING, Any

import numpy as np
from scipy.optimize import least_squares

from .problem import _Problem, _weights, goodness_of_fit
from .uncertainty import _projected_sub_fit

if TYPE_CHECKING:  # annotations only (issue 38: the import chain)
    from .prepare import PreparedFit

#: the others' R² rising by more than this when a specimen is left out makes it influential
R2_LIFT = 0.1
#: Hampel weight limits (a, b, c) in units of the median specimen NRMSE: full weight up
#: to 8x the typical misfit, a/u to 16x, then linearly down to 0 at 32x
HAMPEL = (8.0, 16.0, 32.0)
#: model evaluations per leave-one-out refit, and iterations of the reweighting
REFIT_NFEV = 100
MAX_ITERATIONS = 8
#: text of the method, as FIT.json ``robust.method`` records it
ROBUST_METHOD = ("specimen-level iteratively reweighted least squares: Hampel weight "
                 f"(a, b, c) = {HAMPEL} of each specimen's NRMSE / the median specimen NRMSE, "
                 "started from the fit without the most influential specimen")


@dataclass(frozen=True)
class LeaveOut:
    """The fit without one specimen.

    Attributes
    ----------
    specimen : str
        The specimen left out.
    theta : ndarray
        Optimum of the others (the fit's θ layout, slacks of the kept curves only).
    values : dict
        Model parameters of that optimum (their units).
    success : bool
        Whether the refit converged within :data:`REFIT_NFEV` evaluations.
    nfev : int
        Model evaluations it took.
    r2_rest, r2_rest_without : float
        R² of the other specimens' samples under the fit of all and under their own fit.
    """

    specimen: str
    theta: np.ndarray
    values: dict[str, float]
    success: bool
    nfev: int
    r2_rest: float
    r2_rest_without: float


def specimen_ids(prep: PreparedFit) -> list[str]:
    """The fitted specimens, in curve order."""
    return list(dict.fromkeys(c.specimen for c in prep.curves))


def _sub_problem(prep: PreparedFit, keep: np.ndarray, weights: Any) -> _Problem:
    """The problem of the curves ``keep`` (indices), their weights rebuilt as ``weights``."""
    sub = [prep.curves[i] for i in keep]
    user = weights if isinstance(weights, Mapping) or weights == "point" else "curve"
    return _Problem(prep.prob.cls, sub, prep.free, prep.prob.fixed, _weights(sub, user),
                    prep.prob.slack)


def _sub_theta(prep: PreparedFit, theta: np.ndarray, keep: np.ndarray) -> np.ndarray:
    """θ restricted to the curves ``keep`` (their slacks only)."""
    k = prep.prob.k
    if not prep.prob.slack:
        return np.asarray(theta, float).copy()
    return np.concatenate([theta[:k], np.asarray(theta, float)[k:][keep]])


def _bounds(prep: PreparedFit, keep: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    return _sub_theta(prep, prep.tlo, keep), _sub_theta(prep, prep.thi, keep)


def _solve_warm(prob: _Problem, theta: np.ndarray, lo: np.ndarray, hi: np.ndarray,
                max_nfev: int, project: bool = True) -> Any:
    """``least_squares`` from ``theta``, first moved to the optimum of the linear parameters
    (as :func:`ligfit.fitting.core._solve`); ``nfev`` counts both stages."""
    th = np.clip(theta, lo, hi)
    projected, used = _projected_sub_fit(prob, th, lo, hi, max_nfev) if project else (None, 0)
    th = th if projected is None else projected[1]
    sol = least_squares(prob.residuals, th, jac=prob.jacobian, bounds=(lo, hi), method="trf",
                        x_scale="jac", xtol=1e-10, ftol=1e-10, gtol=1e-10,
                        max_nfev=max(max_nfev - used, 1))
    sol.nfev = int(sol.nfev) + used
    if sol.nfev > max_nfev:
        sol.success = False
    return sol


def leave_one_out(prep: PreparedFit, theta: np.ndarray, weights: Any = "curve",
                  max_nfev: int = REFIT_NFEV) -> list[LeaveOut]:
    """For each specimen, the fit of the other specimens warm-started from ``theta`` (the
    optimum of all; a trust-region step from there, without the main fit's projection of
    the linear parameters, which costs more than the few steps it saves from a warm start);
    [] with fewer than three specimens."""
    sids = specimen_ids(prep)
    if len(sids) < 3:
        return []
    cid = np.array([c.specimen for c in prep.curves])
    point_sid = cid[prep.prob.cid]
    yhat = prep.prob.predict(prep.prob.model(theta), theta)
    out = []
    for sid in sids:
        keep = np.flatnonzero(cid != sid)
        prob = _sub_problem(prep, keep, weights)
        lo, hi = _bounds(prep, keep)
        sol = _solve_warm(prob, _sub_theta(prep, theta, keep), lo, hi, max_nfev, project=False)
        rest = point_sid != sid
        r2_all = goodness_of_fit(prep.prob.F[rest], yhat[rest])["r2"]
        # the refit's residuals are weighted: unweighted where the weight is positive
        own = np.where(prob.w > 0, prob.F + sol.fun / np.where(prob.w > 0, prob.w, 1.0),
                       prob.predict(prob.model(sol.x), sol.x) if np.any(prob.w <= 0)
                       else 0.0)
        r2_own = goodness_of_fit(prob.F, own)["r2"]
        out.append(LeaveOut(specimen=sid, theta=np.asarray(sol.x, float),
                            values=prob.to_params(sol.x), success=bool(sol.success),
                            nfev=int(sol.nfev), r2_rest=float(r2_all),
                            r2_rest_without=float(r2_own)))
    return out


def _beyond_interval(value: float, without: float, ci: Sequence[float | None] | None
                     ) -> bool:
    """Whether a parameter's change ``value`` → ``without`` is larger than its whole 95 %
    interval ``ci`` (its width hi − lo).  Only for a parameter the fit determines: an open
    interval, or one wider than the value itself (a relative standard error above about
    25 %), is not a yardstick a single specimen can be measured against (the R² of the
    others still is)."""
    if not ci or ci[0] is None or ci[1] is None:
        return False
    width = float(ci[1]) - float(ci[0])
    if not width < abs(value):
        return False
    return bool(abs(without - value) > width)


def influence_rows(leave_outs: Sequence[LeaveOut], parameters: Mapping[str, Any],
                   free: Sequence[str]) -> list[dict[str, Any]]:
    """One row per specimen: ``delta_<p>_se`` (the parameter without it minus with it,
    divided by its standard error; NaN where the error is 0 or not finite),
    ``<p>_without`` (parameter units), the determined parameters whose change is larger
    than their whole 95 % interval (``beyond_interval``, see :func:`_beyond_interval`), the
    others' R² with and without it, and ``influential``."""
    rows = []
    for lo in leave_outs:
        row: dict[str, Any] = {"specimen": lo.specimen}
        outside = []
        for n in free:
            p = parameters[n]
            v, se = float(p.value), float(p.stderr)
            w = float(lo.values[n])
            d = (w - v) / se if math.isfinite(se) and se > 0 else float("nan")
            row[f"delta_{n}_se"] = d
            row[f"{n}_without"] = w
            if _beyond_interval(v, w, p.ci95):
                outside.append(n)
        lift = lo.r2_rest_without - lo.r2_rest
        row.update({"beyond_interval": outside, "r2_rest": lo.r2_rest,
                    "r2_rest_without": lo.r2_rest_without, "delta_r2_rest": lift,
                    "converged": lo.success,
                    "influential": bool(outside) or bool(lift > R2_LIFT)})
        rows.append(row)
    return rows


def hampel_weight(u: np.ndarray, abc: tuple[float, float, float] = HAMPEL) -> np.ndarray:
    """Hampel's three-part weight ψ(u)/u of misfits ``u`` ≥ 0: 1 up to a, a/u up to b,
    a(c − u)/(u(c − b)) up to c, 0 beyond."""
    a, b, c = abc
    u = np.asarray(u, float)
    with np.errstate(divide="ignore", invalid="ignore"):
        w = np.where(u <= a, 1.0, np.where(u <= b, a / u,
                                           np.where(u < c, a * (c - u) / (u * (c - b)), 0.0)))
    return np.where(np.isfinite(u), w, 0.0)


def specimen_misfit(prep: PreparedFit, theta: np.ndarray) -> dict[str, float]:
    """Each specimen's NRMSE (RMS of force residual / its force range) at ``theta``."""
    prob = prep.prob
    yhat = prob.predict(prob.model(theta), theta)
    cid = np.array([c.specimen for c in prep.curves])[prob.cid]
    out = {}
    for sid in specimen_ids(prep):
        m = cid == sid
        out[sid] = float(goodness_of_fit(prob.F[m], yhat[m])["nrmse"])
    return out


def specimen_weights(prep: PreparedFit, theta: np.ndarray) -> dict[str, float]:
    """Hampel weight of each specimen's misfit relative to the median specimen misfit."""
    mis = specimen_misfit(prep, theta)
    v = np.array(list(mis.values()))
    med = float(np.nanmedian(v)) if np.isfinite(v).any() else float("nan")
    if not (math.isfinite(med) and med > 0):
        return dict.fromkeys(mis, 1.0)
    w = hampel_weight(v / med)
    return {k: float(x) for k, x in zip(mis, w, strict=True)}


def weighted_prep(prep: PreparedFit, spec_w: Mapping[str, float]) -> PreparedFit:
    """``prep`` with each curve's weight multiplied by √(its specimen's weight), the total
    weight kept (the optimum and the intervals do not depend on that scale)."""
    n = np.array([len(c.force_N) for c in prep.curves], float)
    f = np.array([spec_w.get(c.specimen, 1.0) for c in prep.curves], float)
    w = prep.w * np.sqrt(f)
    total_new = float(np.sum(w**2 * n))
    if total_new > 0:
        w = w * math.sqrt(float(np.sum(prep.w**2 * n)) / total_new)
    prob = _Problem(prep.prob.cls, prep.curves, prep.free, prep.prob.fixed, w, prep.prob.slack)
    return replace(prep, w=w, prob=prob)


@dataclass(frozen=True)
class RobustFit:
    """The specimen-reweighted optimum: ``weights`` by specimen, ``prep`` the weighted
    problem, ``sol`` its least-squares solution, ``started_without`` the specimen whose
    leave-out fit was the start ('' for the least-squares optimum), ``iterations``."""

    weights: dict[str, float]
    prep: PreparedFit
    sol: Any
    started_without: str
    iterations: int
    nfev: int


def robust_refit(prep: PreparedFit, sol: Any, leave_outs: Sequence[LeaveOut],
                 max_nfev: int = 400) -> RobustFit | None:
    """The specimen-level reweighted fit (module docstring), or None when every specimen
    keeps full weight (then the least-squares fit ``sol`` stands, bit for bit)."""
    if len(specimen_ids(prep)) < 3:
        return None
    lifts = [(lo.r2_rest_without - lo.r2_rest, lo) for lo in leave_outs]
    best_lift = max(lifts, key=lambda t: t[0], default=(0.0, None))
    start_from = best_lift[1] if best_lift[1] is not None and best_lift[0] > R2_LIFT else None
    theta = np.asarray(sol.x, float)
    if start_from is not None:  # the others' optimum, the left-out curves' slacks at 0
        keep = np.flatnonzero(np.array([c.specimen for c in prep.curves])
                              != start_from.specimen)
        theta = theta.copy()
        theta[: prep.prob.k] = start_from.theta[: prep.prob.k]
        if prep.prob.slack:
            s = np.zeros(len(prep.curves))
            s[keep] = start_from.theta[prep.prob.k:]
            theta[prep.prob.k:] = s
    weights = specimen_weights(prep, theta)
    if all(w == 1.0 for w in weights.values()):
        return None
    nfev, it, cur, wp, used = 0, 0, None, prep, weights
    while it < MAX_ITERATIONS:
        it += 1
        used = weights
        wp = weighted_prep(prep, used)
        cur = _solve_warm(wp.prob, theta, prep.tlo, prep.thi, max_nfev)
        nfev += int(cur.nfev)
        theta = np.asarray(cur.x, float)
        weights = specimen_weights(prep, theta)
        if all(abs(weights[k] - used[k]) < 1e-3 for k in weights):
            break  # the weights of the last solve reproduce themselves
    if all(w == 1.0 for w in used.values()):
        return None
    return RobustFit(weights=used, prep=wp, sol=cur,
                     started_without=start_from.specimen if start_from is not None else "",
                     iterations=it, nfev=nfev)


#: a specimen's own log scale parameter this many SDs of the others' from their mean is
#: named by the population fit (leave-one-out, so it cannot hide in its own spread)
POPULATION_Z = 5.0


def population_outliers(specimens: Sequence[Mapping[str, Any]], scale: Sequence[str],
                        flags: Mapping[str, Sequence[str]]) -> str:
    """One warning naming the specimens of a population fit whose own scale parameter
    (log scale) lies more than :data:`POPULATION_Z` SDs of the other specimens' from their
    mean, with how far it moves the population's geometric mean ('' when none; needs four
    specimens; a parameter at a limit of any specimen's search is skipped)."""
    if len(specimens) < 4:
        return ""
    parts = []
    for n in scale:
        v = np.array([float(r["parameters"][n]["value"]) for r in specimens], float)
        # a parameter at a limit of some specimen's search has its own warning and no spread
        if not np.all(v > 0) or any(r["parameters"][n].get("at_bound") for r in specimens):
            continue
        lv = np.log(v)
        for i, r in enumerate(specimens):
            rest = np.delete(lv, i)
            sd = float(np.std(rest, ddof=1))
            gap = lv[i] - float(rest.mean())
            if not sd > 0:  # the others all equal (e.g. all at a bound): only a gap counts
                z = 0.0 if abs(gap) < 1e-9 else float("inf")
            else:
                z = gap / sd
            if abs(z) > POPULATION_Z:
                sid = str(r["specimen"])
                parts.append(f"{sid}'s own {n} {v[i]:.4g} is {abs(z):.0f} SDs (log scale) "
                             f"from the others' (geometric mean {math.exp(rest.mean()):.4g}; "
                             f"with it {math.exp(lv.mean()):.4g})"
                             + (f"; already flagged: {'; '.join(flags[sid])}"
                                if flags.get(sid) else ""))
    if not parts:
        return ""
    return ("population fit: " + " | ".join(parts) + ". What to do: fix the sheet if the "
            "specimen has a wrong area, length or unit; or exclude it with a reason in the "
            "sheet's exclude column; or keep it (the population spread then includes it)")


def _num(v: float, fmt: str = ".3g") -> str:
    return format(v, fmt) if math.isfinite(v) else "n/a"


def influence_warning(rows: Sequence[Mapping[str, Any]], parameters: Mapping[str, Any],
                      flags: Mapping[str, Sequence[str]],
                      weights: Mapping[str, float] | None) -> str:
    """One warning naming every influential specimen with its numbers, what the
    plausibility checks said of it, the robust fit's weight, and what to do ('' when no
    specimen is influential)."""
    bad = [r for r in rows if r["influential"]]
    if not bad:
        return ""
    parts = []
    for r in bad:
        sid = r["specimen"]
        what = []
        for n in r["beyond_interval"]:
            p = parameters[n]
            ci = ", ".join("open" if e is None else f"{e:.4g}" for e in p.ci95)
            what.append(f"{n} {p.value:.4g} -> {r[f'{n}_without']:.4g} "
                        f"({_num(r[f'delta_{n}_se'], '+.1f')} SE; more than its whole 95 % "
                        f"interval [{ci}])")
        if r["delta_r2_rest"] > R2_LIFT:
            what.append(f"the other curves' R² {_num(r['r2_rest'])} -> "
                        f"{_num(r['r2_rest_without'])} ({r['delta_r2_rest']:+.2f})")
            if not r["beyond_interval"]:  # and what it does to the parameters
                what.extend(f"{q} {parameters[q].value:.4g} -> {r[f'{q}_without']:.4g}"
                            for q in parameters if f"{q}_without" in r)
        text = f"{sid} (leaving it out changes " + "; ".join(what) + ")"
        if flags.get(sid):
            text += "; already flagged: " + "; ".join(flags[sid])
        if weights is not None and sid in weights and weights[sid] < 1.0:
            text += f"; the robust fit gave it weight {weights[sid]:.2f}"
        parts.append(text)
    names = ", ".join(r["specimen"] for r in bad)
    robust = weights is not None and any(weights.get(r["specimen"], 1.0) < 1 for r in bad)
    keep = ("keep it (the result is the robust fit, which down-weights it; the "
            "least-squares fit is in FIT.json robust.least_squares)" if robust else
            "keep it (the result then depends on it: say so with the fit)")
    return (f"influential specimen{'s' if len(bad) > 1 else ''}: " + " | ".join(parts)
            + f". What to do: fix the sheet if {names} {'has' if len(bad) == 1 else 'have'} "
            "a wrong area, length or unit; or exclude "
            f"{'it' if len(bad) == 1 else 'them'} with a reason in the sheet's exclude column; "
            f"or {keep}")


__all__ = ["HAMPEL", "POPULATION_Z", "R2_LIFT", "ROBUST_METHOD", "LeaveOut", "RobustFit",
           "hampel_weight", "influence_rows", "influence_warning", "leave_one_out",
           "population_outliers", "robust_refit",
           "specimen_misfit", "specimen_weights", "weighted_prep"]
