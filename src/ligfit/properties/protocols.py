"""The properties each test protocol defines (ligfit/docs/model.md, "Properties per protocol").

A record's protocol (:func:`ligfit.io.segments.record_protocol`: the sheet's ``protocol``
column, else detected) decides which columns of ``properties.csv`` are filled:

``failure`` (and the final ramp of ``ramps``)
    the failure properties of :mod:`ligfit.properties`.
``subfailure``
    no failure properties; ``peak_force_N``, ``peak_elongation_mm`` (from the load-bearing
    zero) and ``peak_strain`` reached, and the stiffness and modulus over the **top of the
    loading ramp** (least squares through the loading samples between
    :data:`TOP_BAND` = 80 % and 100 % of the peak force: the region the test reached, which
    is not a linear region when the test stopped in the toe; ``linear_method`` says so).
``load-unload``, ``cyclic``
    no failure properties; ``peak_force_N``, ``peak_elongation_mm``, and per cycle the
    loading energy (area under force over rising elongation, N·mm), the unloading energy
    (area under force over falling elongation) and ``hysteresis_percent`` = 100 × (loading −
    unloading) / loading.  The columns hold the first cycle; ``n_cycles`` counts them and,
    for ``cyclic``, ``hysteresis_percent_last`` is the last cycle's; ``cycles.csv``
    (:func:`cycles_table`) holds every cycle.
``relaxation``
    no failure properties; ``peak_force_N``; the force 10 s and 100 s after the peak
    (``force_at_10s_N``, ``force_at_100s_N``, NaN when the hold is shorter) and at the end
    of the hold (``force_end_of_hold_N``); ``relaxation_percent`` = 100 × (peak − end) /
    peak; and a two-term Prony series fitted to the normalised relaxation
    G(t) = F(t_peak + t) / F(t_peak) over the hold (:func:`prony_fit`): ``tau1_s``,
    ``tau2_s`` with 95 % intervals (``tau1_s_ci95_low`` …), and ``g1``, ``g2``, ``g_inf``
    corrected for the finite ramp (:func:`ramp_corrected_g`).
``creep``
    no failure properties; ``peak_force_N`` (the held force: the median over the samples
    within 2 % of the maximum), ``peak_elongation_mm`` and ``creep_elongation_mm`` (the
    elongation gained from the first sample at the held force to the end of the hold).

Every function here is vectorised over samples.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pandas as pd

from ..core.noise import noise_sd
from ..io.protocol import cycle_tops
from ..io.segments import record_protocol

#: Fractions of the peak force between which the top-of-ramp stiffness is fitted.
TOP_BAND = (0.8, 1.0)
#: Half-width of the hold band, as a fraction of the elongation range (as the detector).
HOLD_TOLERANCE = 0.02
#: A longer hold is fitted by the Prony series as the means of this many bins evenly spaced
#: in log time, each weighted by its number of samples (:func:`log_bins`).
PRONY_POINTS = 2000

SUBFAILURE_COLUMNS = ("peak_force_N", "peak_elongation_mm", "peak_strain")
CYCLE_COLUMNS = ("peak_force_N", "peak_elongation_mm", "loading_energy_Nmm",
                 "unloading_energy_Nmm", "hysteresis_percent", "n_cycles")
RELAXATION_COLUMNS = ("peak_force_N", "force_at_10s_N", "force_at_100s_N",
                      "force_end_of_hold_N", "hold_s", "relaxation_percent", "tau1_s",
                      "tau1_s_ci95_low", "tau1_s_ci95_high", "tau2_s", "tau2_s_ci95_low",
                      "tau2_s_ci95_high", "g1", "g2", "g_inf")
CREEP_COLUMNS = ("peak_force_N", "peak_elongation_mm", "creep_elongation_mm")
#: The columns each protocol adds to properties.csv (only when the study has that protocol).
COLUMNS_BY_PROTOCOL: dict[str, tuple[str, ...]] = {
    "subfailure": SUBFAILURE_COLUMNS, "load-unload": CYCLE_COLUMNS,
    "cyclic": CYCLE_COLUMNS + ("hysteresis_percent_last",), "relaxation": RELAXATION_COLUMNS,
    "creep": CREEP_COLUMNS}


def line_fit(x: np.ndarray, y: np.ndarray) -> tuple[float, float, float]:
    """Least-squares line: slope, intercept, R²."""
    xm, ym = float(x.mean()), float(y.mean())
    dx, dy = x - xm, y - ym
    sxx = float(dx @ dx)
    slope = float(dx @ dy) / sxx if sxx > 0 else float("nan")
    resid = dy - slope * dx
    syy = float(dy @ dy)
    r2 = 1.0 - float(resid @ resid) / syy if syy > 0 else 1.0
    return slope, ym - slope * xm, r2


def top_of_ramp(xs: np.ndarray, Fs: np.ndarray, band: tuple[float, float] = TOP_BAND
                ) -> tuple[int, int, float, float, float] | None:
    """Stiffness over the top of a loading ramp: the loading samples (elongation ``xs``
    from the load-bearing zero, mm; force ``Fs``, N, ending at the peak) whose force lies
    within ``band`` × the peak force, from the first sample that reaches the band.

    Returns
    -------
    (start, end, slope_N_per_mm, intercept_N, r2) or None
        Sample indices (inclusive) of the region; None when fewer than 3 samples lie in it.
    """
    peak = float(Fs[-1])
    a = int(np.argmax(Fs >= band[0] * peak))
    b = len(Fs) - 1
    if b - a + 1 < 3:
        return None
    k, c, r2 = line_fit(xs[a:b + 1], Fs[a:b + 1])
    return a, b, k, c, r2


def cycle_energies(x: np.ndarray, F: np.ndarray, tops: np.ndarray) -> dict[str, np.ndarray]:
    """Loading and unloading energy (N·mm) and hysteresis (%) of each load–unload cycle.

    Cycle i loads from the lowest elongation before its top (after the previous top) up to
    ``tops[i]`` and unloads from there to the lowest elongation before the next top (or to
    the end of the record).  Energies are trapezoidal areas under the recorded force:
    ``loading = ∫ F dx`` over the rise, ``unloading = −∫ F dx`` over the return.
    """
    x = np.asarray(x, float)
    F = np.asarray(F, float)
    tops = np.asarray(tops, int)
    n = len(x)
    # cumulative trapezoid: W[j] = ∫_0^j F dx
    W = np.concatenate([[0.0], np.cumsum(0.5 * (F[1:] + F[:-1]) * np.diff(x))])
    bounds = np.concatenate([[0], tops, [n - 1]])
    # valley between consecutive tops (and before the first / after the last)
    seg_lo, seg_hi = bounds[:-1], bounds[1:]
    valleys = np.array([lo + int(np.argmin(x[lo:hi + 1])) for lo, hi in zip(seg_lo, seg_hi,
                                                                             strict=True)])
    start, end = valleys[:-1], valleys[1:]
    load = W[tops] - W[start]
    unload = W[tops] - W[end]
    with np.errstate(divide="ignore", invalid="ignore"):
        hyst = np.where(load > 0, 100.0 * (load - unload) / load, np.nan)
    return {"loading_energy_Nmm": load, "unloading_energy_Nmm": unload,
            "hysteresis_percent": hyst, "start": start, "top": tops, "end": end}


def _prony_basis(t: np.ndarray, taus: np.ndarray) -> np.ndarray:
    return np.column_stack([np.ones_like(t)] + [np.exp(-t / tau) for tau in taus])


def prony_fit(t: np.ndarray, y: np.ndarray, weights: np.ndarray | None = None
              ) -> dict[str, Any]:
    """Two-term Prony series y ≈ c0 + c1 exp(−t/τ1) + c2 exp(−t/τ2), τ1 < τ2.

    Variable projection: the amplitudes are linear least squares for given time constants;
    the time constants start from the best pair of a log-spaced grid (from 3 samples' time
    to 3 × the hold) and are refined with every amplitude by ``scipy.optimize.least_squares``
    on log τ.  Intervals: 95 % from the Jacobian at the optimum (residual variance from the
    fit), on log τ, so they stay positive.

    Parameters
    ----------
    t : ndarray
        Time from the start of the hold (s), increasing, first 0.
    y : ndarray
        Normalised force (1 at t = 0).
    weights : ndarray, optional
        Weight of each point (the number of samples a bin mean stands for,
        :func:`log_bins`): the fit minimises Σ w·r²; the residual variance is per point of
        unit weight.

    Returns
    -------
    dict
        ``c`` (c0, c1, c2), ``tau`` (τ1, τ2), ``tau_ci95`` ((lo, hi), (lo, hi)), ``rmse``,
        ``success`` and ``message``.
    """
    from scipy.optimize import least_squares

    t = np.asarray(t, float)
    y = np.asarray(y, float)
    sw = np.ones_like(t) if weights is None else np.sqrt(np.asarray(weights, float))
    T = float(t[-1])
    dt = float(np.min(np.diff(t))) if len(t) > 1 else T
    grid = np.geomspace(max(3 * dt, T * 1e-5), 3 * T, 24)
    best = (np.inf, grid[0], grid[-1])
    yw = y * sw
    for i, a in enumerate(grid[:-1]):
        for b in grid[i + 1:]:
            B = _prony_basis(t, np.array([a, b])) * sw[:, None]
            coef, *_ = np.linalg.lstsq(B, yw, rcond=None)
            ss = float(np.sum((B @ coef - yw) ** 2))
            if ss < best[0]:
                best = (ss, a, b)
    B = _prony_basis(t, np.array(best[1:])) * sw[:, None]
    c0, *_ = np.linalg.lstsq(B, yw, rcond=None)
    p0 = np.concatenate([c0, np.log(best[1:])])

    def resid(p: np.ndarray) -> np.ndarray:
        return (_prony_basis(t, np.exp(p[3:])) @ p[:3] - y) * sw

    sol = least_squares(resid, p0, method="lm", x_scale="jac")
    p = sol.x
    order = np.argsort(p[3:])
    c = np.concatenate([[p[0]], p[1:3][order]])
    logtau = p[3:][order]
    dof = max(len(y) - 5, 1)
    s2 = float(sol.fun @ sol.fun) / dof
    try:
        cov = np.linalg.inv(sol.jac.T @ sol.jac) * s2
        se = np.sqrt(np.clip(np.diag(cov)[3:][order], 0, None))
    except np.linalg.LinAlgError:
        se = np.full(2, np.inf)
    tau = np.exp(logtau)
    ci = [(float(np.exp(lt - 1.96 * s)), float(np.exp(lt + 1.96 * s)))
          for lt, s in zip(logtau, se, strict=True)]
    return {"c": c, "tau": tau, "tau_ci95": ci, "rmse": float(np.sqrt(s2)),
            "success": bool(sol.success), "message": str(sol.message)}


def log_bins(t: np.ndarray, y: np.ndarray, n_bins: int
             ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A long hold reduced to at most ``n_bins`` + 1 points without losing its information:
    the means of time and force over bins evenly spaced in log time (the first sample its
    own bin; early bins narrower than a sample hold one sample each), and the number of
    samples in each (the weight of its mean in :func:`prony_fit`).  Averaging, unlike
    picking one sample per bin, keeps every sample's contribution: the mean of n samples
    carries the information of all n."""
    t = np.asarray(t, float)
    y = np.asarray(y, float)
    edges = np.concatenate([[0.0], np.geomspace(max(float(t[1]), 1e-12), float(t[-1]),
                                                n_bins)])
    b = np.searchsorted(edges, t, side="left")  # t = 0 -> bin 0; (e_{j-1}, e_j] -> bin j
    n = np.bincount(b).astype(float)
    keep = n > 0
    tm = np.bincount(b, weights=t)[keep] / n[keep]
    ym = np.bincount(b, weights=y)[keep] / n[keep]
    return tm, ym, n[keep]


def ramp_corrected_g(c: np.ndarray, tau: np.ndarray, t_ramp: np.ndarray,
                     F_ramp: np.ndarray) -> tuple[np.ndarray, float]:
    """Prony amplitudes of the material from those of the hold after a finite ramp.

    Under quasi-linear viscoelasticity the hold force is F(t) = Σ cᵢ exp(−t/τᵢ) + c₀ with
    cᵢ = gᵢ ∫ exp(−(t_p − s)/τᵢ) dFₑ(s) over the ramp and c₀ = g∞ Fₑ(t_p), Fₑ the
    instantaneous elastic force.  The ramp factor hᵢ = ∫ exp(−(t_p − s)/τᵢ) dF(s) / F(t_p)
    is taken from the recorded ramp force (≈ Fₑ when the ramp is short against τ₁; the
    error is of second order in t_ramp/τ₁), then Fₑ(t_p)/F(t_p) = c₀ + Σ cᵢ/hᵢ and
    gᵢ = (cᵢ/hᵢ)/(Fₑ/F), g∞ = c₀/(Fₑ/F).  A step (hᵢ = 1) leaves them as fitted.

    Returns
    -------
    (g, g_inf)
        ``g`` holds g1, g2.
    """
    t_ramp = np.asarray(t_ramp, float)
    F_ramp = np.asarray(F_ramp, float)
    tp, Fp = float(t_ramp[-1]), float(F_ramp[-1])
    if len(t_ramp) < 2 or not Fp > 0:
        h = np.ones(2)
    else:
        s = 0.5 * (t_ramp[1:] + t_ramp[:-1])
        dF = np.diff(F_ramp)
        h = np.array([float(np.exp(-(tp - s) / ta) @ dF) / Fp for ta in tau])
        h = np.where(h > 0, h, 1.0)
    elastic = float(c[0] + np.sum(c[1:] / h))
    return (c[1:] / h) / elastic, float(c[0] / elastic)


#: the peak of a ramp–hold is fitted through the ramp's samples above this fraction of the
#: largest force (at least :data:`PEAK_FIT_MIN` of them) ...
PEAK_FIT_FRACTION = 0.7
PEAK_FIT_MIN = 5
#: ... and the end of the hold through its last this fraction of samples (at least
#: :data:`PEAK_FIT_MIN`)
END_FIT_FRACTION = 0.01


def _ramp_end_peak(t: np.ndarray, x: np.ndarray, F: np.ndarray, start: int, k: int,
                   end: int) -> tuple[int, float]:
    """The peak of a ramp–hold record from a local fit, not its single largest sample
    (which noise lifts by ~2–3 noise SDs).

    The hold starts at the first sample from ``start`` on that reaches the hold's
    elongation (the median over the samples ``k:end`` of the largest force ``k`` and the
    hold after it, less 4 noise SDs of it); the peak is the value there of a least-squares
    quadratic in time through the ramp's last samples (those above
    :data:`PEAK_FIT_FRACTION` × F[k], at least :data:`PEAK_FIT_MIN`).  The force is smooth
    along the ramp; at the hold's start the relaxation turns it down, so the fit stops there.

    Returns
    -------
    (int, float)
        The first sample of the hold and the peak force (N); ``k`` and F[k] when the ramp
        has fewer than :data:`PEAK_FIT_MIN` samples.
    """
    x_hold = float(np.median(x[k:end]))
    tol = max(4.0 * noise_sd(x[k:end]), 1e-6 * (float(np.ptp(x)) or 1.0))
    reach = np.flatnonzero(x[start:end] >= x_hold - tol)
    ke = start + int(reach[0]) if reach.size else k
    ramp = np.flatnonzero(F[start:ke + 1] < PEAK_FIT_FRACTION * float(F[k]))
    a = start + int(ramp[-1]) + 1 if ramp.size else start
    a = min(a, ke + 1 - PEAK_FIT_MIN)
    if a < start or ke - a + 1 < PEAK_FIT_MIN or not t[ke] > t[a]:
        return k, float(F[k])
    u = t[a:ke + 1] - t[ke]
    q = np.polyfit(u / -u[0], F[a:ke + 1], 2)
    return ke, float(q[-1])


def _hold_end_force(th: np.ndarray, Fh: np.ndarray) -> float:
    """The force at the end of a hold (N): the value at its last time of a least-squares
    line through its last :data:`END_FIT_FRACTION` of samples (at least :data:`PEAK_FIT_MIN`;
    the last sample itself for a shorter hold), so one noisy sample does not set it."""
    m = max(PEAK_FIT_MIN, int(END_FIT_FRACTION * th.size))
    if th.size < 2 * m or not th[-1] > th[-m]:
        return float(Fh[-1])
    u = th[-m:] - th[-1]
    slope, icpt = np.polyfit(u, Fh[-m:], 1)
    return float(icpt)


def _hold(t: np.ndarray, x: np.ndarray, F: np.ndarray, start: int
          ) -> tuple[int, float, np.ndarray, np.ndarray]:
    """The hold of a ramp–hold record: its first sample, the peak force (N, from the local
    fit of :func:`_ramp_end_peak`), time since the peak (s) and force (N) while the
    elongation stays within :data:`HOLD_TOLERANCE` × its range of the elongation at the
    largest force."""
    k = int(np.argmax(F))
    span = float(np.ptp(x))
    off = np.abs(x[k:] - x[k]) > HOLD_TOLERANCE * span
    end = k + (int(np.argmax(off)) if off.any() else len(off))
    k, Fp = _ramp_end_peak(t, x, F, start, k, end)
    return k, Fp, t[k:end] - t[k], F[k:end]


def _binned(th: np.ndarray, Fh: np.ndarray
            ) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """A hold as the Prony fit takes it: a long hold as bin means in log time with their
    counts as weights (:func:`log_bins`: every sample counts; the early, fast part of the
    relaxation keeps its samples), a short one as it is (no weights)."""
    if len(th) > PRONY_POINTS:
        return log_bins(th, Fh, PRONY_POINTS)
    return th, Fh, None


def hold_prony(time_s: np.ndarray | None, force_N: np.ndarray, elongation_mm: np.ndarray,
               start: int = 0) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """The hold of a ramp–hold record over its peak force and the two-term Prony series
    fitted to it, as :func:`relaxation_properties` fits it (for a figure): time since the
    peak (s; bin means in log time for a long hold), F/F_peak and the fitted F/F_peak.
    None without a time column or with a hold too short for the fit."""
    if time_s is None:
        return None
    F = np.asarray(force_N, float)
    _, Fp, th, Fh = _hold(np.asarray(time_s, float), np.asarray(elongation_mm, float), F,
                          start)
    if len(th) < 8 or not th[-1] > 0 or np.any(np.diff(th) <= 0) or not Fp > 0:
        return None
    th, Fh, w = _binned(th, Fh)
    fit = prony_fit(th, Fh / Fp, w)
    return th, Fh / Fp, _prony_basis(th, fit["tau"]) @ fit["c"]


def relaxation_properties(time_s: np.ndarray | None, elongation_mm: np.ndarray,
                          force_N: np.ndarray, start: int = 0) -> tuple[dict[str, float],
                                                                        list[str]]:
    """Peak, forces in the hold, % relaxation and the Prony fit of one ramp–hold record.

    The hold starts at the peak force and lasts while elongation stays within
    :data:`HOLD_TOLERANCE` × its range of the elongation there.  ``start``: the first
    sample of the ramp (the load-bearing zero) for the ramp correction.

    Returns
    -------
    (values, notes)
        Columns of :data:`RELAXATION_COLUMNS` (NaN where not defined) and notes in words.
    """
    out = {k: float("nan") for k in RELAXATION_COLUMNS}
    notes: list[str] = []
    x = np.asarray(elongation_mm, float)
    F = np.asarray(force_N, float)
    k = int(np.argmax(F))
    Fp = float(F[k])
    out["peak_force_N"] = Fp
    if time_s is None:
        notes.append("relaxation record without a time column: no forces in time, no Prony "
                     "fit; export the time channel")
        return out, notes
    t = np.asarray(time_s, float)
    k, Fp, th, Fh = _hold(t, x, F, start)
    out["peak_force_N"] = Fp
    F_end = _hold_end_force(th, Fh)
    out["hold_s"] = float(th[-1])
    out["force_end_of_hold_N"] = F_end
    out["relaxation_percent"] = 100.0 * (Fp - F_end) / Fp
    for s, col in ((10.0, "force_at_10s_N"), (100.0, "force_at_100s_N")):
        if th[-1] >= s:
            out[col] = float(np.interp(s, th, Fh))
    if len(th) < 8 or not th[-1] > 0 or np.any(np.diff(th) <= 0):
        notes.append(f"relaxation hold of {len(th)} samples ({th[-1]:.3g} s) with time not "
                     "increasing strictly or too short for a two-term Prony fit")
        return out, notes
    th, Fh, w = _binned(th, Fh)
    fit = prony_fit(th, Fh / Fp, w)
    if not fit["success"]:
        notes.append(f"the two-term Prony fit of the relaxation did not converge "
                     f"({fit['message']}); tau1_s and tau2_s are its last values")
    tau = fit["tau"]
    for i, name in enumerate(("tau1_s", "tau2_s")):
        out[name] = float(tau[i])
        out[f"{name}_ci95_low"], out[f"{name}_ci95_high"] = fit["tau_ci95"][i]
    g, ginf = ramp_corrected_g(fit["c"], tau, t[start:k + 1], F[start:k + 1])
    out["g1"], out["g2"], out["g_inf"] = float(g[0]), float(g[1]), ginf
    notes += _unphysical_weights(out["g1"], out["g2"], ginf)
    ramp = float(t[k] - t[start])
    if ramp > 0.1 * tau[0]:
        notes.append(f"the ramp ({ramp:.3g} s) is not short against tau1 ({tau[0]:.3g} s): "
                     "g1, g2 are corrected for it from the recorded ramp force, an "
                     "approximation that degrades as the ramp lengthens")
    if tau[1] > th[-1]:
        notes.append(f"tau2 ({tau[1]:.3g} s) is longer than the hold ({th[-1]:.3g} s): it is "
                     "poorly determined (see its interval)")
    return out, notes


def _unphysical_weights(g1: float, g2: float, g_inf: float) -> list[str]:
    """A note for weights no relaxing material has: a negative g1, g2 or g_inf (a force
    that rises while held) or g_inf above 1.  The fit's numbers are then a curve's
    description, not material constants."""
    bad = [f"{n} = {v:.3g}" for n, v in (("g1", g1), ("g2", g2), ("g_inf", g_inf))
           if math.isfinite(v) and v < 0]
    if math.isfinite(g_inf) and g_inf > 1:
        bad.append(f"g_inf = {g_inf:.3g} > 1")
    if not bad:
        return []
    return [f"the two-term Prony fit has a negative or non-physical weight ({', '.join(bad)}): "
            "its tau1_s, tau2_s and weights describe this curve, not a relaxing material; "
            "check the hold (drift, a slipping grip, a force offset)"]


def _tops(name: str, x: np.ndarray, tops: tuple[int, ...]) -> np.ndarray:
    """Cycle tops of a load-unload or cyclic record: the detector's (cyclic), else the
    elongation maxima :func:`ligfit.io.protocol.cycle_tops` finds, else the largest."""
    tp = np.asarray(tops if name == "cyclic" and len(tops) >= 2 else cycle_tops(x), int)
    return tp if tp.size else np.array([int(np.argmax(x))])


CYCLES_COLUMNS = ["specimen", "protocol", "cycle", "top_elongation_mm", "peak_force_N",
                  "loading_energy_Nmm", "unloading_energy_Nmm", "hysteresis_percent"]


def specimen_cycles(sp: Any) -> tuple[np.ndarray, np.ndarray, dict[str, np.ndarray]]:
    """The recorded elongation (mm) and force (N) of a ``load-unload`` or ``cyclic``
    specimen and its cycles (:func:`cycle_energies`: ``start``, ``top``, ``end`` indices,
    energies, hysteresis)."""
    name = record_protocol(sp).name
    c = sp.curve
    x, F = np.asarray(c.elongation_mm, float), np.asarray(c.force_N, float)
    tp = _tops(name, x, tuple(c.protocol.peaks) if c.protocol is not None else ())
    return x, F, cycle_energies(x, F, tp)


def cycles_table(study: Any) -> pd.DataFrame:
    """``cycles.csv``: one row per load–unload cycle of every ``load-unload`` or ``cyclic``
    record (``top_elongation_mm`` on the recorded axis; energies as :func:`cycle_energies`).
    Empty (with its columns) when the study has no such record."""
    rows = []
    for sp in study.specimens:
        name = record_protocol(sp).name
        if name not in ("load-unload", "cyclic"):
            continue
        x, F, e = specimen_cycles(sp)
        tp = e["top"]
        for i in range(len(tp)):
            lo, hi = int(e["start"][i]), int(e["end"][i])
            rows.append({"specimen": sp.id, "protocol": name, "cycle": i + 1,
                         "top_elongation_mm": float(x[tp[i]]),
                         "peak_force_N": float(np.max(F[lo:hi + 1])),
                         "loading_energy_Nmm": float(e["loading_energy_Nmm"][i]),
                         "unloading_energy_Nmm": float(e["unloading_energy_Nmm"][i]),
                         "hysteresis_percent": float(e["hysteresis_percent"][i])})
    return pd.DataFrame(rows, columns=CYCLES_COLUMNS)


def protocol_values(name: str, time_s: np.ndarray | None, x: np.ndarray, F: np.ndarray,
                    a: Any, length_mm: float, tops: tuple[int, ...] = ()
                    ) -> tuple[dict[str, float], list[str]]:
    """The columns protocol ``name`` adds (:data:`COLUMNS_BY_PROTOCOL`) for one record.

    Parameters
    ----------
    name : str
        The record's protocol.
    time_s, x, F : ndarray
        The record as analysed (s, mm, N).
    a : CurveAnalysis
        Its analysis (load-bearing zero, peak index).
    length_mm : float
        Resting length (mm).
    tops : tuple of int
        Cycle tops found by the detector (``cyclic``).
    """
    notes: list[str] = []
    out: dict[str, float] = {}
    if name in ("subfailure", "creep", "load-unload", "cyclic"):
        out["peak_force_N"] = float(a.failure_force_N)
        out["peak_elongation_mm"] = float(a.failure_elongation_mm)
    if name == "subfailure":
        out["peak_strain"] = float(a.failure_elongation_mm) / length_mm
    elif name == "creep":
        # the hold: the run of samples within HOLD_TOLERANCE of the maximum force; it starts
        # where the ramp first reaches the held force (the run's median), so the ramp's
        # last 2 % is not counted as creep
        near = F >= (1 - HOLD_TOLERANCE) * float(np.max(F))
        k0 = int(np.argmax(near))
        low = np.flatnonzero(~near[k0:])
        stop = k0 + (int(low[0]) if low.size else len(F) - k0)
        k0 = k0 + int(np.argmax(F[k0:stop] >= float(np.median(F[k0:stop]))))
        out["peak_force_N"] = float(np.median(F[k0:stop]))
        out["peak_elongation_mm"] = float(np.max(x[k0:stop]) - a.zero_offset_mm)
        out["creep_elongation_mm"] = float(np.max(x[k0:stop]) - x[k0])
    elif name in ("load-unload", "cyclic"):
        tp = _tops(name, x, tops)
        e = cycle_energies(x, F, tp)
        out["loading_energy_Nmm"] = float(e["loading_energy_Nmm"][0])
        out["unloading_energy_Nmm"] = float(e["unloading_energy_Nmm"][0])
        out["hysteresis_percent"] = float(e["hysteresis_percent"][0])
        out["n_cycles"] = float(len(tp))
        if name == "cyclic":
            out["hysteresis_percent_last"] = float(e["hysteresis_percent"][-1])
        if float(x[-1] - x[e["top"][-1]]) >= 0:
            notes.append("the record ends at its last top without unloading: that cycle's "
                         "unloading energy is 0")
    elif name == "relaxation":
        v, n = relaxation_properties(time_s, x, F, start=int(a.zero_index))
        out.update(v)
        notes += n
    return out, notes
