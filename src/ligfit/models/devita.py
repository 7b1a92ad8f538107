"""De Vita & Slaughter structural model: Weibull fibre recruitment, Kelvin-Voigt fibres.

References
----------
De Vita R., Slaughter W.S. (2006) A structural constitutive model for the strain
rate-dependent behavior of anterior cruciate ligaments. Int J Solids Struct 43:1561-1570.
Marieswaran M. et al. (2021) Acta Bioeng Biomech 23(1), eq. S1 (the form used here).
"""

from __future__ import annotations

from collections.abc import Collection
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.special import gamma as gamma_fn
from scipy.special import gammainc

from .base import Model, Parameter, register


@register
@dataclass(frozen=True)
class DeVitaSlaughter(Model):
    """Nominal stress P(ε, ε̇) = ∫₀^ε [K(ε − x) + η ε̇] f(x) dx, f the Weibull(α, β) density.

    Closed form (ligfit/docs/model.md), z = (ε/α)^β, F = 1 − e^(−z), P_reg = ``gammainc``::

        G(ε) = ε F(ε) − α Γ(1 + 1/β) P_reg(1 + 1/β, z)
        P    = K G(ε) + η ε̇ F(ε)                  (ε > 0; P = 0 for ε ≤ 0)

    Unloading (ε̇ < 0) is clipped per fibre: a taut fibre carries no compression,
    so only fibres with K(ε − x) + η ε̇ > 0, i.e. x < c = ε + η ε̇ / K, contribute.
    The same closed form then holds with the upper limit c in F, P_reg and
    ε F(c); the stress is never negative.

    Parameters
    ----------
    alpha : float
        Weibull scale of the fibre straightening strain (dimensionless).
    beta : float
        Weibull shape (dimensionless).
    K_MPa : float
        Fibre elastic modulus (MPa).
    eta_MPa_s : float
        Fibre viscosity (MPa·s).
    """

    alpha: float = 1.14
    beta: float = 2.0
    K_MPa: float = 1000.0
    eta_MPa_s: float = 70.0

    name = "devita-slaughter"
    rate_parameters = ("eta_MPa_s",)
    scale_parameters = ("K_MPa", "eta_MPa_s")
    linear_parameters = ("K_MPa", "eta_MPa_s")  # P = K G(ε) + η ε̇ F(ε) on loading
    reference = ("De Vita & Slaughter (2006) Int J Solids Struct 43:1561; "
                 "Marieswaran et al. (2021) Acta Bioeng Biomech 23(1) eq. S1")
    parameter_table = (
        Parameter("alpha", "", 1.14, 1e-3, 50.0, "Weibull scale of fibre straightening strain"),
        Parameter("beta", "", 2.0, 0.2, 20.0, "Weibull shape of fibre straightening strain"),
        Parameter("K_MPa", "MPa", 1000.0, 1e-3, 1e7, "fibre elastic modulus"),
        Parameter("eta_MPa_s", "MPa s", 70.0, 0.0, 1e7, "fibre viscosity"),
    )

    # pieces ---------------------------------------------------------------------------
    def _z(self, e: np.ndarray) -> np.ndarray:
        z = np.maximum(e, 0.0)  # in place below: fewer n-sized temporaries (speed)
        z /= self.alpha
        z **= self.beta
        return z

    def recruited_fraction(self, log_strain: Any) -> np.ndarray:
        """Fraction of fibres taut at strain ε: Weibull CDF F(ε) = 1 − exp(−(ε/α)^β)."""
        e = np.asarray(log_strain, float)
        return -np.expm1(-self._z(e))

    def fibre_density(self, log_strain: Any) -> np.ndarray:
        """Weibull density f(ε) of straightening strains (1/strain)."""
        e = np.maximum(np.asarray(log_strain, float), 0.0)
        z = self._z(e)
        with np.errstate(divide="ignore", invalid="ignore"):
            f = np.where(e > 0, self.beta / e * z * np.exp(-z), 0.0)
        return f

    def _G(self, e: np.ndarray, c: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(e F(c) − ∫₀^c x f dx, F(c)) for upper limit c ≤ e.

        At small z the two terms agree to a factor β/(β+1), so at most one digit is lost;
        ``gammainc`` itself is accurate to ~1e-15 down to z ~ 1e-40.
        """
        s = 1.0 + 1.0 / self.beta
        zc = self._z(c)
        Fc = -np.expm1(-zc)
        first_moment = gammainc(s, zc)
        first_moment *= self.alpha * gamma_fn(s)
        G = e * Fc
        G -= first_moment
        return G, Fc

    def nominal_stress_MPa(self, log_strain: Any, log_strain_rate_per_s: Any) -> np.ndarray:
        e, r = np.broadcast_arrays(np.asarray(log_strain, float),
                                   np.asarray(log_strain_rate_per_s, float))
        if not np.any(r < 0):  # loading: no fibre is clipped; e <= 0 gives z = 0 and P = 0
            ep = np.maximum(e, 0.0)
            G, F = self._G(ep, ep)
            G *= self.K_MPa  # K G + (eta r) F, in place: same arithmetic, fewer temporaries
            viscous = self.eta_MPa_s * r
            viscous *= F
            G += viscous
            return G
        c = np.minimum(e, e + self.eta_MPa_s * np.minimum(r, 0.0) / self.K_MPa)
        c = np.maximum(c, 0.0)
        G, Fc = self._G(e, c)
        P = self.K_MPa * G + self.eta_MPa_s * r * Fc
        return np.where(e > 0, np.maximum(P, 0.0), 0.0)

    def tangent_stiffness_MPa(self, log_strain: Any, log_strain_rate_per_s: Any) -> np.ndarray:
        """∂P/∂ε at fixed rate, loading branch: K F(ε) + η ε̇ f(ε) (MPa per unit log strain)."""
        e, r = np.broadcast_arrays(np.asarray(log_strain, float),
                                   np.asarray(log_strain_rate_per_s, float))
        return np.where(e > 0, self.K_MPa * self.recruited_fraction(e)
                        + self.eta_MPa_s * r * self.fibre_density(e), 0.0)

    def strain_derivatives(self, log_strain: Any, log_strain_rate_per_s: Any
                           ) -> tuple[np.ndarray, np.ndarray]:
        """Analytic (∂P/∂ε, ∂P/∂ε̇) on the loading branch: (K F + η ε̇ f, η F)."""
        e = np.asarray(log_strain, float)
        return (self.tangent_stiffness_MPa(log_strain, log_strain_rate_per_s),
                np.where(e > 0, self.eta_MPa_s * self.recruited_fraction(e), 0.0))

    def determined_combinations(self, max_strain: float) -> list[tuple[str, dict[str, Any]]]:
        """K/α^β and η/α^β: while few fibres are recruited (z ≪ 1), P ≈ ε^(β+1) K/α^β …

        so the data fix these scales long before they fix α and K separately (ligfit/docs/model.md,
        "The De Vita–Slaughter model").
        """
        b = self.beta
        return [(f"K_MPa/alpha^beta (beta = {b:.3g})", {"K_MPa": 1.0, "alpha": (-1.0, "beta")}),
                (f"eta_MPa_s/alpha^beta (beta = {b:.3g})",
                 {"eta_MPa_s": 1.0, "alpha": (-1.0, "beta")})]

    def stress_gradient(self, log_strain: Any, log_strain_rate_per_s: Any,
                        time_s: Any = None, *, wrt: Collection[str] | None = None,
                        search: bool = False) -> dict[str, np.ndarray]:
        """Analytic ∂P/∂(alpha, K, eta); ∂/∂beta via the order derivative of γ(s, z).

        With γ the lower incomplete gamma and s = 1 + 1/β:
        ∂G/∂α = −γ(s, z);  ∂F/∂α = −(β z/α) e^(−z);
        ∂G/∂β = (α/β²) ∂γ(s, z)/∂s (at fixed z);  ∂F/∂β = z ln(ε/α) e^(−z).
        ∂γ/∂s is a central difference in s (relative error ~1e-9); with ``search`` a
        forward difference from the γ(s, z) already at hand (~1e-6, one ``gammainc`` call
        instead of two: a third less time), enough to steer an optimiser's steps.  Without
        "beta" in ``wrt`` it is not computed at all.  Valid for ε̇ ≥ 0; unloading points
        (clipped fibres) fall back to central differences.
        """
        e, r = np.broadcast_arrays(np.asarray(log_strain, float),
                                   np.asarray(log_strain_rate_per_s, float))
        a, b, K, eta = self.alpha, self.beta, self.K_MPa, self.eta_MPa_s
        want = set(wrt) if wrt is not None else {p.name for p in self.parameter_table}
        pos = e > 0
        ep = np.where(pos, e, 1.0)
        z = (ep / a) ** b
        ez = np.exp(-z)
        F = -np.expm1(-z)
        s = 1.0 + 1.0 / b
        lower_gamma = gamma_fn(s) * gammainc(s, z)
        out: dict[str, np.ndarray] = {}
        if "alpha" in want:
            out["alpha"] = K * -lower_gamma + eta * r * (-(b * z / a) * ez)
        if "beta" in want:
            if search:
                h = 1e-7 * s
                dgamma_ds = (gamma_fn(s + h) * gammainc(s + h, z) - lower_gamma) / h
            else:
                h = 1e-5 * s
                dgamma_ds = (gamma_fn(s + h) * gammainc(s + h, z)
                             - gamma_fn(s - h) * gammainc(s - h, z)) / (2 * h)
            out["beta"] = K * ((a / b**2) * dgamma_ds) + eta * r * (z * np.log(ep / a) * ez)
        if "K_MPa" in want:
            out["K_MPa"] = ep * F - a * lower_gamma
        if "eta_MPa_s" in want:
            out["eta_MPa_s"] = r * F
        for k in out:
            out[k] = np.where(pos, out[k], 0.0)
        if np.any(r < 0):
            num = Model.stress_gradient(self, e, r, wrt=want)
            for k in out:
                out[k] = np.where(r < 0, num[k], out[k])
        return out
