"""Toe-linear ligament law with damping, as OpenSim's ``Blankevoort1991Ligament``.

References
----------
Blankevoort L., Huiskes R. (1991) Ligament-bone interaction in a three-dimensional
model of the knee. J Biomech Eng 113:263-269.
Smith C.R. et al. (2016) J Knee Surg 29:99-106; OpenSim 4.x Blankevoort1991Ligament.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from .base import Model, Parameter, register


@register
@dataclass(frozen=True)
class Blankevoort(Model):
    """Stress form of OpenSim's Blankevoort1991Ligament (force = A × stress).

    With engineering strain ε = e^(ε_log) − 1 and rate ε̇ = e^(ε_log) ε̇_log::

        σ_spring = 0                      ε < 0
                   E ε² / (2 ε_t)         0 ≤ ε ≤ ε_t
                   E (ε − ε_t/2)          ε > ε_t
        σ_damping = c ε̇  if ε > 0 and ε̇ > 0, else 0

    OpenSim's properties follow as linear_stiffness = E·A (N per unit strain),
    damping_coefficient = c·A (N·s per unit strain); the total is never negative.

    Parameters
    ----------
    E_MPa : float
        Linear-region modulus (MPa).
    transition_strain : float
        Strain at the end of the quadratic toe (dimensionless).
    damping_MPa_s : float
        Damping coefficient per unit area (MPa·s).
    """

    E_MPa: float = 100.0
    transition_strain: float = 0.06
    damping_MPa_s: float = 0.0

    name = "blankevoort"
    rate_parameters = ("damping_MPa_s",)
    reference = "Blankevoort & Huiskes (1991) J Biomech Eng 113:263; OpenSim 4.6"
    parameter_table = (
        Parameter("E_MPa", "MPa", 100.0, 1e-6, 1e6, "linear-region modulus"),
        Parameter("transition_strain", "", 0.06, 1e-4, 2.0, "toe-to-linear transition strain"),
        Parameter("damping_MPa_s", "MPa s", 0.0, 0.0, 1e6, "damping coefficient per area"),
    )

    def spring_stress_MPa(self, engineering_strain: Any) -> np.ndarray:
        e = np.asarray(engineering_strain, float)
        et = self.transition_strain
        toe = 0.5 * self.E_MPa * e * e / et
        lin = self.E_MPa * (e - 0.5 * et)
        return np.where(e <= 0, 0.0, np.where(e <= et, toe, lin))

    def nominal_stress_MPa(self, log_strain: Any, log_strain_rate_per_s: Any) -> np.ndarray:
        el, rl = np.broadcast_arrays(np.asarray(log_strain, float),
                                     np.asarray(log_strain_rate_per_s, float))
        e = np.expm1(el)
        rate = np.exp(el) * rl
        damp = np.where((e > 0) & (rate > 0), self.damping_MPa_s * rate, 0.0)
        return self.spring_stress_MPa(e) + damp
