"""SYNTHETIC fitting data: curves generated from a model at three rates, with noise and
per-specimen geometry.  Used only by the tests."""

from __future__ import annotations

import numpy as np

import ligfit
from ligfit.fitting import FitCurve


def synthetic_curves(model: ligfit.models.Model, rates=(0.003, 0.03, 0.3), per_rate: int = 6,
                     noise_N: float = 1.0, seed: int = 0, n: int = 300,
                     max_strain: float = 0.3) -> list[FitCurve]:
    rng = np.random.default_rng(seed)
    out = []
    for rate in rates:
        for k in range(per_rate):
            A, L = rng.uniform(45, 95), rng.uniform(30, 35)
            sim = ligfit.simulate(model, ligfit.ConstantCrosshead(rate, max_strain=max_strain,
                                                                  n=n), area_mm2=A, length_mm=L)
            F = sim.force_N + rng.normal(0, noise_N, n)
            out.append(FitCurve(f"SYNTHETIC-{rate:g}-{k}", f"{rate:g}", rate, sim.time_s,
                                sim.elongation_mm, F, sim.log_strain_rate_per_s, A, L,
                                "crosshead"))
    return out
