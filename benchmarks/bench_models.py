"""DeVitaSlaughter on 1e6 points vs scipy quad per point (goal >= 400x faster) and vs a bare
numpy.exp over the same array (goal <= 20x)."""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np
from scipy.integrate import quad

sys.path.insert(0, str(Path(__file__).parent))
from _common import best_of  # noqa: E402

import ligfit  # noqa: E402


def main() -> None:
    m = ligfit.DeVitaSlaughter()
    rng = np.random.default_rng(0)
    n = 1_000_000
    e = rng.uniform(1e-4, 0.5, n)
    r = rng.uniform(0, 1, n)
    t_model = best_of(lambda: m.nominal_stress_MPa(e, r), 5)
    t_exp = best_of(lambda: np.exp(e), 5)
    a, b, K, eta = m.alpha, m.beta, m.K_MPa, m.eta_MPa_s

    def per_point(ei: float, ri: float) -> float:
        def f(x: float) -> float:
            z = (x / a) ** b
            return (K * (ei - x) + eta * ri) * b / x * z * np.exp(-z)
        return quad(f, 0, ei, epsabs=0, epsrel=1e-10)[0]

    k = 2000
    t = time.perf_counter()
    for i in range(k):
        per_point(e[i], r[i])
    t_quad = (time.perf_counter() - t) / k * n
    print(f"DeVitaSlaughter closed form, 1e6 points: {t_model * 1e3:.1f} ms")
    print(f"numpy.exp over the same array:          {t_exp * 1e3:.1f} ms  -> ratio "
          f"{t_model / t_exp:.1f}x (goal <= 20x)")
    print(f"scipy quad per point (extrapolated from {k}): {t_quad:.1f} s -> closed form is "
          f"{t_quad / t_model:.0f}x faster (goal >= 400x)")


if __name__ == "__main__":
    main()
