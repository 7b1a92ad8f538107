"""The model contract, checked: :func:`check_model` (as scikit-learn's ``check_estimator``).

A model author runs ``ligfit.models.check_model(MyModel)`` on a new class; the test suite
runs it on every registered model.  Each check compares the model with something it must
agree with independently of its own code: its parameter table, central finite differences
of its own stress (for analytic gradients and strain derivatives), the identity
P = Σ p_j ∂P/∂p_j its ``linear_parameters`` claim, and physical requirements of a
ligament law (no stress at the resting length, tension growing with strain on loading).
"""

from __future__ import annotations

import math
from dataclasses import fields, is_dataclass

import numpy as np

from ..core.errors import LigfitError
from .base import REGISTRY, Model

#: relative agreement asked of an analytic derivative with central differences
GRADIENT_RTOL = 1e-4


class ModelContractError(LigfitError):
    """A model breaks the contract of :class:`~ligfit.models.base.Model` (names the check)."""


def _fail(cls: type[Model], check: str, detail: str) -> None:
    raise ModelContractError(f"{getattr(cls, 'name', cls.__name__)}: {check}: {detail}")


def _ramp(n: int = 41, strain: float = 0.15, rate: float = 0.01
          ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A constant log-strain-rate loading ramp: time (s), log strain, its rate (1/s)."""
    e = np.linspace(0.0, strain, n)
    return e / rate, e, np.full(n, rate)


def _check_table(cls: type[Model]) -> None:
    if not isinstance(getattr(cls, "name", None), str) or not cls.name:
        _fail(cls, "name", "the class needs a non-empty name (its registry key)")
    table = getattr(cls, "parameter_table", ())
    names = [p.name for p in table]
    if not names or len(set(names)) != len(names):
        _fail(cls, "parameter_table", f"needs unique parameter names; found {names}")
    if not is_dataclass(cls) or {f.name for f in fields(cls)} != set(names):
        _fail(cls, "fields", "must be a dataclass whose fields are the parameter names")
    if not getattr(cls, "__dataclass_params__").frozen:  # noqa: B009
        _fail(cls, "frozen", "the dataclass must be frozen (models are values)")
    for p in table:
        if not (math.isfinite(p.default) and p.lower <= p.default <= p.upper):
            _fail(cls, "parameter_table", f"{p.name}: default {p.default} is not in "
                  f"[{p.lower}, {p.upper}]")
        if p.unit and not p.name.endswith("_" + p.unit.replace(" ", "_")):
            _fail(cls, "unit names", f"{p.name} has unit '{p.unit}': its name must end in "
                  f"_{p.unit.replace(' ', '_')} (names carry units)")
    for attr in ("rate_parameters", "linear_parameters"):
        extra = set(getattr(cls, attr)) - set(names)
        if extra:
            _fail(cls, attr, f"{sorted(extra)} are not parameters")


def _check_domain(cls: type[Model]) -> None:
    p = cls.parameter_table[0]
    bad = p.upper * 2 + 1 if math.isfinite(p.upper) else float("nan")
    try:
        cls(**{**cls.default().values(), p.name: bad})
    except LigfitError:
        return
    _fail(cls, "domain", f"{p.name} = {bad} outside its table's domain was accepted")


def _stress(m: Model, t: np.ndarray, e: np.ndarray, r: np.ndarray) -> np.ndarray:
    return np.asarray(m.stress_along_MPa(t, e, r), float)


def _check_response(cls: type[Model]) -> None:
    m = cls.default()
    t, e, r = _ramp()
    s = _stress(m, t, e, r)
    if s.shape != e.shape or not np.all(np.isfinite(s)):
        _fail(cls, "stress", f"a ramp of {len(e)} samples gave shape {s.shape}, finite "
              f"{bool(np.all(np.isfinite(s)))}")
    if abs(s[0]) > 1e-9 * max(1.0, float(np.max(np.abs(s)))):
        _fail(cls, "resting length", f"stress {s[0]:g} MPa at zero strain (must be 0)")
    if np.any(np.diff(s) < -1e-9 * max(1.0, float(np.max(np.abs(s))))):
        _fail(cls, "loading", "stress falls while the strain grows on a loading ramp")
    if not s[-1] > 0:
        _fail(cls, "loading", "no tension at 15 % strain")
    if not cls.has_memory:
        scalar = m.nominal_stress_MPa(e, 0.01)  # broadcasting a scalar rate
        if np.shape(scalar) != e.shape or not np.allclose(scalar, s, rtol=1e-12, atol=0):
            _fail(cls, "broadcasting", "a scalar rate does not broadcast like an array")
    A, L = 50.0, 30.0
    x = L * np.expm1(e)
    F = np.asarray(m.force_N(x, r, area_mm2=A, length_mm=L), float) if not cls.has_memory \
        else A * s
    if not np.allclose(F, A * s, rtol=1e-12, atol=1e-12):
        _fail(cls, "force_N", "force is not area × nominal stress at ln(1 + ΔL/L0)")
    if cls.has_memory and cls.batched_history:
        both = m.stress_history_MPa(np.vstack([t, t]), np.vstack([e, 0.5 * e]))
        one = m.stress_history_MPa(t, 0.5 * e)
        if not np.allclose(np.asarray(both)[1], one, rtol=1e-10, atol=1e-12):
            _fail(cls, "batched_history", "a history as a row of a 2-D array differs from it "
                  "alone")


def _check_gradients(cls: type[Model]) -> None:
    m = cls.default()
    t, e, r = _ramp()
    if type(m).stress_gradient is not Model.stress_gradient:
        got = m.stress_gradient(e, r, t)
        ref = Model.stress_gradient(m, e, r, t)  # central differences of the model's stress
        for k, g in ref.items():
            if k not in got:
                _fail(cls, "stress_gradient", f"no derivative for {k}")
            scale = max(float(np.max(np.abs(g))), 1e-12)
            err = float(np.max(np.abs(np.asarray(got[k]) - g))) / scale
            if err > GRADIENT_RTOL:
                _fail(cls, "stress_gradient", f"∂stress/∂{k} differs from central differences "
                      f"by {err:.2g} (relative)")
    if not cls.has_memory and type(m).strain_derivatives is not Model.strain_derivatives:
        de, dr = m.strain_derivatives(e[1:], r[1:])
        rde, rdr = Model.strain_derivatives(m, e[1:], r[1:])
        for name, a, b in (("∂P/∂ε", de, rde), ("∂P/∂ε̇", dr, rdr)):
            err = float(np.max(np.abs(a - b))) / max(float(np.max(np.abs(b))), 1e-12)
            if err > 1e-3:  # the reference is a difference quotient of step 1e-7
                _fail(cls, "strain_derivatives", f"{name} differs from central differences "
                      f"by {err:.2g} (relative)")
    if cls.linear_parameters:
        s = _stress(m, t, e, r)
        grad = Model.stress_gradient(m, e, r, t, wrt=cls.linear_parameters)
        v = m.values()
        total = sum(v[k] * grad[k] for k in cls.linear_parameters)
        err = float(np.max(np.abs(total - s))) / max(float(np.max(np.abs(s))), 1e-12)
        if err > 1e-5:
            _fail(cls, "linear_parameters", f"stress is not Σ p ∂P/∂p over "
                  f"{cls.linear_parameters} (off by {err:.2g}, relative)")


def check_model(cls: type[Model], *, registered: bool = True) -> None:
    """Check that a model class keeps the contract of :class:`~ligfit.models.base.Model`.

    Parameters
    ----------
    cls : Model subclass
        The model (a frozen dataclass of unit-named parameters).
    registered : bool
        Also require it in :data:`~ligfit.models.base.REGISTRY` under its name.

    Raises
    ------
    ModelContractError
        Naming the model, the check and what was found.
    """
    _check_table(cls)
    if registered and REGISTRY.get(cls.name) is not cls:
        _fail(cls, "registry", f"not registered as '{cls.name}' (decorate it with @register)")
    _check_domain(cls)
    _check_response(cls)
    _check_gradients(cls)


def check_all() -> list[str]:
    """:func:`check_model` on every registered model; their names (or raises)."""
    for cls in REGISTRY.values():
        check_model(cls)
    return list(REGISTRY)
