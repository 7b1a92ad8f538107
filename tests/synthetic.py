"""SYNTHETIC fitting data: curves generated from a model at three rates, with noise and
per-specimen geometry.  Used only by the tests."""

from __future__ import annotations

import numpy as np

import ligfit
from ligfit.fitting import FitCurve


def _curve(model: ligfit.models.Model, rate: float, k: int, rng: np.random.Generator,
           noise_N: float, n: int, max_strain: float) -> FitCurve:
    """One SYNTHETIC constant-crosshead curve: area and length drawn from ``rng``, then the
    model's force plus Gaussian noise ``noise_N``."""
    A, L = rng.uniform(45, 95), rng.uniform(30, 35)
    sim = ligfit.simulate(model, ligfit.ConstantCrosshead(rate, max_strain=max_strain, n=n),
                          area_mm2=A, length_mm=L)
    F = sim.force_N + rng.normal(0, noise_N, n)
    return FitCurve(f"SYNTHETIC-{rate:g}-{k}", f"{rate:g}", rate, sim.time_s, sim.elongation_mm,
                    F, sim.log_strain_rate_per_s, A, L, "crosshead")


def synthetic_curves(model: ligfit.models.Model, rates=(0.003, 0.03, 0.3), per_rate: int = 6,
                     noise_N: float = 1.0, seed: int = 0, n: int = 300,
                     max_strain: float = 0.3) -> list[FitCurve]:
    rng = np.random.default_rng(seed)
    return [_curve(model, rate, k, rng, noise_N, n, max_strain)
            for rate in rates for k in range(per_rate)]


def synthetic_study(model: ligfit.models.Model, rates=(0.003, 0.03, 0.3), per_rate: int = 3,
                    noise_N: float = 0.3, seed: int = 0, hz: float = 100.0,
                    slack_mm: tuple[float, float] | None = None, end_strain: float = 0.35):
    """A SYNTHETIC study generated exactly from ``model``: constant crosshead, ``hz`` samples
    per second, Gaussian force noise ``noise_N``; optional leading slack drawn uniformly in
    ``slack_mm`` (force = 0 + noise while the slack is taken up), then a failure drop.

    Returns the Study and the true slack per specimen (mm)."""
    from ligfit.io.curve import Curve
    from ligfit.io.specimen import Specimen
    from ligfit.io.study import Study

    rng = np.random.default_rng(seed)
    specs, slacks = [], []
    for rate in rates:
        for k in range(per_rate):
            A, L = rng.uniform(45, 95), rng.uniform(28, 34)
            s = rng.uniform(*slack_mm) if slack_mm else 0.0
            v = rate * L
            t_end = (s + end_strain * L) / v
            t = np.arange(0.0, t_end, 1.0 / hz)
            x = v * t
            xs = np.maximum(x - s, 0.0)
            F = A * model.nominal_stress_MPa(np.log1p(xs / L), v / (L + xs))
            F = F + rng.normal(0, noise_N, len(t))
            # failure: the force drops to noise after the peak
            t = np.concatenate([t, t[-1] + np.arange(1, 6) / hz])
            x = np.concatenate([x, x[-1] + v * np.arange(1, 6) / hz])
            F = np.concatenate([F, rng.normal(0, noise_N, 5)])
            specs.append(Specimen(id=f"SYNTHETIC-{rate:g}-{k}", curve=Curve(x, F, t),
                                  length_mm=L, area_mm2=A, strain_rate_per_s=rate,
                                  crosshead_mm_per_s=v, group=f"{rate:g}"))
            slacks.append(s)
    return Study(specimens=tuple(specs), synthetic=True), np.array(slacks)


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
            out.append(_curve(m, rate, k, rng, noise_N, n, max_strain))
            truth.append(m)
    return out, truth
