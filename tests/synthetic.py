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


POP_SHAPE = {"alpha": 0.06, "beta": 2.5}
POP_MEDIAN = {"K_MPa": 150.0, "eta_MPa_s": 50.0}
POP_LOG_SD = {"K_MPa": 0.25, "eta_MPa_s": 0.3}


def population_draw(rng: np.random.Generator) -> ligfit.models.Model:
    """One SYNTHETIC specimen: De Vita-Slaughter with log-normal K and eta (independent)."""
    vals = {k: v * float(np.exp(rng.normal(0.0, POP_LOG_SD[k]))) for k, v in POP_MEDIAN.items()}
    return ligfit.DeVitaSlaughter(**POP_SHAPE, **vals)


def population_curves(rates=(0.003, 0.03, 0.3), per_rate: int = 6, noise_N: float = 1.0,
                      seed: int = 0, n: int = 300, max_strain: float = 0.2
                      ) -> tuple[list[FitCurve], list[ligfit.models.Model]]:
    """SYNTHETIC population: each specimen its own K, eta (log-normal), area and length."""
    rng = np.random.default_rng(seed)
    out, truth = [], []
    for rate in rates:
        for k in range(per_rate):
            m = population_draw(rng)
            A, L = rng.uniform(45, 95), rng.uniform(30, 35)
            sim = ligfit.simulate(m, ligfit.ConstantCrosshead(rate, max_strain=max_strain, n=n),
                                  area_mm2=A, length_mm=L)
            F = sim.force_N + rng.normal(0, noise_N, n)
            out.append(FitCurve(f"SYNTHETIC-{rate:g}-{k}", f"{rate:g}", rate, sim.time_s,
                                sim.elongation_mm, F, sim.log_strain_rate_per_s, A, L,
                                "crosshead"))
            truth.append(m)
    return out, truth
