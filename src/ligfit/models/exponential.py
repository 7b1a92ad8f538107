"""Exponential stress-strain law fitted per strain rate (Danto & Woo 1993).

References
----------
Danto M.I., Woo S.L-Y. (1993) The mechanical properties of skeletally mature rabbit
anterior cruciate ligament and patellar tendon over a range of strain rates.
J Orthop Res 11:58-67.
"""

from __future__ import annotations

from collections.abc import Collection
from dataclasses import dataclass
from typing import Any

import numpy as np

from .base import Model, Parameter, register


@register
@dataclass(frozen=True)
class Exponential(Model):
    """σ = A (e^(B ε) − 1), engineering strain ε = e^(ε_log) − 1; rate-independent.

    Danto & Woo fitted it separately at each strain rate; ``ligfit.fit`` with
    ``per_group=True`` does the same.  A single global fit is a rate-free baseline.

    Parameters
    ----------
    A_MPa : float
        Stress scale (MPa).
    B : float
        Exponent (dimensionless).
    """

    A_MPa: float = 2.0
    B: float = 10.0

    name = "exponential"
    reference = "Danto & Woo (1993) J Orthop Res 11:58"
    parameter_table = (
        Parameter("A_MPa", "MPa", 2.0, 1e-6, 1e5, "stress scale"),
        Parameter("B", "", 10.0, 1e-3, 200.0, "exponent"),
    )

    def nominal_stress_MPa(self, log_strain: Any, log_strain_rate_per_s: Any) -> np.ndarray:
        el, _ = np.broadcast_arrays(np.asarray(log_strain, float),
                                    np.asarray(log_strain_rate_per_s, float))
        e = np.expm1(np.maximum(el, 0.0))
        return self.A_MPa * np.expm1(self.B * e)

    def stress_gradient(self, log_strain: Any, log_strain_rate_per_s: Any,
                        time_s: Any = None, *, wrt: Collection[str] | None = None,
                        search: bool = False) -> dict[str, np.ndarray]:
        el, _ = np.broadcast_arrays(np.asarray(log_strain, float),
                                    np.asarray(log_strain_rate_per_s, float))
        e = np.expm1(np.maximum(el, 0.0))
        return {"A_MPa": np.expm1(self.B * e), "B": self.A_MPa * e * np.exp(self.B * e)}
