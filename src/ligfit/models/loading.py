"""Loading protocols and the simulation of a model along them.

A protocol says how the elongation evolves in time; :func:`simulate` turns it
into log strain and log-strain rate for a given resting length and evaluates a
model.  Rates are always the logarithmic strain rate dε/dt = (dΔL/dt)/(L0 + ΔL).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any
from typing import Protocol as TypingProtocol

import numpy as np
import pandas as pd

from ..core.constants import DEFAULT_MAX_STRAIN
from ..core.derivative import savgol_derivative
from ..core.errors import LigfitError

if TYPE_CHECKING:  # annotations only (issue 38: the import chain)
    from .base import Model


class LoadingProtocol(TypingProtocol):
    name: str

    def history(self, length_mm: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """time_s, elongation_mm, log_strain_rate_per_s."""


def _check_ramp(max_strain: float, n: int) -> None:
    if not max_strain > 0 or n < 2:
        raise LigfitError(f"a ramp needs max_strain > 0 and at least 2 samples; found "
                          f"max_strain={max_strain}, n={n}; give a positive max_strain")


@dataclass(frozen=True)
class ConstantCrosshead:
    """Constant crosshead speed v = nominal rate × L0 (the protocol the machine runs).

    ε = ln(1 + v t / L0), ε̇ = v / (L0 + v t): at 30 % strain the log rate is 23 % below
    the nominal v/L0.

    Parameters
    ----------
    strain_rate_per_s : float
        Nominal rate v/L0 (1/s); or give ``crosshead_mm_per_s``.
    max_strain : float
        Final engineering strain ΔL/L0.
    n : int
        Samples.
    """

    strain_rate_per_s: float | None = None
    max_strain: float = DEFAULT_MAX_STRAIN
    n: int = 301
    crosshead_mm_per_s: float | None = None
    name: str = "constant crosshead speed"

    def speed_mm_per_s(self, length_mm: float) -> float:
        if self.crosshead_mm_per_s is not None:
            return float(self.crosshead_mm_per_s)
        if self.strain_rate_per_s is None or self.strain_rate_per_s <= 0:
            raise LigfitError("a constant-crosshead protocol needs a positive strain_rate_per_s "
                              "or crosshead_mm_per_s")
        return float(self.strain_rate_per_s) * length_mm

    def history(self, length_mm: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        v = self.speed_mm_per_s(length_mm)
        _check_ramp(self.max_strain, self.n)
        dL = np.linspace(0.0, self.max_strain * length_mm, self.n)
        t = dL / v
        return t, dL, v / (length_mm + dL)


@dataclass(frozen=True)
class ConstantLogRate:
    """Constant true (logarithmic) strain rate: ε = r t, ΔL = L0 (e^(r t) − 1)."""

    log_strain_rate_per_s: float
    max_strain: float = DEFAULT_MAX_STRAIN
    n: int = 301
    name: str = "constant log-strain rate"

    def history(self, length_mm: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        r = self.log_strain_rate_per_s
        if r <= 0:
            raise LigfitError("log_strain_rate_per_s must be positive")
        _check_ramp(self.max_strain, self.n)
        e = np.linspace(0.0, np.log1p(self.max_strain), self.n)
        return e / r, length_mm * np.expm1(e), np.full(self.n, float(r))


def smooth_derivative(time_s: np.ndarray, y: np.ndarray, window_s: float | None = None,
                      at: np.ndarray | None = None) -> np.ndarray:
    """dy/dt by a Savitzky-Golay local quadratic fit (does not amplify sample noise).

    Non-uniform samples are interpolated to a uniform grid, differentiated and
    interpolated back.  The default window spans 5 % of the record (≥ 7 samples).
    Equal to ``scipy.signal.savgol_filter(deriv=1, mode="interp")`` (edges: one
    quadratic through the first/last window), computed in O(n) by
    :func:`ligfit.core.derivative.savgol_derivative`.  ``at``: only these samples'
    derivatives (indices, in this order), the same numbers to round-off.
    """
    t = np.asarray(time_s, float)
    y = np.asarray(y, float)
    n = len(t)
    if n < 3:
        return np.zeros(n)
    if np.any(np.diff(t) <= 0):
        raise LigfitError("time must increase strictly for a measured history; found repeated "
                          "or decreasing time samples")
    dt = np.diff(t)
    uniform = np.allclose(dt, dt.mean(), rtol=1e-3, atol=0)
    tu = t if uniform else np.linspace(t[0], t[-1], n)
    yu = y if uniform else np.interp(tu, t, y)
    h = tu[1] - tu[0]
    span = window_s if window_s is not None else 0.05 * (tu[-1] - tu[0])
    w = int(round(span / h)) | 1
    w = max(7, min(w, (n - 1) | 1 if n % 2 == 0 else n))
    if w > n:
        w = n if n % 2 else n - 1
    if w < 3:
        g = np.gradient(y, t)
        return g if at is None else g[np.asarray(at, dtype=np.intp)]
    p = min(2, w - 1)
    if at is None:
        d = savgol_derivative(yu, w, polyorder=p, delta=h)
        return d if uniform else np.interp(t, tu, d)
    idx = np.asarray(at, dtype=np.intp)
    if uniform:
        return savgol_derivative(yu, w, polyorder=p, delta=h, at=idx)
    # the grid samples either side of each point: interpolating between them alone is
    # interpolating the whole grid's derivative
    tq = t[idx]
    j = np.clip(np.searchsorted(tu, tq), 1, n - 1)
    need = np.unique(np.concatenate([j - 1, j]))
    return np.interp(tq, tu[need], savgol_derivative(yu, w, polyorder=p, delta=h, at=need))


@dataclass(frozen=True)
class Measured:
    """A measured history: time and elongation arrays (e.g. a test record or gait data)."""

    time_s: np.ndarray
    elongation_mm: np.ndarray
    window_s: float | None = None
    name: str = "measured history"

    def history(self, length_mm: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        t = np.asarray(self.time_s, float)
        dL = np.asarray(self.elongation_mm, float)
        v = smooth_derivative(t, dL, self.window_s)
        return t, dL, v / (length_mm + dL)


@dataclass(frozen=True)
class LandingPulse:
    """Illustrative ACL strain pulse of a jump landing: half-sine rise and fall.

    Peak engineering strain and time to peak default to values of the order reported
    for in-vivo ACL strain during landing/deceleration (Cerulli et al. 2003, Knee
    Surg Sports Traumatol Arthrosc 11:307-311, peak ≈ 5.5 % strain shortly after
    foot contact).  The pulse shape is a modelling choice of ligfit, not data:
    check the source before quantitative use.
    """

    peak_strain: float = 0.055
    time_to_peak_s: float = 0.06
    duration_s: float = 0.2
    n: int = 401
    name: str = "landing pulse (illustrative)"

    def history(self, length_mm: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        t = np.linspace(0.0, self.duration_s, self.n)
        tp, T = self.time_to_peak_s, self.duration_s
        phase = np.where(t <= tp, 0.5 * np.pi * t / tp, 0.5 * np.pi * (1 + (t - tp) / (T - tp)))
        e = self.peak_strain * np.sin(phase)
        de = np.where(t <= tp, 0.5 * np.pi / tp, 0.5 * np.pi / (T - tp)) * \
            self.peak_strain * np.cos(phase)
        dL = length_mm * e
        return t, dL, length_mm * de / (length_mm + dL)


@dataclass(frozen=True)
class Simulation:
    """A simulated curve (arrays in ligfit units)."""

    time_s: np.ndarray
    elongation_mm: np.ndarray
    log_strain: np.ndarray
    log_strain_rate_per_s: np.ndarray
    stress_MPa: np.ndarray
    force_N: np.ndarray
    protocol: str = ""
    meta: dict[str, Any] = field(default_factory=dict)

    def to_frame(self) -> pd.DataFrame:
        return pd.DataFrame({"time_s": self.time_s, "elongation_mm": self.elongation_mm,
                             "log_strain": self.log_strain,
                             "log_strain_rate_per_s": self.log_strain_rate_per_s,
                             "stress_MPa": self.stress_MPa, "force_N": self.force_N})


def simulate(model: Model, protocol: Any, *, area_mm2: float, length_mm: float) -> Simulation:
    """Evaluate ``model`` along ``protocol`` for a specimen of area A (mm²) and length L0 (mm)."""
    if area_mm2 <= 0 or length_mm <= 0:
        raise LigfitError(f"area_mm2 and length_mm must be positive; found {area_mm2}, "
                          f"{length_mm}; give positive values (mm², mm)")
    t, dL, rate = protocol.history(length_mm)
    e = np.log1p(dL / length_mm)
    s = model.stress_along_MPa(t, e, rate)
    return Simulation(time_s=t, elongation_mm=dL, log_strain=e, log_strain_rate_per_s=rate,
                      stress_MPa=s, force_N=area_mm2 * s, protocol=protocol.name,
                      meta={"model": model.name, "parameters": model.values(),
                            "area_mm2": area_mm2, "length_mm": length_mm})
