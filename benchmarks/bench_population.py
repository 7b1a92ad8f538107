"""Population fit of 18 SYNTHETIC specimens at 3 rates (goal < 10 s) and a 90 % band."""

from __future__ import annotations

import sys
import time
from pathlib import Path

from ligfit.predict import population_band

sys.path.insert(0, str(Path(__file__).parent.parent))

from tests.synthetic import population_curves  # noqa: E402

import ligfit  # noqa: E402


def main() -> None:
    curves, _ = population_curves(seed=1, n=500)
    n = sum(len(c.force_N) for c in curves)
    start = dict(alpha=0.1, beta=2.0, K_MPa=100.0, eta_MPa_s=30.0)
    t = time.perf_counter()
    r = ligfit.fit(curves, initial=start, max_strain=0.2, population=True)
    dt = time.perf_counter() - t
    t = time.perf_counter()
    population_band(r, 0.9, 0.1, max_strain=0.2)
    db = time.perf_counter() - t
    print(f"population fit: 18 specimens, {n:,} points, {len(r.parameters)} + 36 parameters: "
          f"{dt:.2f} s (goal < 10 s); 90 % band (1000 draws): {db:.2f} s")


if __name__ == "__main__":
    main()
