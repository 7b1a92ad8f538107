"""The design a fit rests on, checked once: what the curves can and cannot determine.

Every uncertainty and verdict of ligfit asks this one object (:class:`Design`, built by
:func:`design_of` from the fitted or validated curves) instead of counting for itself:

Distinct rates
    Curves are sorted by nominal strain rate and merged into one *distinct rate* when their
    rates lie within :data:`RATE_MERGE_FACTOR` (10 %) of the lowest rate of the group, or when
    they were pulled at one crosshead speed (within the same 10 %, the speed being the
    curve's median dΔL/dt).  Rates of one speed differ only through the specimens' lengths
    (5 mm/min on 18–20 mm specimens: 0.0042–0.0046 1/s), so they carry no information on the
    rate dependence: a viscous parameter fitted to them is fitted to length differences.
Curves and specimens per rate, per resampling cell and per parameter
    A (group, rate) cell with one specimen makes every bootstrap resample of that cell the
    original (a zero-width interval); a distinct rate with one curve gives a verdict on one
    curve.
Parameters at a bound
    A parameter within 0.1 % of a bound of its search is *at its bound*: never "determined",
    whatever its standard error says (the error is a one-sided local slope there).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from .curves import cell_of

if TYPE_CHECKING:  # annotations only (issue 38: the import chain)
    from .curves import FitCurve

#: rates (or crosshead speeds) within this factor of the lowest of a group are one rate
RATE_MERGE_FACTOR = 1.10
#: fewest curves per distinct rate for a verdict on that rate
MIN_CURVES_PER_RATE = 2
#: fewest curves in total for a verdict of a validation
MIN_CURVES_TOTAL = 3
#: a parameter within this relative distance of a bound is flagged "at bound"
AT_BOUND_RELATIVE = 1e-3


def at_bound(value: float, lo: float, hi: float, default: float) -> str | None:
    """'lower' or 'upper' when ``value`` is within 0.1 % of that bound, else None (a bound of
    0 is reached within 1e-6 of the parameter's scale, ``default``, or of 1)."""
    def near(b: float) -> bool:
        tol = AT_BOUND_RELATIVE * (abs(b) if b != 0 else max(abs(default), 1.0) * 1e-3)
        return abs(value - b) <= tol
    if math.isfinite(lo) and near(lo):
        return "lower"
    if math.isfinite(hi) and near(hi):
        return "upper"
    return None


def curve_speed_mm_per_s(c: FitCurve) -> float:
    """The crosshead speed of a curve (mm/s): the median of its elongation rate dΔL/dt."""
    v = np.asarray(c.speed, float)
    v = v[np.isfinite(v) & (v > 0)]
    if v.size:
        return float(np.median(v))
    return float(c.strain_rate_per_s * c.length_mm)


@dataclass(frozen=True)
class DistinctRate:
    """One distinct strain rate: the nominal rates (1/s) merged into it and their curves.

    ``one_speed`` is True when rates further apart than 10 % were merged because their
    curves share one crosshead speed (the rates then differ only by specimen length).
    """

    rates_per_s: tuple[float, ...]
    speeds_mm_per_s: tuple[float, ...]
    n_curves: int
    n_specimens: int
    one_speed: bool = False

    @property
    def rate_per_s(self) -> float:
        """The representative rate: the geometric mean of the merged rates, 3 digits."""
        r = np.asarray(self.rates_per_s, float)
        return float(f"{float(np.exp(np.mean(np.log(r)))):.3g}")

    @property
    def label(self) -> str:
        lo, hi = min(self.rates_per_s), max(self.rates_per_s)
        if len(self.rates_per_s) == 1 or f"{lo:.3g}" == f"{hi:.3g}":
            return f"{lo:.3g} 1/s"
        return f"{lo:.3g}–{hi:.3g} 1/s"

    def contains(self, rate: float) -> bool:
        return any(abs(rate - r) <= 1e-9 * max(abs(r), 1e-300) for r in self.rates_per_s)


@dataclass(frozen=True)
class Design:
    """The design of a set of curves (see the module docstring); build it with
    :func:`design_of`."""

    rates: tuple[DistinctRate, ...]
    cells: tuple[tuple[str, float, int], ...]
    n_curves: int
    n_specimens: int
    n_free_parameters: int = 0
    at_bound: Mapping[str, str] = field(default_factory=dict)

    # --- rates ---------------------------------------------------------------------
    @property
    def n_rates(self) -> int:
        """Distinct rates after merging (the number the rate dependence rests on)."""
        return len(self.rates)

    @property
    def curves_per_rate(self) -> tuple[int, ...]:
        return tuple(r.n_curves for r in self.rates)

    def rate_index(self, rate: float) -> int:
        """Index in :attr:`rates` of the distinct rate a nominal ``rate`` (1/s) belongs to."""
        for i, r in enumerate(self.rates):
            if r.contains(rate):
                return i
        # a rate not among the curves': the nearest on a log scale
        d = [abs(math.log(rate / r.rate_per_s)) for r in self.rates]
        return int(np.argmin(d))

    def rate_statement(self) -> str:
        """Why the rate dependence is not determined ('' when there are ≥ 2 distinct rates)."""
        if self.n_rates >= 2 or not self.rates:
            return ""
        r = self.rates[0]
        if len(r.rates_per_s) == 1:
            return f"one rate only ({r.label}): no rate spread"
        speeds = r.speeds_mm_per_s
        if r.one_speed:
            v = float(np.median(speeds))
            return (f"the rates {r.label} come from one crosshead speed ({v * 60:.3g} mm/min) "
                    "and differ only by specimen length, so they are one rate: no rate spread")
        return (f"the rates {r.label} lie within {RATE_MERGE_FACTOR - 1:.0%} of each other, "
                "so they are one rate: no rate spread")

    # --- resampling cells ----------------------------------------------------------
    @property
    def one_specimen_cells(self) -> list[tuple[str, float]]:
        """(group, rate) cells holding a single specimen."""
        return [(g, r) for g, r, n in self.cells if n < 2]

    @property
    def one_specimen_rates(self) -> list[DistinctRate]:
        """Distinct rates holding a single specimen."""
        return [r for r in self.rates if r.n_specimens < 2]

    # --- parameters -----------------------------------------------------------------
    @property
    def specimens_per_parameter(self) -> float:
        return (self.n_specimens / self.n_free_parameters if self.n_free_parameters
                else float("inf"))

    def is_at_bound(self, name: str) -> bool:
        return name in self.at_bound

    def parameter_note(self) -> str:
        """A warning when 2 or more specimens are fewer than the free parameters ('' else)."""
        if not 2 <= self.n_specimens < self.n_free_parameters:
            return ""
        return (f"design: {self.n_specimens} specimens for {self.n_free_parameters} free "
                "parameters: the intervals rest on the noise along the curves, not on the "
                "spread between specimens, which so few specimens cannot measure")

    # --- verdicts ---------------------------------------------------------------------
    def too_few_for_verdict(self) -> str:
        """Why the curves are too few for a verdict ('' when they suffice): fewer than
        :data:`MIN_CURVES_PER_RATE` per distinct rate or :data:`MIN_CURVES_TOTAL` in all."""
        thin = [r for r in self.rates if r.n_curves < MIN_CURVES_PER_RATE]
        if self.n_curves < MIN_CURVES_TOTAL:
            return (f"{self.n_curves} curve(s) in all (fewer than {MIN_CURVES_TOTAL})")
        if thin:
            return ("one curve at " + ", ".join(r.label for r in thin)
                    + f" (fewer than {MIN_CURVES_PER_RATE} per rate)")
        return ""

    def n_per_rate_text(self) -> str:
        """'n = 3 at 0.003 1/s, 1 at 0.03 1/s'."""
        return "n = " + ", ".join(f"{r.n_curves} at {r.label}" for r in self.rates)

    def to_dict(self) -> dict[str, Any]:
        return {"distinct_rates": [{"rates_per_s": list(r.rates_per_s),
                                    "rate_per_s": r.rate_per_s,
                                    "speeds_mm_per_s": list(r.speeds_mm_per_s),
                                    "n_curves": r.n_curves, "n_specimens": r.n_specimens,
                                    "one_speed": r.one_speed} for r in self.rates],
                "n_rates": self.n_rates, "n_curves": self.n_curves,
                "n_specimens": self.n_specimens,
                "cells": [{"group": g, "strain_rate_per_s": r, "n_specimens": n}
                          for g, r, n in self.cells],
                "n_free_parameters": self.n_free_parameters,
                "specimens_per_parameter": (None if not math.isfinite(
                    self.specimens_per_parameter) else self.specimens_per_parameter),
                "at_bound": dict(self.at_bound),
                "rule": f"rates within {RATE_MERGE_FACTOR - 1:.0%} of each other, or from one "
                        "crosshead speed, are one rate"}


def _greedy(values: np.ndarray) -> list[list[int]]:
    """Indices grouped so that every group lies within RATE_MERGE_FACTOR of its lowest."""
    order = np.argsort(values, kind="stable")
    groups: list[list[int]] = []
    lo = math.nan
    for i in order:
        v = float(values[i])
        if groups and v <= lo * RATE_MERGE_FACTOR * (1 + 1e-12):
            groups[-1].append(int(i))
        else:
            groups.append([int(i)])
            lo = v
    return groups


def design_of(curves: Sequence[FitCurve], free: Iterable[str] = (),
              at_bound: Mapping[str, str | None] | None = None) -> Design:
    """The :class:`Design` of ``curves``; ``free`` the fitted parameters, ``at_bound`` their
    bound flags ('lower'/'upper'/None)."""
    n = len(curves)
    rates = np.array([float(c.strain_rate_per_s) for c in curves])
    speeds = np.array([curve_speed_mm_per_s(c) for c in curves])
    # union of "rates within 10 %" and "one crosshead speed": each a greedy grouping
    parent = list(range(n))

    def find(i: int) -> int:
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return i

    def join(grp: list[int]) -> None:
        for j in grp[1:]:
            parent[find(j)] = find(grp[0])

    for grp in _greedy(rates):
        join(grp)
    by_speed = _greedy(speeds) if n else []
    for grp in by_speed:
        join(grp)
    members: dict[int, list[int]] = {}
    for i in range(n):
        members.setdefault(find(i), []).append(i)
    out = []
    for idx in sorted(members.values(), key=lambda m: float(np.min(rates[m]))):
        rs = sorted({float(rates[i]) for i in idx})
        one_speed = (len(rs) > 1 and max(rs) > min(rs) * RATE_MERGE_FACTOR * (1 + 1e-12))
        if not one_speed and len(rs) > 1:
            # merged within 10 %; still say whether one speed explains the spread
            sp = speeds[idx]
            one_speed = bool(np.max(sp) <= np.min(sp) * RATE_MERGE_FACTOR)
        out.append(DistinctRate(rates_per_s=tuple(rs),
                                speeds_mm_per_s=tuple(sorted({round(float(speeds[i]), 12)
                                                              for i in idx})),
                                n_curves=len(idx),
                                n_specimens=len({curves[i].specimen for i in idx}),
                                one_speed=bool(one_speed)))
    cells: dict[tuple[str, float], set[str]] = {}
    for c in curves:
        cells.setdefault(cell_of(c), set()).add(c.specimen)
    free = list(free)
    flags = {k: str(v) for k, v in (at_bound or {}).items() if v}
    return Design(rates=tuple(out),
                  cells=tuple((g, r, len(s)) for (g, r), s in cells.items()),
                  n_curves=n, n_specimens=len({c.specimen for c in curves}),
                  n_free_parameters=len(free), at_bound=flags)


__all__ = ["AT_BOUND_RELATIVE", "Design", "DistinctRate", "MIN_CURVES_PER_RATE",
           "MIN_CURVES_TOTAL", "RATE_MERGE_FACTOR", "at_bound", "curve_speed_mm_per_s",
           "design_of"]
