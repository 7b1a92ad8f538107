"""When a prediction is an extrapolation: one rule, used by ``predict``, ``validate``,
``analyze`` and ``export opensim``.

* a **rate** is an extrapolation when it lies outside the fitted rates by more than a
  factor of :data:`RATE_FACTOR` (2): below ``min / 2`` or above ``max × 2``;
* a **strain** is an extrapolation when it exceeds the largest engineering strain measured
  at the fitted rate nearest to the predicted one (nearest on a log scale), by more than
  :data:`STRAIN_TOLERANCE` (1 %, the last sample step of a curve cut at the cut-off); a rate
  whose curves reach the fit's cut-off ``max_strain`` (to that tolerance) was cut there, and
  the cut-off is its strain.
  ``FIT.json`` records those strains in ``settings.strain_reached_by_rate`` (pairs
  ``[rate, strain]``); a FIT.json written before it has only ``max_strain``, which then
  stands for every rate's (:func:`strain_limits` says so).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

#: a rate further than this factor outside the fitted rates is an extrapolation
RATE_FACTOR = 2.0
#: a strain more than this fraction beyond the strain measured is an extrapolation
STRAIN_TOLERANCE = 0.01


def fitted_rates(result: Any) -> list[float]:
    """The fitted nominal rates (1/s), sorted and distinct."""
    return result.settings.fitted_rates_per_s  # sorted, distinct (FitConditions)


def strain_limits(result: Any) -> tuple[dict[float, float], str]:
    """The largest engineering strain measured per fitted rate, and a note when FIT.json
    does not record it (then the fit's ``max_strain`` stands for every rate)."""
    pairs = result.settings.strain_reached_by_rate
    ms = result.settings.max_strain
    if pairs:
        # a curve that reached the cut-off (to its last sample step) was cut there, not
        # ended: its data go at least to the cut-off
        cut = float(ms) if ms is not None else math.inf
        return {float(r): (cut if float(s) >= cut * (1 - STRAIN_TOLERANCE) else float(s))
                for r, s in pairs}, ""
    if ms is None:
        return {}, ""
    return ({r: float(ms) for r in fitted_rates(result)} or {float("nan"): float(ms)},
            f"the fit does not record the strain its curves reached per rate (a FIT.json "
            f"from an older ligfit): its cut-off max_strain {float(ms):g} stands for it, "
            "though the curves may have ended earlier; refit to record it")


@dataclass(frozen=True)
class Extrapolation:
    """How far a prediction at one rate stays within the data (:func:`extrapolation`).

    Attributes
    ----------
    rate_outside : bool
        The rate is more than :data:`RATE_FACTOR` outside the fitted rates.
    nearest_rate : float
        The fitted rate nearest (log scale) to the predicted one (NaN: none recorded).
    strain_limit : float
        The largest engineering strain measured at ``nearest_rate`` (inf: not known).
    notes : list of str
        Why the prediction is an extrapolation, each starting with "extrapolation".
    """

    rate_outside: bool
    nearest_rate: float
    strain_limit: float
    notes: list[str] = field(default_factory=list)

    def beyond(self, strain: Any) -> np.ndarray:
        """Per value of engineering strain: beyond the strain measured."""
        return np.asarray(strain, float) > self.strain_limit * (1 + STRAIN_TOLERANCE)

    def rows(self, strain: Any) -> np.ndarray:
        """``extrapolated`` per prediction row: the rate, or the row's strain."""
        return self.rate_outside | self.beyond(strain)


def extrapolation_notes(result: Any, strain_rate_per_s: float | None = None,
                        max_strain: float | None = None) -> list[str]:
    """Why a prediction of ``result`` at this rate (1/s) and strain would be an extrapolation
    (or []): the notes of :func:`extrapolation` (a rate more than a factor 2 outside the fitted
    rates; a strain beyond the largest measured at the nearest fitted rate)."""
    return extrapolation(result, strain_rate_per_s, max_strain).notes


def extrapolation(result: Any, strain_rate_per_s: float | None = None,
                  max_strain: float | None = None) -> Extrapolation:
    """The extrapolation rule of this module's docstring for a prediction of ``result``
    at ``strain_rate_per_s`` (1/s; None: the rate is not judged) up to ``max_strain``
    (engineering; None: the strain is not judged)."""
    rates = fitted_rates(result)
    notes: list[str] = []
    outside = False
    if strain_rate_per_s is not None and rates:
        lo, hi = rates[0], rates[-1]
        f = RATE_FACTOR
        if strain_rate_per_s > hi * f or strain_rate_per_s < lo / f:
            outside = True
            notes.append(f"extrapolation: rate {strain_rate_per_s:g} 1/s is outside the fitted "
                         f"rates {lo:g}–{hi:g} 1/s by more than a factor of {f:g}")
    limits, _ = strain_limits(result)
    nearest, limit = float("nan"), math.inf
    if limits:
        known = [r for r in limits if math.isfinite(r) and r > 0]
        if known and strain_rate_per_s is not None and strain_rate_per_s > 0:
            nearest = min(known, key=lambda r: abs(math.log(r / strain_rate_per_s)))
            limit = limits[nearest]
        else:  # no rate to be near to: the largest strain any fitted curve reached
            limit = max(limits.values())
            nearest = max(limits, key=lambda r: limits[r]) if known else float("nan")
    if max_strain is not None and max_strain > limit * (1 + STRAIN_TOLERANCE):
        at = f" at the nearest fitted rate {nearest:g} 1/s" if math.isfinite(nearest) else ""
        notes.append(f"extrapolation: strain up to {max_strain:.3g} is beyond the largest "
                     f"strain measured{at} ({limit:.3g})")
    return Extrapolation(outside, nearest, limit, notes)
