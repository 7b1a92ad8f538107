"""Prediction band of a population fit (:mod:`ligfit.fitting.population`) and its caveats.

:func:`population_band` is a Monte-Carlo over *new specimens*: each draw takes shape
parameters from their asymptotic normal, a population mean from its sampling distribution
(covariance S/n), a between-specimen covariance scaled by (n − 1)/χ²ₙ₋₁, and then one
specimen's log scale parameters from that normal; the band is the central quantile range of
the simulated forces.  Parameter uncertainty is thus included by propagation (a parametric
predictive distribution), not only the population spread.  :func:`band_caveats` says when
the band should not be read as a spread of specimens.
"""

from __future__ import annotations

import warnings
from typing import TYPE_CHECKING, Any

import numpy as np

from ..core.constants import DEFAULT_MAX_STRAIN
from ..core.errors import BandWarning, ExtrapolationWarning, FitError, LigfitError
from ..models.loading import simulate
from .extrapolation import extrapolation_notes
from .forecast import loading

if TYPE_CHECKING:  # annotations only (issue 38: the import chain)
    from ..fitting.record import FitRecord


def population_band(result: FitRecord, fraction: float = 0.9,
                    strain_rate_per_s: float | None = None,
                    max_strain: float = DEFAULT_MAX_STRAIN, *,
                    area_mm2: float | None = None, length_mm: float | None = None,
                    protocol: Any = None, n: int = 301, draws: int = 1000,
                    seed: int = 0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Force band within which ``fraction`` of new specimens are predicted to lie.

    Returns ``(elongation_mm, force_low_N, force_high_N)`` along the same protocol as
    :meth:`FitResult.predict`.  See the module docstring for how parameter uncertainty is
    propagated.  The band is for one specimen geometry (area, length): scatter of geometry
    between specimens is not in it.
    """
    pop = result.population
    if not pop:
        raise FitError("this fit has no population description; fit with population=True "
                       "(ligfit fit --population) to predict a band")
    if not 0 < fraction < 1:
        raise LigfitError(f"band fraction must be in (0, 1); found {fraction}")
    A, L, protocol = loading(result, strain_rate_per_s, max_strain, area_mm2=area_mm2,
                                    length_mm=length_mm, protocol=protocol, n=n,
                                    what="a band")
    # with a protocol of its own, max_strain is not the strain it reaches: rate only
    if extrapolation_notes(result, strain_rate_per_s, max_strain if protocol is None else None):
        # the median curve already warns; the band's spread is worse off: its log-normal
        # scale parameters multiply rate and strain effects no specimen was tested at
        warnings.warn("extrapolation: a population band outside the fitted rates or strains "
                      "describes no tested condition (its width grows without bound there); "
                      "read it as an order of magnitude at most", ExtrapolationWarning,
                      stacklevel=2)
    rng = np.random.default_rng(seed)
    nsp = int(pop["n_specimens"])
    scale = list(pop["scale_parameters"])
    shared = list(pop["shared_parameters"])
    mu = np.array(pop["log_mean"], float)
    mean_cov = np.array(pop["log_mean_covariance"], float)
    between = np.array(pop["log_covariance"], float)
    sh_cov = np.array(pop.get("shared_covariance", np.zeros((len(shared),) * 2)), float)
    slog = np.array(pop.get("shared_log_scale", [True] * len(shared)), bool)
    base = result.model.values()
    sh0 = np.array([base[s] for s in shared], float)
    th0 = np.where(slog, np.log(np.maximum(sh0, 1e-300)), sh0)
    mus = rng.multivariate_normal(mu, mean_cov, size=draws, method="eigh")
    infl = (nsp - 1) / rng.chisquare(nsp - 1, size=draws)
    z = rng.multivariate_normal(np.zeros(len(mu)), between, size=draws, method="eigh")
    logs = mus + z * np.sqrt(infl)[:, None]
    ths = (rng.multivariate_normal(th0, sh_cov, size=draws, method="eigh") if len(shared)
           else np.zeros((draws, 0)))
    table = {p.name: p for p in type(result.model).parameter_table}
    forces = []
    x = None
    for d in range(draws):
        vals = dict(base)
        for q, s in enumerate(shared):
            v = float(np.exp(ths[d, q]) if slog[q] else ths[d, q])
            vals[s] = float(np.clip(v, table[s].lower, table[s].upper))
        for q, s in enumerate(scale):
            vals[s] = float(np.clip(np.exp(logs[d, q]), table[s].lower, table[s].upper))
        try:
            sim = simulate(result.model.with_values(**vals), protocol, area_mm2=A, length_mm=L)
        except LigfitError:
            continue
        x = sim.elongation_mm
        forces.append(sim.force_N)
    if x is None or len(forces) < draws // 2:
        raise FitError("the population band could not be simulated for most draws")
    arr = np.array(forces)
    lo, hi = np.quantile(arr, [(1 - fraction) / 2, (1 + fraction) / 2], axis=0)
    _holds_its_curve(result, protocol, A, L, x, lo, hi, shared)
    for w in band_caveats(result, x, lo, hi):
        warnings.warn(w, BandWarning, stacklevel=2)
    return x, lo, hi


#: the band must hold the fit's own curve to within this fraction of its force
CENTRE_TOLERANCE = 1e-3


def _holds_its_curve(result: FitRecord, protocol: Any, area_mm2: float, length_mm: float,
                     x: np.ndarray, lo: np.ndarray, hi: np.ndarray, shared: list[str]) -> None:
    """Refuse a band that does not hold the fit's own curve where it carries load (beyond 1 %
    of its peak): its draws are then ruled by parameters the data do not determine, and
    what it shows is no spread of specimens.

    Raises
    ------
    FitError
        Naming where, the forces and the shared parameters at a bound of their domain.
    """
    f = simulate(result.model, protocol, area_mm2=area_mm2, length_mm=length_mm).force_N
    if len(f) != len(lo):
        return
    tol = CENTRE_TOLERANCE * np.abs(f)
    loaded = f > 0.01 * float(np.max(f, initial=0.0))
    out = loaded & ((f < lo - tol) | (f > hi + tol))
    if not out.any():
        return
    k = int(np.flatnonzero(out)[0])
    loose = [s for s in shared if result.parameters[s].at_bound] or shared
    raise FitError(f"the population band does not hold the fit's own curve (at {x[k]:.4g} mm "
                   f"the fit gives {f[k]:.4g} N, the band {lo[k]:.4g}-{hi[k]:.4g} N): its "
                   f"draws are ruled by {', '.join(loose)}, which the data do not determine; "
                   "hold them (ligfit fit --fix NAME=VALUE --population) and refit, or predict "
                   "without --band")


#: A band whose high force is more than this many times its low force (where the curve
#: carries load) describes no spread ligaments have: between-specimen CVs of 15-40 % give
#: 90 % bands within a factor of about 1.5-4.
MAX_BAND_RATIO = 10.0


def band_caveats(result: FitRecord, elongation_mm: np.ndarray, force_low_N: np.ndarray,
                 force_high_N: np.ndarray) -> list[str]:
    """Why a population band should not be read as a spread of specimens: the fit's own
    warnings that a scale parameter's log-SD is not meaningful (or that the population fit
    did not converge), and a band wider than :data:`MAX_BAND_RATIO` where it carries load."""
    out = [f"the band rests on the population fit's warning: {w}" for w in result.warnings
           if "not meaningful" in w or "did not converge" in w]
    # where the band's centre (geometric mean of its ends) carries load: not at the origin
    centre = np.sqrt(np.maximum(force_low_N, 0.0) * np.maximum(force_high_N, 0.0))
    carrying = (force_low_N > 0) & (centre > 0.01 * float(np.max(centre, initial=0.0)))
    ratio = np.where(carrying, force_high_N / np.where(carrying, force_low_N, 1.0), 1.0)
    if ratio.size and float(ratio.max()) > MAX_BAND_RATIO:
        k = int(np.argmax(ratio))
        out.append(f"the band spans a factor of {ratio[k]:.3g} ({force_low_N[k]:.4g}-"
                   f"{force_high_N[k]:.4g} N at {elongation_mm[k]:.4g} mm): no spread of "
                   "specimens is that wide; the fitted specimens do not determine it (fewer "
                   "free scale parameters, or more specimens, in the population fit)")
    return out


__all__ = ["CENTRE_TOLERANCE", "MAX_BAND_RATIO", "band_caveats", "population_band"]
