"""Robustness matrix (issue 35): bias and spread of each per-curve property against the known
truth of SYNTHETIC curves under white noise (three levels), a one-sample spike, baseline
drift, correlated noise, a long toe and coarse sampling.

Failure curves: a quadratic toe to 2 mm (tangent), linear at 100 N/mm to 8 mm, a 2 mm yield
region whose slope falls to 35 N/mm, peak 835 N at 10 mm, then a drop to 10 % (L0 = 30 mm,
A = 60 mm²); the long toe is an exponential toe to 44 % of the 900 N peak (toe end 8.05 mm),
then linear at 100 N/mm.  Ramp-hold records: a QLV material (k = 500 N/mm to 1 mm in 1 s,
G = 0.5 + 0.3 e^{−t/1 s} + 0.2 e^{−t/50 s}), 150 s hold at 100 Hz.  Every truth is a
closed form computed here.  Each cell is the mean relative error (bias, %) ± its SD over
the replicates (spread, %); ``peak``/``relax`` of relaxation in N and percentage points.

Run: ``python benchmarks/robustness.py [--reps N] [--markdown]`` (about a minute at 20
replicates on the 2-core machine).  It imports whichever ligfit is on the path, so the same
script measures the code before a change (``PYTHONPATH=old/src``).
"""

from __future__ import annotations

import argparse
import warnings
from collections.abc import Callable

import numpy as np

from ligfit.core.settings import AnalysisSettings
from ligfit.properties import analyze_curve

try:
    from ligfit.properties.protocols import relaxation_properties
except ImportError:  # the layout before the stage packages (issue 38)
    from ligfit.protocol_properties import relaxation_properties  # type: ignore

L0, AREA = 30.0, 60.0
K = 100.0


def piecewise() -> tuple[Callable[[np.ndarray], np.ndarray], dict[str, float], float]:
    """SYNTHETIC failure curve and its closed-form truth (module docstring)."""
    XT, XY, D, E = 2.0, 8.0, 2.0, 0.35
    FY = K * (XY - XT / 2)
    FP = FY + K * D * (1 + E) / 2
    XP = XY + D

    def f(x: np.ndarray) -> np.ndarray:
        u = x - XY
        F = np.where(x < 0, 0.0, np.where(
            x < XT, K * x**2 / (2 * XT), np.where(
                x < XY, K * (x - XT / 2), FY + K * u - (1 - E) * K * u**2 / (2 * D))))
        return np.where(x > XP, 0.1 * FP, F)
    x0 = float(np.sqrt(2 * XT * 0.01 * FP / K))
    shift = 0.002 * L0
    u = np.sqrt(2 * D * shift / (1 - E))
    xx = np.linspace(x0, XP, 2_000_001)
    yy = f(xx)
    W = float(np.sum(0.5 * (yy[1:] + yy[:-1]) * np.diff(xx)))
    truth = {"Ff": FP, "xf": XP - x0, "k": K, "W": W, "Fy_off": FY + K * u - K * shift,
             "toe": XT - x0, "zero": x0}
    return f, truth, XP


def long_toe() -> tuple[Callable[[np.ndarray], np.ndarray], dict[str, float], float]:
    """SYNTHETIC exponential toe F = 100(e^{0.2x} − 1) to 400 N, then linear at 100 N/mm."""
    xt = float(np.log(5.0) / 0.2)
    XP = xt + 5.0

    def f(x: np.ndarray) -> np.ndarray:
        F = np.where(x < 0, 0.0, np.where(x < xt, 100.0 * (np.exp(0.2 * x) - 1),
                                          400.0 + K * (x - xt)))
        return np.where(x > XP, 90.0, F)
    x0 = float(np.log(1 + 0.01 * 900.0 / 100.0) / 0.2)
    W = 100.0 * ((np.exp(0.2 * xt) - np.exp(0.2 * x0)) / 0.2 - (xt - x0)) + \
        400.0 * (XP - xt) + K * (XP - xt) ** 2 / 2
    truth = {"Ff": 900.0, "xf": XP - x0, "k": K, "W": float(W), "Fy_off": np.nan,
             "toe": xt - x0, "zero": x0}
    return f, truth, XP


def ar1(rng: np.random.Generator, n: int, sd: float, rho: float = 0.9) -> np.ndarray:
    """Correlated noise: AR(1) of lag-one correlation ``rho`` and marginal SD ``sd``."""
    from scipy.signal import lfilter

    e = rng.normal(0.0, sd * np.sqrt(1 - rho**2), n)
    return np.asarray(lfilter([1.0], [1.0, -rho], e))


#: condition: (curve, samples per mm, white noise SD N, extra: spike | drift | ar1 | None)
FAILURE_CASES: dict[str, tuple[str, float, float, str | None]] = {
    "clean": ("piecewise", 100, 0.0, None),
    "white 0.5 N": ("piecewise", 100, 0.5, None),
    "white 2 N": ("piecewise", 100, 2.0, None),
    "white 5 N": ("piecewise", 100, 5.0, None),
    "spike +500 N": ("piecewise", 100, 0.5, "spike"),
    "drift +5 N": ("piecewise", 100, 0.5, "drift"),
    "AR(1) 0.9, 2 N": ("piecewise", 100, 0.0, "ar1"),
    "long toe, 0.5 N": ("long toe", 100, 0.5, None),
    "coarse 10/mm, 0.5 N": ("piecewise", 10, 0.5, None),
    "fine 1200/mm, 1 N": ("piecewise", 1200, 1.0, None),
}


def failure_row(case: str, reps: int) -> dict[str, tuple[float, float]]:
    curve, per_mm, noise, extra = FAILURE_CASES[case]
    f, truth, XP = piecewise() if curve == "piecewise" else long_toe()
    errs: dict[str, list[float]] = {k: [] for k in ("Ff", "xf", "k", "W", "Fy_off", "toe",
                                                     "zero")}
    for seed in range(reps):
        rng = np.random.default_rng(1000 + seed)
        x = np.linspace(-1.0, XP + 1.0, int((XP + 2.0) * per_mm) + 1)
        x = x + rng.uniform(0, 1.0 / per_mm)  # the samples do not fall on the truth's corners
        F = f(x) + rng.normal(0.0, noise, x.size)
        if extra == "spike":
            F[int(np.argmin(np.abs(x - truth["zero"] - 8.0)))] += 500.0
        elif extra == "drift":
            F = F + 5.0 * (x - x[0]) / np.ptp(x)
        elif extra == "ar1":
            F = F + ar1(rng, x.size, 2.0)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            a = analyze_curve(x, F, L0, AREA)
            b = analyze_curve(x, F, L0, AREA, AnalysisSettings(yield_method="offset"))
        got = {"Ff": a.failure_force_N, "xf": a.failure_elongation_mm,
               "k": a.stiffness_N_per_mm, "W": a.energy_to_failure_Nmm,
               "Fy_off": b.yield_force_N, "toe": a.toe_end_mm, "zero": a.zero_offset_mm}
        for key, v in got.items():
            t = truth[key]
            if key == "zero":
                errs[key].append(float(v - t))  # mm
            elif np.isfinite(t):
                errs[key].append(100.0 * (float(v) / t - 1.0))
    return {k: (float(np.mean(v)), float(np.std(v, ddof=1))) if v else (np.nan, np.nan)
            for k, v in errs.items()}


def ramp_hold(hz: float, noise: float, seed: int, extra: str | None
              ) -> tuple[np.ndarray, np.ndarray, np.ndarray, float, float]:
    """SYNTHETIC QLV ramp-hold (module docstring): time, elongation, force, true peak and
    true end-of-hold force."""
    g, tau, ginf, k, t_r, hold = (0.3, 0.2), (1.0, 50.0), 0.5, 500.0, 1.0, 150.0
    rng = np.random.default_rng(2000 + seed)
    t = np.arange(0.0, t_r + hold + 0.5 / hz, 1.0 / hz)
    t = np.concatenate([t[t < t_r], [t_r], t[t > t_r]])  # a sample at the ramp's end
    v = 1.0 / t_r
    x = np.minimum(v * t, 1.0)

    def force(tt: np.ndarray) -> np.ndarray:
        tr = np.minimum(tt, t_r)
        out = ginf * tr
        for gi, ti in zip(g, tau, strict=True):
            out = out + gi * ti * (np.exp(-(tt - tr) / ti) - np.exp(-tt / ti))
        return k * v * out
    F0 = force(t)
    F = F0 + rng.normal(0.0, noise, t.size)
    if extra == "spike":
        F[int(np.argmin(np.abs(t - t_r))) + 3] += 100.0
    elif extra == "drift":
        F = F + 2.0 * t / t[-1]
    elif extra == "ar1":
        F = F + ar1(rng, t.size, 2.0)
    return t, x, F, float(force(np.array([t_r]))[0]), float(F0[-1])


RELAX_CASES: dict[str, tuple[float, float, str | None]] = {
    "clean": (100.0, 0.0, None), "white 0.5 N": (100.0, 0.5, None),
    "white 2 N": (100.0, 2.0, None), "white 5 N": (100.0, 5.0, None),
    "spike +100 N": (100.0, 0.5, "spike"), "drift +2 N": (100.0, 0.5, "drift"),
    "AR(1) 0.9, 2 N": (100.0, 0.0, "ar1"), "coarse 10 Hz, 0.5 N": (10.0, 0.5, None),
}


def relax_row(case: str, reps: int) -> dict[str, tuple[float, float]]:
    hz, noise, extra = RELAX_CASES[case]
    errs: dict[str, list[float]] = {"peak": [], "relax": [], "tau1": [], "tau2": []}
    for seed in range(reps):
        t, x, F, Fp, Fe = ramp_hold(hz, noise, seed, extra)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            v, _ = relaxation_properties(t, x, F)
        errs["peak"].append(v["peak_force_N"] - Fp)
        errs["relax"].append(v["relaxation_percent"] - 100.0 * (Fp - Fe) / Fp)
        errs["tau1"].append(100.0 * (v["tau1_s"] / 1.0 - 1))
        errs["tau2"].append(100.0 * (v["tau2_s"] / 50.0 - 1))
    return {k: (float(np.mean(e)), float(np.std(e, ddof=1))) for k, e in errs.items()}


def cell(m: tuple[float, float], digits: int = 2) -> str:
    if not np.isfinite(m[0]):
        return "n/a"
    return f"{m[0]:+.{digits}f} ± {m[1]:.{digits}f}"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--reps", type=int, default=20)
    ap.add_argument("--markdown", action="store_true", help="print markdown tables")
    args = ap.parse_args()
    cols = [("Ff", "failure force %"), ("xf", "failure elong. %"), ("k", "stiffness %"),
            ("W", "energy %"), ("Fy_off", "offset yield F %"), ("toe", "toe end %"),
            ("zero", "zero mm")]
    print("| failure curve | " + " | ".join(c[1] for c in cols) + " |")
    print("|---" * (len(cols) + 1) + "|")
    for case in FAILURE_CASES:
        r = failure_row(case, args.reps)
        print(f"| {case} | " + " | ".join(cell(r[c[0]], 3 if c[0] == "zero" else 2)
                                          for c in cols) + " |")
    print()
    rcols = [("peak", "peak N"), ("relax", "relaxation pts"), ("tau1", "tau1 %"),
             ("tau2", "tau2 %")]
    print("| ramp-hold | " + " | ".join(c[1] for c in rcols) + " |")
    print("|---" * (len(rcols) + 1) + "|")
    for case in RELAX_CASES:
        r = relax_row(case, args.reps)
        print(f"| {case} | " + " | ".join(cell(r[c[0]], 3 if c[0] == "relax" else 2)
                                          for c in rcols) + " |")


if __name__ == "__main__":
    main()
