"""The weighted multi-curve least-squares problem: residuals, Jacobian, weights, transforms."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from ..errors import FitError, LigfitError
from ..models.base import Model
from .curves import FitCurve


class _Problem:
    """Residuals and Jacobian of a weighted multi-curve least-squares problem."""

    def __init__(self, cls: type[Model], curves: Sequence[FitCurve], free: list[str],
                 fixed: dict[str, float], weights: np.ndarray):
        self.cls, self.curves, self.free, self.fixed = cls, list(curves), free, fixed
        table = {p.name: p for p in cls.parameter_table}
        self.log = np.array([table[n].lower > 0 for n in free])
        self.t = np.concatenate([c.time_s for c in curves])
        self.e = np.concatenate([c.log_strain for c in curves])
        self.r = np.concatenate([c.log_strain_rate_per_s for c in curves])
        self.F = np.concatenate([c.force_N for c in curves])
        self.A = np.concatenate([np.full(len(c.force_N), c.area_mm2) for c in curves])
        self.bounds_idx = np.cumsum([0] + [len(c.force_N) for c in curves])
        self.w = np.concatenate([np.full(len(c.force_N), w) for c, w in zip(curves, weights,
                                                                            strict=True)])

    def to_params(self, theta: np.ndarray) -> dict[str, float]:
        with np.errstate(over="ignore"):
            vals = np.where(self.log, np.exp(theta), theta)
        return {**self.fixed, **dict(zip(self.free, vals.tolist(), strict=True))}

    def to_theta(self, params: Mapping[str, float]) -> np.ndarray:
        v = np.array([params[n] for n in self.free], float)
        return np.where(self.log, np.log(np.maximum(v, 1e-300)), v)

    def model(self, theta: np.ndarray) -> Model:
        return self.cls(**self.to_params(theta))

    def predict(self, m: Model) -> np.ndarray:
        if not m.has_memory:
            return self.A * m.nominal_stress_MPa(self.e, self.r)
        parts = []
        for c in self.curves:
            parts.append(c.area_mm2 * m.stress_history_MPa(c.time_s, c.log_strain))
        return np.concatenate(parts)

    def residuals(self, theta: np.ndarray) -> np.ndarray:
        try:
            m = self.model(theta)
        except LigfitError:
            return np.full(len(self.F), 1e6)
        return self.w * (self.predict(m) - self.F)

    def jac_params(self, m: Model) -> np.ndarray:
        """∂(weighted residual)/∂(free parameter, natural scale)."""
        if not m.has_memory:
            g = m.stress_gradient(self.e, self.r, self.t)
            return np.column_stack([self.w * self.A * g[n] for n in self.free])
        if hasattr(m, "history_gradient"):
            parts = [c.area_mm2 * np.column_stack([gd[n] for n in self.free]) for c, gd in
                     ((c, m.history_gradient(c.time_s, c.log_strain)) for c in self.curves)]
            return self.w[:, None] * np.concatenate(parts)
        cols = []
        for n in self.free:
            v = getattr(m, n)
            p = {q.name: q for q in m.parameter_table}[n]
            h = 1e-6 * max(abs(v), 1e-6)
            hi, lo = min(v + h, p.upper), max(v - h, p.lower)
            d = (self.predict(m.with_values(**{n: hi})) - self.predict(m.with_values(**{n: lo})))
            cols.append(self.w * d / (hi - lo))
        return np.column_stack(cols)

    def jacobian(self, theta: np.ndarray) -> np.ndarray:
        try:
            m = self.model(theta)
        except LigfitError:
            return np.zeros((len(self.F), len(self.free)))
        J = self.jac_params(m)
        with np.errstate(over="ignore"):
            vals = np.where(self.log, np.exp(theta), 1.0)
        return J * vals



def _goodness(y: np.ndarray, yhat: np.ndarray) -> dict[str, float]:
    res = yhat - y
    rmse = float(np.sqrt(np.mean(res**2)))
    ss = float(np.sum((y - y.mean()) ** 2))
    rng = float(y.max() - y.min()) if len(y) else 0.0
    return {"r2": 1.0 - float(np.sum(res**2)) / ss if ss > 0 else float("nan"),
            "rmse_N": rmse, "nrmse": rmse / rng if rng > 0 else float("nan"), "n": len(y)}



def _weights(curves: Sequence[FitCurve], weights: Any) -> np.ndarray:
    """Per-point weight of each curve, so curve c carries total weight ∝ its user weight."""
    user = np.ones(len(curves))
    if isinstance(weights, Mapping):
        for i, c in enumerate(curves):
            user[i] = float(weights.get(c.specimen, weights.get(c.group, weights.get(
                f"{c.strain_rate_per_s:g}", 1.0))))
    elif weights not in (None, "curve", "point"):
        raise FitError("weights must be 'curve', 'point' or a mapping of specimen/group to "
                       "weight")
    n = np.array([len(c.force_N) for c in curves], float)
    if weights == "point":
        per_point = user
    else:
        per_point = user / n * n.sum() / user.sum()
    return np.sqrt(per_point)
