"""The joint least-squares problem of a population fit (stage 1 of the global two-stage
method, :mod:`ligfit.fitting.population`): shared shape parameters, per-specimen scale
parameters.

The optimisation vector θ holds the shared parameters (log scale for a parameter whose lower
bound is positive, natural otherwise) followed, specimen by specimen, by the natural
logarithms of that specimen's scale parameters (a specimen with several curves — a
multi-ramp record — has one set for all of them).  Residuals are weighted so that each curve
counts equally (:func:`~ligfit.fitting.problem._weights` with ``"curve"``); the Jacobian is
the models' analytic stress gradient times the area, chained to θ.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from ..core.errors import FitError, LigfitError
from .problem import _weights

if TYPE_CHECKING:  # annotations only (issue 38: the import chain)
    from ..models.base import Model
    from .curves import FitCurve


def _gradient(m: Model, c: FitCurve) -> dict[str, np.ndarray]:
    """∂stress/∂parameter (MPa per parameter unit) of model ``m`` along curve ``c``, through
    its history for a model with memory that has one."""
    if not m.has_memory:
        return m.stress_gradient(c.log_strain, c.log_strain_rate_per_s, c.time_s)
    if hasattr(m, "history_gradient"):
        return m.history_gradient(c.time_s, c.log_strain)  # type: ignore[no-any-return]
    return m.stress_gradient(c.log_strain, c.log_strain_rate_per_s, c.time_s)


@dataclass(frozen=True)
class PopulationProblem:
    """Residuals (N, weighted), Jacobian and search bounds of a population fit's joint
    least squares.

    Attributes
    ----------
    cls : Model class
        The model.
    curves : list of FitCurve
        Every curve, grouped into specimens by ``FitCurve.specimen``.
    scale : tuple of str
        Per-specimen (scale) parameters, optimised as logarithms.
    shared : list of str
        Shared free parameters.
    fixed : dict
        Parameters held fixed (their units).
    ids : list of str
        Specimen ids, in order of first appearance.
    spec_of : ndarray of int
        Per curve, the index of its specimen in ``ids``.
    slog : ndarray of bool
        Per shared parameter, whether it is optimised on a log scale (lower bound > 0).
    w : ndarray
        Weight per curve.
    rows : ndarray of int
        Sample offsets of the curves in the stacked residual vector (len(curves) + 1).
    F : ndarray
        Measured force of every curve, stacked (N).
    """

    cls: type[Model]
    curves: list[FitCurve]
    scale: tuple[str, ...]
    shared: list[str]
    fixed: dict[str, float]
    ids: list[str]
    spec_of: np.ndarray
    slog: np.ndarray
    w: np.ndarray
    rows: np.ndarray
    F: np.ndarray

    @property
    def n_spec(self) -> int:
        """Number of specimens."""
        return len(self.ids)

    @property
    def k_sh(self) -> int:
        """Number of shared free parameters."""
        return len(self.shared)

    @property
    def k_sc(self) -> int:
        """Number of scale parameters per specimen."""
        return len(self.scale)

    def scale_index(self, j: int, q: int) -> int:
        """Position in θ of specimen ``j``'s scale parameter ``q``."""
        return self.k_sh + j * self.k_sc + q

    def unpack(self, theta: np.ndarray) -> tuple[dict[str, float], np.ndarray]:
        """The shared and fixed parameter values (their units) and the specimens × scale
        array of scale parameter values of θ."""
        sh = theta[:self.k_sh]
        with np.errstate(over="ignore"):
            shv = np.where(self.slog, np.exp(sh), sh)
            sc = np.exp(theta[self.k_sh:].reshape(self.n_spec, self.k_sc))
        return {**self.fixed, **dict(zip(self.shared, shv.tolist(), strict=True))}, sc

    def models(self, theta: np.ndarray) -> list[Model]:
        """One model per specimen at θ."""
        common, sc = self.unpack(theta)
        return [self.cls(**common, **dict(zip(self.scale, sc[j].tolist(), strict=True)))
                for j in range(self.n_spec)]

    def predict(self, ms: list[Model]) -> np.ndarray:
        """Predicted force of every curve, stacked (N), each by its specimen's model."""
        return np.concatenate([c.area_mm2 * ms[j].stress_along_MPa(
            c.time_s, c.log_strain, c.log_strain_rate_per_s) for c, j in
            zip(self.curves, self.spec_of, strict=True)])

    def residuals(self, theta: np.ndarray) -> np.ndarray:
        """Weighted residuals (predicted − measured, N); 1e6 everywhere where θ gives no
        valid model."""
        try:
            ms = self.models(theta)
        except LigfitError:
            return np.full(len(self.F), 1e6)
        return np.concatenate([self.w[i] * (p - c.force_N) for i, (c, p) in enumerate(
            zip(self.curves, np.split(self.predict(ms), self.rows[1:-1]), strict=True))])

    def jacobian(self, theta: np.ndarray) -> np.ndarray:
        """∂(weighted residual)/∂θ (zero where θ gives no valid model)."""
        J = np.zeros((len(self.F), self.k_sh + self.n_spec * self.k_sc))
        try:
            ms = self.models(theta)
        except LigfitError:
            return J
        common, sc = self.unpack(theta)
        for i, (c, j) in enumerate(zip(self.curves, self.spec_of, strict=True)):
            g = _gradient(ms[j], c)
            a, b = self.rows[i], self.rows[i + 1]
            for q, n in enumerate(self.shared):
                J[a:b, q] = self.w[i] * c.area_mm2 * g[n] * (common[n] if self.slog[q] else 1.0)
            for q, n in enumerate(self.scale):
                J[a:b, self.scale_index(j, q)] = self.w[i] * c.area_mm2 * g[n] * sc[j, q]
        return J

    def scale_bounds(self, start: Mapping[str, float]) -> tuple[np.ndarray, np.ndarray]:
        """Bounds of one specimen's log scale parameters: the logarithms of the parameters'
        domain, the lower one at least 1e-9 × the start value."""
        table = {p.name: p for p in self.cls.parameter_table}
        sc0 = self.scale_start(start)
        lo = np.array([math.log(max(table[n].lower, 1e-9 * sc0[q]))
                       for q, n in enumerate(self.scale)])
        return lo, np.log([table[n].upper for n in self.scale])

    def scale_start(self, start: Mapping[str, float]) -> np.ndarray:
        """Start values of the scale parameters (their units): ``start``'s, at least
        1e-6 × max(upper bound, 1) and 1e-9."""
        table = {p.name: p for p in self.cls.parameter_table}
        return np.array([max(start[n], 1e-6 * max(table[n].upper, 1.0), 1e-9)
                         for n in self.scale])

    def search(self, start: Mapping[str, float]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(theta0, tlo, thi)``: θ at the values ``start`` (every specimen at the same scale
        parameters), inside the bounds of θ."""
        table = {p.name: p for p in self.cls.parameter_table}
        slog = self.slog
        lo_sh = np.array([table[n].lower for n in self.shared])
        hi_sh = np.array([table[n].upper for n in self.shared])
        tlo_sh = np.where(slog, np.log(np.maximum(lo_sh, 1e-300)), lo_sh)
        thi_sh = np.where(slog, np.log(hi_sh), hi_sh)
        tlo_sc, thi_sc = self.scale_bounds(start)
        sh0 = [start[n] for n in self.shared]
        theta0 = np.concatenate([np.where(slog, np.log(np.maximum(sh0, 1e-300)), sh0),
                                 np.tile(np.log(self.scale_start(start)), self.n_spec)])
        tlo = np.concatenate([tlo_sh, np.tile(tlo_sc, self.n_spec)])
        thi = np.concatenate([thi_sh, np.tile(thi_sc, self.n_spec)])
        return np.clip(theta0, tlo + 1e-9, thi - 1e-9), tlo, thi


def population_problem(model: type[Model], curves: Sequence[FitCurve], scale: Sequence[str],
                       fixed: Mapping[str, float]) -> PopulationProblem:
    """The problem of ``curves`` with ``scale`` per specimen and ``fixed`` held.

    Raises
    ------
    FitError
        Scale parameters not of the model, a fixed scale parameter, or fewer than 3
        specimens.
    """
    names = model.parameter_names()
    if not scale or any(s not in names for s in scale):
        raise FitError(f"population fit of {model.name}: give per-specimen scale "
                       f"parameters among {', '.join(names)}")
    if set(scale) & set(fixed):
        raise FitError("a per-specimen scale parameter cannot be fixed; remove it from "
                       "the fixed parameters or from the scale list")
    ids = list(dict.fromkeys(c.specimen for c in curves))
    if len(ids) < 3:
        raise FitError(f"a population fit needs at least 3 specimens; found {len(ids)}")
    table = {p.name: p for p in model.parameter_table}
    shared = [n for n in names if n not in scale and n not in fixed]
    return PopulationProblem(cls=model, curves=list(curves), scale=tuple(scale),
                             shared=shared, fixed=dict(fixed), ids=ids,
                             spec_of=np.array([ids.index(c.specimen) for c in curves]),
                             slog=np.array([table[n].lower > 0 for n in shared], bool),
                             w=_weights(curves, "curve"),
                             rows=np.cumsum([0] + [len(c.force_N) for c in curves]),
                             F=np.concatenate([c.force_N for c in curves]))
