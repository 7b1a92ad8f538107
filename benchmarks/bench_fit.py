"""Global fit of 18 curves (~50,000 points) (goal < 1 s) and a 200-resample specimen bootstrap
on 2 cores (goal < 60 s); scipy least_squares with the analytic Jacobian beside lmfit."""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))

import ligfit  # noqa: E402
from ligfit.fitting import FitCurve, fit  # noqa: E402
from ligfit.fitting.problem import _Problem, _weights  # noqa: E402


def synthetic(n_total: int = 50_000) -> list[FitCurve]:
    """SYNTHETIC curves from the model, per-specimen geometry, 1 N noise."""
    true = ligfit.DeVitaSlaughter(alpha=0.2, beta=2.5, K_MPa=300.0, eta_MPa_s=50.0)
    rng = np.random.default_rng(0)
    out = []
    per = n_total // 18
    for rate in (0.003, 0.03, 0.3):
        for k in range(6):
            A, L = rng.uniform(45, 95), rng.uniform(30, 35)
            s = ligfit.simulate(true, ligfit.ConstantCrosshead(rate, 0.3, n=per), area_mm2=A,
                                length_mm=L)
            out.append(FitCurve(f"S{k}", f"{rate:g}", rate, s.time_s, s.elongation_mm,
                                s.force_N + rng.normal(0, 1, per), s.log_strain_rate_per_s, A,
                                L, "crosshead"))
    return out


def main() -> None:
    curves = synthetic()
    n = sum(len(c.force_N) for c in curves)
    start = dict(alpha=0.5, beta=2.0, K_MPa=1000.0, eta_MPa_s=70.0)
    fit(curves, initial=start)  # warm-up
    t = time.perf_counter()
    r = fit(curves, initial=start)
    dt = time.perf_counter() - t
    print(f"global fit, {len(curves)} curves, {n} points: {dt:.2f} s (goal < 1 s), "
          f"{r.nfev} evaluations, alpha={r.values()['alpha']:.4f}")
    try:
        import lmfit
    except ImportError:
        print("lmfit not installed: pip install lmfit to compare")
    else:
        cls = ligfit.DeVitaSlaughter
        prob = _Problem(cls, curves, list(start), {}, _weights(curves, "curve"))
        params = lmfit.Parameters()
        for p in cls.parameter_table:
            params.add(p.name, value=start[p.name], min=p.lower, max=p.upper)

        def resid(ps: lmfit.Parameters) -> np.ndarray:
            return prob.w * (prob.A * cls(**ps.valuesdict()).nominal_stress_MPa(prob.e, prob.r)
                             - prob.F)
        t = time.perf_counter()
        out = lmfit.minimize(resid, params, method="least_squares")
        dl = time.perf_counter() - t
        print(f"lmfit.minimize (least_squares, numerical Jacobian): {dl:.2f} s, {out.nfev} "
              f"evaluations, alpha={out.params['alpha'].value:.4f} -> ligfit is "
              f"{dl / dt:.1f}x faster")
    t = time.perf_counter()
    rb = fit(curves, initial=start, bootstrap=200, workers=2, max_points_per_curve=None)
    db = time.perf_counter() - t
    print(f"200-resample bootstrap on 2 cores: {db:.1f} s (goal < 60 s); alpha 95 % "
          f"{rb.parameters['alpha']['bootstrap_ci95']}")


if __name__ == "__main__":
    main()
