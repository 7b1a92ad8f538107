"""Property extraction throughput: 1,000 curves × 20,000 samples (goal ≥ 5 M samples/s, 1 core).

Baseline run beside it: one numpy pass that touches every sample a comparable number of times
(cumulative max + a comparison + a sum), to show the overhead above bare array arithmetic.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
from _common import best_of  # noqa: E402

from ligfit.core.settings import AnalysisSettings
from ligfit.properties import analyze_curve


def curves(n_curves: int, n: int, seed: int = 0) -> list[tuple[np.ndarray, np.ndarray]]:
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n_curves):
        xp = rng.uniform(10, 16)
        x = np.linspace(-0.5, xp + 1.0, n)
        toe = rng.uniform(1.5, 4)
        k = rng.uniform(40, 90)
        F = np.where(x < 0, 0, np.where(x < toe, k * x**2 / (2 * toe), k * (x - toe / 2)))
        F = np.where(x > 0.8 * xp, F - k * (x - 0.8 * xp) ** 2 / (0.4 * xp), F)
        F = np.where(x > xp, 0.05 * F.max(), F) + rng.normal(0, 0.3, n)
        out.append((x, F))
    return out


def main() -> None:
    n_curves, n = 1000, 20000
    data = curves(n_curves, n)
    s = AnalysisSettings()
    for method in ("force-band", "max-slope"):
        st = AnalysisSettings(linear_method=method)
        t = time.perf_counter()
        for x, F in data:
            analyze_curve(x, F, 30.0, 60.0, st)
        dt = time.perf_counter() - t
        rate = n_curves * n / dt
        print(f"{method:>10}: {n_curves} curves x {n} samples in {dt:.2f} s = "
              f"{rate / 1e6:.1f} M samples/s (goal >= 5)")
    base = best_of(lambda: [float((np.maximum.accumulate(F) > x).sum()) for x, F in data[:100]],
                   3) * 10
    t = best_of(lambda: [analyze_curve(x, F, 30.0, 60.0, s) for x, F in data[:100]], 3) * 10
    print(f"baseline numpy pass over the same data: {base:.2f} s; ligfit / baseline = "
          f"{t / base:.1f}x")


if __name__ == "__main__":
    main()
