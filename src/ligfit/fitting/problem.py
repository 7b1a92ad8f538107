"""The weighted multi-curve least-squares problem: residuals, Jacobian, weights, transforms.

The optimisation vector θ holds the free model parameters (log scale for a parameter whose
lower bound is positive, natural otherwise) followed, with ``origin='fit'``, by one slack
s_i ≥ 0 (mm) per curve: the model sees ΔL − s_i, and zero force while ΔL < s_i.  The
slack columns of the Jacobian are analytic for memoryless models:

    ∂F/∂s = −A [∂P/∂ε / (L0 + ΔL − s) + ∂P/∂ε̇ · v / (L0 + ΔL − s)²]     (ΔL > s)

(v = dΔL/dt); for models with memory they are central differences of the curve's history.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

from ..core.errors import FitError, LigfitError

if TYPE_CHECKING:  # annotations only (issue 38: the import chain)
    from ..models.base import Model
    from .curves import FitCurve


def check_histories(model: str, curves: Sequence[FitCurve]) -> None:
    """A model with memory integrates along each curve's time: refuse, naming the curve
    and the sample, a curve whose time does not increase strictly (instead of the model's
    error that names no specimen)."""
    for c in curves:
        bad = np.flatnonzero(np.diff(np.asarray(c.time_s, float)) <= 0)
        if bad.size:
            i = int(bad[0]) + 1
            raise FitError(f"curve {c.specimen} (rate {c.strain_rate_per_s:g} 1/s): the "
                           f"{model} model integrates along time, but its time does not "
                           f"increase at sample {i + 1} of the fitted curve "
                           f"({float(c.time_s[i - 1]):g} s then {float(c.time_s[i]):g} s)"
                           + ("; it is an average curve of paper mode: fit with --mode "
                              "specimen" if c.n_specimens > 1 else
                              "; fix or resample the record's time column"))


class _Problem:
    """Residuals and Jacobian of a weighted multi-curve least-squares problem."""

    def __init__(self, cls: type[Model], curves: Sequence[FitCurve], free: list[str],
                 fixed: dict[str, float], weights: np.ndarray, slack: bool = False):
        self.cls, self.curves, self.free, self.fixed = cls, list(curves), free, fixed
        table = {p.name: p for p in cls.parameter_table}
        self.log = np.array([table[n].lower > 0 for n in free], bool)
        self.k = len(free)
        self.slack = slack
        self.ns = len(self.curves) if slack else 0
        self.t = np.concatenate([c.time_s for c in curves])
        self.x = np.concatenate([c.elongation_mm for c in curves])
        self.L = np.concatenate([np.full(len(c.force_N), c.length_mm) for c in curves])
        self.v = np.concatenate([c.speed for c in curves])
        self.e = np.concatenate([c.log_strain for c in curves])
        self.r = np.concatenate([c.log_strain_rate_per_s for c in curves])
        self.F = np.concatenate([c.force_N for c in curves])
        self.A = np.concatenate([np.full(len(c.force_N), c.area_mm2) for c in curves])
        self.bounds_idx = np.cumsum([0] + [len(c.force_N) for c in curves])
        self.cid = np.repeat(np.arange(len(self.curves)), np.diff(self.bounds_idx))
        self.w = np.concatenate([np.full(len(c.force_N), w) for c, w in zip(curves, weights,
                                                                            strict=True)])
        self._rows: np.ndarray | None = None
        if cls.has_memory:
            check_histories(cls.name, curves)
        if cls.has_memory and cls.batched_history and len(self.curves) > 1:
            self._pack_rows()

    def _pack_rows(self) -> None:
        """The curves' times as rows of one array, for a model that computes all its
        histories at once (``batched_history``): 4-5x faster than one call per curve.
        A short row is continued by times 1e-9 apart (relative), strictly increasing, whose
        values are never read."""
        n = np.diff(self.bounds_idx)
        length = int(n.max())
        self._mask = np.arange(length)[None, :] < n[:, None]
        self._last = self.bounds_idx[1:] - 1
        t_last = self.t[self._last]
        step = 1e-9 * np.maximum(np.abs(t_last), 1.0)
        rows = t_last[:, None] + step[:, None] * (np.arange(length)[None, :] - (n - 1)[:, None])
        rows[self._mask] = self.t
        self._rows = rows

    def _as_rows(self, v: np.ndarray) -> np.ndarray:
        """Per-point values as rows of :attr:`_rows` (a short row continued by its last)."""
        out = np.repeat(v[self._last][:, None], self._mask.shape[1], axis=1)
        out[self._mask] = v
        return out

    # --- parameter vector --------------------------------------------------------------
    def to_params(self, theta: np.ndarray) -> dict[str, float]:
        th = np.asarray(theta, float)[: self.k]
        with np.errstate(over="ignore"):
            vals = np.where(self.log, np.exp(th), th)
        return {**self.fixed, **dict(zip(self.free, vals.tolist(), strict=True))}

    def slacks(self, theta: np.ndarray) -> np.ndarray:
        """Per-curve slack (mm); zeros without ``origin='fit'``."""
        if not self.slack:
            return np.zeros(len(self.curves))
        return np.asarray(theta, float)[self.k:]

    def to_theta(self, params: Mapping[str, float], slacks: np.ndarray | None = None
                 ) -> np.ndarray:
        v = np.array([params[n] for n in self.free], float)
        th = np.where(self.log, np.log(np.maximum(v, 1e-300)), v)
        if self.slack:
            s = np.zeros(self.ns) if slacks is None else np.asarray(slacks, float)
            th = np.concatenate([th, s])
        return th

    def natural(self, theta: np.ndarray) -> np.ndarray:
        """θ on the natural scale (parameter values, then slacks)."""
        th = np.asarray(theta, float)
        with np.errstate(over="ignore"):
            head = np.where(self.log, np.exp(th[: self.k]), th[: self.k])
        return np.concatenate([head, th[self.k:]])

    def model(self, theta: np.ndarray) -> Model:
        return self.cls(**self.to_params(theta))

    # --- kinematics with slack ------------------------------------------------------------
    def kinematics(self, s: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(log strain, log rate, ΔL − s clipped at 0) for per-curve slacks ``s``."""
        if not self.slack:
            return self.e, self.r, self.x
        xs = np.maximum(self.x - s[self.cid], 0.0)
        return np.log1p(xs / self.L), self.v / (self.L + xs), xs

    def predict(self, m: Model, theta: np.ndarray | None = None) -> np.ndarray:
        s = self.slacks(theta) if theta is not None else np.zeros(len(self.curves))
        e, r, _ = self.kinematics(s)
        if not m.has_memory:
            return self.A * m.nominal_stress_MPa(e, r)
        if self._rows is not None:
            return m.stress_history_MPa(self._rows, self._as_rows(e))[self._mask] * self.A
        parts = []
        for i, c in enumerate(self.curves):
            a, b = self.bounds_idx[i], self.bounds_idx[i + 1]
            parts.append(c.area_mm2 * m.stress_history_MPa(c.time_s, e[a:b]))
        return np.concatenate(parts)

    def residuals(self, theta: np.ndarray) -> np.ndarray:
        try:
            m = self.model(theta)
        except LigfitError:
            return np.full(len(self.F), 1e6)
        return self.w * (self.predict(m, theta) - self.F)

    def jac_params(self, m: Model, theta: np.ndarray | None = None,
                   search: bool = False) -> np.ndarray:
        """∂(weighted residual)/∂(free parameter, natural scale; then slacks in mm).

        ``search``: for the optimiser's steps only (see :meth:`Model.stress_gradient`); the
        covariance of a result uses the exact one.
        """
        s = self.slacks(theta) if theta is not None else np.zeros(len(self.curves))
        e, r, xs = self.kinematics(s)
        if not m.has_memory:
            g = m.stress_gradient(e, r, self.t, wrt=self.free, search=search)
            J = np.column_stack([self.w * self.A * g[n] for n in self.free]) if self.free \
                else np.zeros((len(self.F), 0))
        else:
            Jh = self._history_jac(m, e) if hasattr(m, "history_gradient") else None
            J = Jh if Jh is not None else self._numeric_jac(m, theta)
        if not self.slack:
            return J
        return np.hstack([J, self._jac_slack(m, s, e, r, xs)])

    def _numeric_jac(self, m: Model, theta: np.ndarray | None) -> np.ndarray:
        """Bounded central differences in each free parameter."""
        cols = []
        for n in self.free:
            v = getattr(m, n)
            p = {q.name: q for q in m.parameter_table}[n]
            h = 1e-6 * max(abs(v), 1e-6)
            hi, lo = min(v + h, p.upper), max(v - h, p.lower)
            th = theta if theta is not None else self.to_theta(m.values())
            d = (self.predict(m.with_values(**{n: hi}), th)
                 - self.predict(m.with_values(**{n: lo}), th))
            cols.append(self.w * d / (hi - lo))
        return np.column_stack(cols)

    def _history_jac(self, m: Model, e: np.ndarray) -> np.ndarray | None:
        """The model's history gradient, or None where its steps would leave the bounds."""
        parts = []
        try:
            if self._rows is not None:
                gd = m.history_gradient(self._rows, self._as_rows(e))  # type: ignore[attr-defined]
                return self.w[:, None] * (self.A[:, None] * np.column_stack(
                    [gd[n][self._mask] for n in self.free]))
            for i, c in enumerate(self.curves):
                a, b = self.bounds_idx[i], self.bounds_idx[i + 1]
                gd = m.history_gradient(c.time_s, e[a:b])  # type: ignore[attr-defined]
                parts.append(c.area_mm2 * np.column_stack([gd[n] for n in self.free]))
        except LigfitError:  # a parameter next to its bound: bounded differences instead
            return None
        return self.w[:, None] * np.concatenate(parts)

    def _jac_slack(self, m: Model, s: np.ndarray, e: np.ndarray, r: np.ndarray,
                   xs: np.ndarray) -> np.ndarray:
        Js = np.zeros((len(self.F), self.ns))
        rows = np.arange(len(self.F))
        if not m.has_memory:
            dPde, dPdr = m.strain_derivatives(e, r)
            on = self.x > s[self.cid]
            Lx = self.L + xs
            d = np.where(on, -self.A * (dPde / Lx + dPdr * self.v / Lx**2), 0.0)
            Js[rows, self.cid] = self.w * d
            return Js
        for i, c in enumerate(self.curves):
            a, b = self.bounds_idx[i], self.bounds_idx[i + 1]
            h = 1e-4 * max(c.length_mm, 1.0) * 1e-2
            sp, sm = s[i] + h, max(s[i] - h, 0.0)
            fp = m.stress_history_MPa(c.time_s, np.log1p(np.maximum(c.elongation_mm - sp, 0.0)
                                                        / c.length_mm))
            fm = m.stress_history_MPa(c.time_s, np.log1p(np.maximum(c.elongation_mm - sm, 0.0)
                                                        / c.length_mm))
            Js[a:b, i] = self.w[a:b] * c.area_mm2 * (fp - fm) / (sp - sm)
        return Js

    def jacobian(self, theta: np.ndarray) -> np.ndarray:
        try:
            m = self.model(theta)
        except LigfitError:
            return np.zeros((len(self.F), self.k + self.ns))
        J = self.jac_params(m, theta, search=True)
        with np.errstate(over="ignore"):
            vals = np.where(self.log, np.exp(np.asarray(theta, float)[: self.k]), 1.0)
        scale = np.concatenate([vals, np.ones(self.ns)])
        return J * scale


def goodness_of_fit(y: np.ndarray, yhat: np.ndarray) -> dict[str, float]:
    """R², RMSE (N), NRMSE (RMSE / force range) and n on exactly the samples given."""
    res = yhat - y
    rmse = float(np.sqrt(np.mean(res**2))) if len(y) else float("nan")
    ss = float(np.sum((y - y.mean()) ** 2)) if len(y) else 0.0
    rng = float(y.max() - y.min()) if len(y) else 0.0
    return {"r2": 1.0 - float(np.sum(res**2)) / ss if ss > 0 else float("nan"),
            "rmse_N": rmse, "nrmse": rmse / rng if rng > 0 else float("nan"), "n": len(y)}


def weight_key_check(curves: Sequence[FitCurve], weights: Mapping[str, Any]) -> None:
    """Refuse a weight on an unknown specimen/group/rate, or a negative or non-finite one."""
    known = ({c.specimen for c in curves} | {c.group for c in curves}
             | {f"{c.strain_rate_per_s:g}" for c in curves})
    for k, v in weights.items():
        if str(k) not in known:
            raise FitError(f"weight '{k}': no specimen, group or rate of that name among the "
                           f"fitted curves; use one of {', '.join(sorted(known)[:12])}"
                           + (f" (and {len(known) - 12} more)" if len(known) > 12 else ""))
        try:
            f = float(v)
        except (TypeError, ValueError):
            f = float("nan")
        if not np.isfinite(f) or f < 0:
            raise FitError(f"weight '{k}' must be a finite number >= 0; found {v!r}")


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
    if not user.sum() > 0:
        raise FitError("every curve has weight 0; give at least one positive weight")
    n = np.array([len(c.force_N) for c in curves], float)
    if weights == "point":
        per_point = user
    else:
        per_point = user / n * n.sum() / user.sum()
    return np.sqrt(per_point)
