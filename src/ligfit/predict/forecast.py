"""Predictions of a fitted model: the loading of a prediction and the force along it.

:meth:`ligfit.fitting.FitResult.predict` and ``loading`` call these; they take any
:class:`~.record.FitRecord`, so the record imports them and they import nothing of it.
"""

from __future__ import annotations

import warnings as _warnings
from typing import TYPE_CHECKING, Any

import numpy as np

from ..core.constants import DEFAULT_MAX_STRAIN
from ..core.errors import ExtrapolationWarning, LigfitError
from ..core.noise import significant_drop
from ..models.loading import ConstantCrosshead, simulate
from .extrapolation import extrapolation

if TYPE_CHECKING:  # annotations only (issue 38: the import chain)
    from ..fitting.record import FitRecord
    from ..models.loading import Simulation


def loading(result: FitRecord, strain_rate_per_s: float | None, max_strain: float, *,
            area_mm2: float | None = None, length_mm: float | None = None,
            protocol: Any = None, n: int = 301, what: str = "predict"
            ) -> tuple[float, float, Any]:
    """Area (mm²), length (mm) and loading protocol of a prediction.

    Area and length default to the fit's reference geometry; without a protocol, a
    constant crosshead ramp at the nominal ``strain_rate_per_s`` to ``max_strain``.
    ``what`` names the caller in the error for a missing or non-positive rate.
    """
    A = area_mm2 if area_mm2 is not None else result.settings.reference_area_mm2
    L = length_mm if length_mm is not None else result.settings.reference_length_mm
    if protocol is None:
        if strain_rate_per_s is None or not strain_rate_per_s > 0:
            raise LigfitError(f"{what} needs a positive strain_rate_per_s or a protocol")
        protocol = ConstantCrosshead(strain_rate_per_s, max_strain=max_strain, n=n)
    return A, L, protocol

def predict(result: FitRecord, strain_rate_per_s: float | None = None,
            max_strain: float = DEFAULT_MAX_STRAIN, *,
            area_mm2: float | None = None, length_mm: float | None = None,
            protocol: Any = None, n: int = 301) -> Simulation:
    """Force-elongation at a nominal rate (constant crosshead speed) or any protocol.

    Area and length default to the fit's reference geometry.  A prediction outside the
    fitted rates (factor > 2) or strains issues an :class:`ExtrapolationWarning` and
    sets ``meta["extrapolated"] = True``; ``meta["warnings"]`` lists every note
    (also a positive force that decreases with elongation along a ramp).
    """
    A, L, protocol = loading(result, strain_rate_per_s, max_strain, area_mm2=area_mm2,
                                  length_mm=length_mm, protocol=protocol, n=n)
    sim = simulate(result.model, protocol, area_mm2=A, length_mm=L)
    eng = sim.elongation_mm / L
    if strain_rate_per_s is None:
        pos = sim.log_strain_rate_per_s[sim.log_strain_rate_per_s > 0]
        rate = float(pos.max()) if len(pos) else None
    else:
        rate = float(strain_rate_per_s)
    notes = extrapolation(result, rate, float(eng.max()) if len(eng) else None).notes
    extrapolated = bool(notes)
    F = sim.force_N
    # once per curve, and only a fall larger than the noise the history puts into it
    drop = significant_drop(sim.elongation_mm, F)
    if drop is not None:
        j, i, noise = drop
        # along a measured history that slows down, the rate-dependent part of the force
        # falls with the rate: that is the history, not a softening material
        r = np.asarray(sim.log_strain_rate_per_s, float)
        slowing = r.size > i and r[i] < 0.8 * float(np.max(r[: i + 1]))
        why = ("the history's strain rate falls there (to "
               f"{r[i] / max(float(np.max(r[: i + 1])), 1e-300):.0%} of its peak), and the "
               "rate-dependent part of the force with it" if slowing else
               "the fitted parameters give a softening curve there")
        notes.append(f"the predicted force decreases with elongation along the loading "
                     f"ramp from {sim.elongation_mm[j]:.3g} mm to "
                     f"{sim.elongation_mm[i]:.3g} mm ({F[j]:.4g} N to {F[i]:.4g} N, "
                     f"a fall of {F[j] - F[i]:.3g} N against a noise of {noise:.2g} N): "
                     f"{why}")
    for msg in notes:
        _warnings.warn(msg, ExtrapolationWarning if msg.startswith("extrapolation")
                       else UserWarning, stacklevel=3)  # the caller of FitResult.predict
    sim.meta["extrapolated"] = extrapolated
    sim.meta["warnings"] = notes
    return sim


__all__ = ["loading", "predict"]
