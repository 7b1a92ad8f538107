"""Global fit of 18 curves (~50,000 points) (goal < 1 s with origin=recorded, < 3 s with
origin=fit), profile-likelihood intervals of 4 parameters (goal < 10 s), and a 200-resample
specimen bootstrap on 2 cores (goal < 60 s; ``--bootstrap``); scipy least_squares with the
analytic Jacobian beside lmfit.  All data SYNTHETIC."""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))

from _common import best_of  # noqa: E402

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


def slack_study(per_rate: int = 6, seed: int = 0) -> ligfit.Study:
    """SYNTHETIC study: 3 rates x ``per_rate`` specimens, 100 Hz, 0.3 N noise, 0.5-1.5 mm slack."""
    from ligfit.io.curve import Curve
    from ligfit.io.specimen import Specimen
    from ligfit.io.study import Study

    true = ligfit.DeVitaSlaughter(alpha=0.2, beta=2.5, K_MPa=300.0, eta_MPa_s=50.0)
    rng = np.random.default_rng(seed)
    specs = []
    for rate in (0.003, 0.03, 0.3):
        for k in range(per_rate):
            A, L, s = rng.uniform(45, 95), rng.uniform(28, 34), rng.uniform(0.5, 1.5)
            v = rate * L
            t = np.arange(0.0, (s + 0.35 * L) / v, 0.01)
            x = v * t
            xs = np.maximum(x - s, 0.0)
            F = A * true.nominal_stress_MPa(np.log1p(xs / L), v / (L + xs))
            F = F + rng.normal(0, 0.3, len(t))
            specs.append(Specimen(id=f"SYNTHETIC-{rate:g}-{k}", curve=Curve(x, F, t),
                                  length_mm=L, area_mm2=A, strain_rate_per_s=rate,
                                  crosshead_mm_per_s=v, group=f"{rate:g}"))
    return Study(specimens=tuple(specs), synthetic=True)


def main() -> None:
    curves = synthetic()
    n = sum(len(c.force_N) for c in curves)
    start = dict(alpha=0.5, beta=2.0, K_MPa=1000.0, eta_MPa_s=70.0)
    fit(curves, initial=start)  # warm-up
    t = time.perf_counter()
    r = fit(curves, initial=start)
    dt = best_of(lambda: fit(curves, initial=start), repeat=3)
    print(f"global fit, {len(curves)} curves, {n} points, origin=recorded: {dt:.2f} s "
          f"(goal < 1 s), {r.nfev} evaluations, alpha={r.values()['alpha']:.4f}")
    st = slack_study()
    ds = best_of(lambda: fit(st, initial=start, origin="fit"), repeat=3)
    rs = fit(st, initial=start, origin="fit")
    print(f"global fit, {len(st)} curves (thinned to 500 samples each), origin=fit "
          f"(+{len(st)} slack parameters): {ds:.2f} s (goal < 3 s), alpha="
          f"{rs.values()['alpha']:.4f}")
    dr = best_of(lambda: fit(st, initial=start), repeat=3)
    print(f"same study, origin=recorded: {dr:.2f} s")
    t = time.perf_counter()
    rp = fit(curves, initial=start, intervals="profile")
    dp = time.perf_counter() - t
    print(f"fit + profile-likelihood intervals of 4 parameters, {len(curves)} curves: {dp:.2f} s "
          f"(goal < 10 s); alpha profile {rp.parameters['alpha'].profile_ci95}")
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
    if "--bootstrap" in sys.argv:
        t = time.perf_counter()
        rb = fit(curves, initial=start, bootstrap=200, workers=2, max_points_per_curve=None)
        db = time.perf_counter() - t
        print(f"200-resample bootstrap on 2 cores: {db:.1f} s (goal < 60 s); alpha 95 % "
              f"{rb.parameters['alpha'].bootstrap_ci95}")


if __name__ == "__main__":
    main()
