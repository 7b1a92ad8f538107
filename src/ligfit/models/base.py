"""The model contract shared by every constitutive model, and the registry."""

from __future__ import annotations

import difflib
from collections.abc import Collection
from dataclasses import asdict, dataclass, fields, replace
from typing import Any, ClassVar

import numpy as np

from ..core.errors import LigfitError, UnknownNameError


@dataclass(frozen=True)
class Parameter:
    """One row of a model's parameter table."""

    name: str
    unit: str
    default: float
    lower: float
    upper: float
    meaning: str


class Model:
    """Mixin for frozen dataclass models whose fields are the unit-named parameters.

    Inputs are always the logarithmic (true) axial strain and its rate, as in
    ligfit/docs/model.md; models defined on engineering strain convert internally.
    Memoryless models implement :meth:`nominal_stress_MPa`; models with memory
    (``has_memory = True``) implement :meth:`stress_history_MPa`.
    """

    name: ClassVar[str]
    parameter_table: ClassVar[tuple[Parameter, ...]]
    has_memory: ClassVar[bool] = False
    #: A model with memory whose :meth:`stress_history_MPa` (and ``history_gradient``)
    #: also take several histories of one length as the rows of 2-D arrays.
    batched_history: ClassVar[bool] = False
    reference: ClassVar[str] = ""
    #: parameters that only a spread of strain rates can determine (viscosity, damping)
    rate_parameters: ClassVar[tuple[str, ...]] = ()
    #: parameters the stress is a sum of, each times its own term: P = Σ p_j ∂P/∂p_j,
    #: the terms free of every p_j (on loading, ε̇ ≥ 0).  Refits with the other parameters
    #: held solve for them by linear least squares (profile likelihood).
    linear_parameters: ClassVar[tuple[str, ...]] = ()

    # --- parameters ---------------------------------------------------------------
    def values(self) -> dict[str, float]:
        """Parameter values by name."""
        return {k: float(v) for k, v in asdict(self).items()}  # type: ignore[call-overload]

    def with_values(self, **values: float) -> Model:
        """A copy with some parameters replaced."""
        return replace(self, **values)  # type: ignore[type-var]

    @classmethod
    def default(cls) -> Model:
        """The model at the defaults of its parameter table."""
        return cls(**{p.name: p.default for p in cls.parameter_table})

    @classmethod
    def parameter_names(cls) -> tuple[str, ...]:
        return tuple(p.name for p in cls.parameter_table)

    def _check(self) -> None:
        for p in self.parameter_table:
            v = getattr(self, p.name)
            if not np.isfinite(v) or v < p.lower or v > p.upper:
                raise LigfitError(f"{self.name}: {p.name} must be in [{p.lower:g}, {p.upper:g}] "
                                  f"{p.unit}; found {v!r}; give a value in range")

    def __post_init__(self) -> None:
        self._check()

    # --- responses ----------------------------------------------------------------
    def nominal_stress_MPa(self, log_strain: Any, log_strain_rate_per_s: Any) -> np.ndarray:
        """Nominal (1st Piola-Kirchhoff) axial stress (MPa), broadcasting the inputs."""
        raise NotImplementedError

    def stress_history_MPa(self, time_s: Any, log_strain: Any) -> np.ndarray:
        """Stress along a strain history; memoryless models differentiate it for the rate."""
        t = np.asarray(time_s, float)
        e = np.asarray(log_strain, float)
        rate = np.gradient(e, t) if len(t) > 1 else np.zeros_like(e)
        return self.nominal_stress_MPa(e, rate)

    def stress_along_MPa(self, time_s: Any, log_strain: Any,
                         log_strain_rate_per_s: Any) -> np.ndarray:
        """Stress for a sampled protocol: uses the given rate if memoryless, else the history."""
        if self.has_memory:
            return self.stress_history_MPa(time_s, log_strain)
        return self.nominal_stress_MPa(log_strain, log_strain_rate_per_s)

    def force_N(self, elongation_mm: Any, log_strain_rate_per_s: Any, *, area_mm2: float,
                length_mm: float) -> np.ndarray:
        """Axial force (N) at elongation ΔL (mm) from resting length L0: F = A·P(ln(1+ΔL/L0))."""
        e = np.log1p(np.asarray(elongation_mm, float) / length_mm)
        return area_mm2 * self.nominal_stress_MPa(e, log_strain_rate_per_s)

    def stress_gradient(self, log_strain: Any, log_strain_rate_per_s: Any,
                        time_s: Any = None, *, wrt: Collection[str] | None = None,
                        search: bool = False) -> dict[str, np.ndarray]:
        """∂stress/∂parameter (central differences; models override with analytic forms).

        ``wrt``: the parameters wanted (default all; others may be left out).  ``search``:
        the gradient only steers an optimiser's steps (never a reported uncertainty), so a
        model may return a cheaper, less exact one (relative error up to ~1e-6).
        """
        out = {}
        for p in self.parameter_table:
            if wrt is not None and p.name not in wrt:
                continue
            v = getattr(self, p.name)
            h = 1e-6 * max(abs(v), 1e-3)
            lo, hi = max(v - h, p.lower), min(v + h, p.upper)
            sp = self.with_values(**{p.name: hi}).stress_along_MPa(time_s, log_strain,
                                                                     log_strain_rate_per_s)
            sm = self.with_values(**{p.name: lo}).stress_along_MPa(time_s, log_strain,
                                                                     log_strain_rate_per_s)
            out[p.name] = (sp - sm) / (hi - lo)
        return out

    def strain_derivatives(self, log_strain: Any, log_strain_rate_per_s: Any
                           ) -> tuple[np.ndarray, np.ndarray]:
        """(∂P/∂ε, ∂P/∂ε̇) of a memoryless model (central differences; override analytically).

        Used for the Jacobian column of a fitted elongation origin (slack).
        """
        e, r = np.broadcast_arrays(np.asarray(log_strain, float),
                                   np.asarray(log_strain_rate_per_s, float))
        he = 1e-7
        de = (self.nominal_stress_MPa(e + he, r) - self.nominal_stress_MPa(e - he, r)) / (2 * he)
        hr = 1e-6 * np.maximum(np.abs(r), 1e-9)
        dr = (self.nominal_stress_MPa(e, r + hr) - self.nominal_stress_MPa(e, r - hr)) / (2 * hr)
        return de, dr

    def determined_combinations(self, max_strain: float
                                ) -> list[tuple[str, dict[str, Any]]]:
        """Parameter combinations the model's physics says data may determine.

        Each is ``(expression, exponents)``: the combination is Π pᵢ^eᵢ, each exponent a
        number or ``(coefficient, name)`` meaning coefficient × that parameter's value
        (e.g. α^(−β)).  Default: none beyond the parameters themselves.
        """
        return []

    def describe(self) -> str:
        vals = ", ".join(f"{p.name}={getattr(self, p.name):.6g}" for p in self.parameter_table)
        return f"{self.name}({vals})"


REGISTRY: dict[str, type[Model]] = {}


def register(cls: type[Model]) -> type[Model]:
    """Class decorator: add a model to the registry under ``cls.name``."""
    assert {f.name for f in fields(cls)} == set(cls.parameter_names()), cls  # type: ignore
    REGISTRY[cls.name] = cls
    return cls


def get_model(name: str) -> type[Model]:
    """Model class by registered name, with a "did you mean" error for a misspelt one."""
    if name in REGISTRY:
        return REGISTRY[name]
    close = difflib.get_close_matches(name, list(REGISTRY), n=1, cutoff=0.5)
    hint = f"did you mean '{close[0]}'? " if close else ""
    raise UnknownNameError(f"model '{name}' is not registered; {hint}known models: "
                           f"{', '.join(REGISTRY)}")
