"""Coverage of ligfit's 95 % intervals of a De Vita–Slaughter fit, by simulation (issue 36).

SYNTHETIC replicate studies of 3 rates (0.003, 0.03, 0.3 1/s) × 4 or 6 specimens, each
specimen one ramp at constant crosshead speed to 30 % strain, with known parameters.  The
curves are written by an INDEPENDENT generator: eq. S1 of SPEC §4 in closed form, written
here from the spec (scipy.special.gammainc, not ligfit's model code) and checked against
adaptive quadrature (scipy.integrate.quad) at start-up.

Scenarios (SD of the noise 3 N, about 1.2 % of a curve's peak force):

- ``white``: one parameter set, independent noise;
- ``ar1``: one parameter set, AR(1) noise along each curve, φ = 0.95 (stationary);
- ``scatter``: every specimen its own K and η, log-normal with log-SD 0.25 and 0.3 and mean
  the nominal value (the force is linear in K and η, so the average curve of the population
  is exactly the curve of the nominal values: what a global fit estimates); white noise;
- ``both``: scatter and AR(1).

Every interval ligfit offers is scored: ``ci95`` (the default), ``white_ci95`` (asymptotic,
independent samples), ``profile_ci95`` (``--intervals profile``, optional: --profile),
``bootstrap_ci95`` (``--bootstrap B``, optional: --bootstrap B), and the population fit's
``median_ci95`` (``--population``, optional: --population; scored against the median of the
scatter distribution, its estimand).  An open end counts as covering.  The Monte Carlo
error of a coverage p over R studies is √(p(1 − p)/R).

    nice -n 10 python benchmarks/coverage.py --reps 200 --out benchmarks/results/coverage.jsonl
    python benchmarks/coverage.py --table benchmarks/results/coverage.jsonl
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import numpy as np
from scipy.integrate import quad
from scipy.special import gamma, gammainc

RATES_PER_S = (0.003, 0.03, 0.3)
TRUTH = {"alpha": 0.12, "beta": 2.5, "K_MPa": 60.0, "eta_MPa_s": 6.0}
SCATTER_LOG_SD = {"K_MPa": 0.25, "eta_MPa_s": 0.3}
NOISE_SD_N = 5.0
PHI = 0.95
MAX_STRAIN = 0.3
SAMPLES = 80
SCENARIOS = {  # name: (scatter, AR(1))
    "white": (False, False), "ar1": (False, True), "scatter": (True, False),
    "both": (True, True)}
NAMES = tuple(TRUTH)


# --- the independent generator (SPEC §4, eq. S1) -----------------------------------------
def stress_MPa(eps: np.ndarray, rate: np.ndarray, alpha: float, beta: float, K: float,
               eta: float) -> np.ndarray:
    """P(ε, ε̇) = K G(ε) + η ε̇ F(ε), G = ε F − α Γ(1 + 1/β) P_reg(1 + 1/β, (ε/α)^β)."""
    e = np.maximum(np.asarray(eps, float), 0.0)
    z = (e / alpha) ** beta
    F = -np.expm1(-z)
    G = e * F - alpha * gamma(1.0 + 1.0 / beta) * gammainc(1.0 + 1.0 / beta, z)
    return np.where(e > 0, K * G + eta * rate * F, 0.0)


def stress_quad(e: float, rate: float, alpha: float, beta: float, K: float, eta: float
                ) -> float:
    """Eq. S1 by adaptive quadrature of ∫₀^ε [K (ε − x) + η ε̇] f(x) dx."""
    def f(x: float) -> float:
        return beta / alpha * (x / alpha) ** (beta - 1) * math.exp(-(x / alpha) ** beta)
    return quad(lambda x: (K * (e - x) + eta * rate) * f(x), 0.0, e, epsabs=0,
                epsrel=1e-12, limit=200)[0]


def check_generator() -> None:
    for beta in (0.8, 2.0, 4.5):
        for e in (0.01, 0.1, 0.26):
            a = float(stress_MPa(np.array([e]), np.array([0.3]), 0.12, beta, 60.0, 6.0)[0])
            b = stress_quad(e, 0.3, 0.12, beta, 60.0, 6.0)
            assert abs(a - b) <= 1e-9 * abs(b), (beta, e, a, b)


def ar1(rng: np.random.Generator, n: int, phi: float, sd: float) -> np.ndarray:
    """Stationary AR(1) noise of marginal SD ``sd``."""
    e = np.empty(n)
    e[0] = rng.normal(0.0, sd)
    innov = rng.normal(0.0, sd * math.sqrt(1.0 - phi ** 2), n)
    for i in range(1, n):
        e[i] = phi * e[i - 1] + innov[i]
    return e


def study(rng: np.random.Generator, per_rate: int, scatter: bool, correlated: bool
          ) -> list[Any]:
    """One SYNTHETIC study as ligfit FitCurves (constant crosshead speed v = rate · L0)."""
    from ligfit.fitting.curves import FitCurve
    curves = []
    for rate in RATES_PER_S:
        for j in range(per_rate):
            L0 = float(rng.uniform(27.0, 33.0))
            A = float(rng.uniform(40.0, 60.0))
            p = dict(TRUTH)
            if scatter:
                for k, s in SCATTER_LOG_SD.items():
                    p[k] = TRUTH[k] * math.exp(s * rng.normal() - s * s / 2.0)
            v = rate * L0
            dL = np.linspace(0.0, MAX_STRAIN * L0, SAMPLES + 1)[1:]
            t = dL / v
            eps = np.log1p(dL / L0)
            erate = v / (L0 + dL)
            F = A * stress_MPa(eps, erate, p["alpha"], p["beta"], p["K_MPa"], p["eta_MPa_s"])
            noise = (ar1(rng, SAMPLES, PHI, NOISE_SD_N) if correlated
                     else rng.normal(0.0, NOISE_SD_N, SAMPLES))
            curves.append(FitCurve(specimen=f"S{rate:g}-{j}", group=f"{rate:g}",
                                   strain_rate_per_s=rate, time_s=t, elongation_mm=dL,
                                   force_N=F + noise, log_strain_rate_per_s=erate,
                                   area_mm2=A, length_mm=L0, rate_definition="crosshead"))
    return curves


# --- one replicate ---------------------------------------------------------------------
def covered(ci: Iterable[float | None] | None, truth: float) -> bool | None:
    if ci is None:
        return None
    lo, hi = list(ci)
    return (lo is None or lo <= truth) and (hi is None or truth <= hi)


def replicate(seed: int, per_rate: int, scenario: str, opts: argparse.Namespace
              ) -> dict[str, Any]:
    import ligfit
    scatter, correlated = SCENARIOS[scenario]
    rng = np.random.default_rng(seed)
    curves = study(rng, per_rate, scatter, correlated)
    start = {"alpha": TRUTH["alpha"] * math.exp(rng.normal(0, 0.2)),
             "beta": TRUTH["beta"] * math.exp(rng.normal(0, 0.1)),
             "K_MPa": TRUTH["K_MPa"], "eta_MPa_s": TRUTH["eta_MPa_s"]}
    t0 = time.perf_counter()
    r = ligfit.fit(curves, initial=start, max_strain=MAX_STRAIN, max_points_per_curve=None,
                   intervals="profile" if opts.profile else "asymptotic",
                   bootstrap=opts.bootstrap, workers=1, seed=seed)
    seconds = time.perf_counter() - t0
    out: dict[str, Any] = {"scenario": scenario, "per_rate": per_rate, "seed": seed,
                           "seconds": seconds, "success": r.success,
                           "ci_method": r.parameters["alpha"].ci_method, "cover": {}}
    warn = " ".join(r.warnings)
    out["warn_correlated"] = "residuals are correlated" in warn
    out["warn_scatter"] = "scatter more than their noise" in warn
    out["warn_calibration"] = "not calibrated" in warn
    out["lag1_median"] = r.goodness.get("residual_lag1_median")
    out["scatter_ratio"] = r.goodness.get("specimen_scatter_ratio")
    for n in NAMES:
        p = r.parameters[n]
        cov: dict[str, bool | None] = {
            "ci95": covered(p.ci95, TRUTH[n]),
            "white_ci95": covered(p.white_ci95 if p.white_ci95 is not None
                                  else p.asymptotic_ci95, TRUTH[n]),
            "profile_ci95": covered(p.profile_ci95, TRUTH[n]),
            "bootstrap_ci95": covered(p.bootstrap_ci95, TRUTH[n]),
            "bootstrap_studentized_ci95": covered(p.bootstrap_studentized_ci95, TRUTH[n])}
        out["cover"][n] = {k: v for k, v in cov.items() if v is not None}
    if opts.population:
        t1 = time.perf_counter()
        pop = ligfit.fit(curves, initial=start, max_strain=MAX_STRAIN,
                         max_points_per_curve=None, population=True)
        out["population_seconds"] = time.perf_counter() - t1
        for n in NAMES:
            # the population median's estimand: exp(E log K) = K exp(−s²/2) under scatter
            s = SCATTER_LOG_SD.get(n, 0.0) if scatter else 0.0
            target = TRUTH[n] * math.exp(-s * s / 2.0)
            c = covered(pop.parameters[n].ci95, target)
            if c is not None:
                out["cover"][n]["population_ci95"] = c
    return out


# --- the table -------------------------------------------------------------------------
def table(rows: list[dict[str, Any]]) -> str:
    """Markdown table: per (scenario, specimens per rate) and interval, coverage of each
    parameter ± Monte Carlo error, and how often each warning was given."""
    groups: dict[tuple[int, str], list[dict[str, Any]]] = {}
    for r in rows:
        groups.setdefault((r["per_rate"], r["scenario"]), []).append(r)
    order = {s: i for i, s in enumerate(SCENARIOS)}
    lines = ["| design | interval | studies | " + " | ".join(NAMES)
             + " | warns correlated | warns scatter |",
             "|---|---|---|" + "---|" * len(NAMES) + "---|---|"]
    for (per_rate, scen), rs in sorted(groups.items(), key=lambda kv: (-kv[0][0],
                                                                          order[kv[0][1]])):
        kinds = ["ci95", "white_ci95", "profile_ci95", "bootstrap_ci95",
                 "bootstrap_studentized_ci95", "population_ci95"]
        for kind in kinds:
            cells = []
            n_used = 0
            for n in NAMES:
                vals = [r["cover"][n][kind] for r in rs if kind in r["cover"][n]]
                if not vals:
                    cells.append("")
                    continue
                p = float(np.mean(vals))
                n_used = max(n_used, len(vals))
                cells.append(f"{100 * p:.1f} ± {100 * math.sqrt(p * (1 - p) / len(vals)):.1f}")
            if not n_used:
                continue
            name = ("default ci95 (" + rs[0]["ci_method"] + ")" if kind == "ci95" else kind)
            # the warnings of the fits that gave the default interval
            own = [r for r in rs if "ci95" in r["cover"][NAMES[0]]]
            wc = (f"{100 * np.mean([r['warn_correlated'] for r in own]):.0f} %"
                  if kind == "ci95" and own else "")
            ws = (f"{100 * np.mean([r['warn_scatter'] for r in own]):.0f} %"
                  if kind == "ci95" and own else "")
            lines.append(f"| 3 × {per_rate}, {scen} | {name} | {n_used} | "
                         + " | ".join(cells) + f" | {wc} | {ws} |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--reps", type=int, default=200)
    ap.add_argument("--first-seed", type=int, default=0)
    ap.add_argument("--per-rate", default="6,4")
    ap.add_argument("--scenarios", default=",".join(SCENARIOS))
    ap.add_argument("--profile", action="store_true")
    ap.add_argument("--population", action="store_true")
    ap.add_argument("--bootstrap", type=int, default=0)
    ap.add_argument("--out", type=Path)
    ap.add_argument("--table", type=Path, nargs="*")
    opts = ap.parse_args(argv)
    if opts.table is not None:
        rows = [json.loads(line) for f in opts.table for line in f.read_text().splitlines()
                if line.strip()]
        print(table(rows))
        return
    check_generator()
    from ligfit.core.threads import single_blas_thread
    rows = []
    out = opts.out.open("a") if opts.out else None
    with single_blas_thread():
        for per_rate in [int(x) for x in opts.per_rate.split(",")]:
            for scen in opts.scenarios.split(","):
                t0 = time.perf_counter()
                for k in range(opts.reps):
                    seed = 1_000_000 * per_rate + 10_000 * list(SCENARIOS).index(scen) \
                        + opts.first_seed + k
                    row = replicate(seed, per_rate, scen, opts)
                    rows.append(row)
                    if out:
                        out.write(json.dumps(row) + "\n")
                        out.flush()
                print(f"3 x {per_rate} {scen}: {opts.reps} studies in "
                      f"{time.perf_counter() - t0:.0f} s", file=sys.stderr, flush=True)
    print(table(rows))


if __name__ == "__main__":
    main()
