"""Starting values of a fit taken from the data (instead of a model's defaults).

For ``qlv`` fitted to relaxation histories (:func:`data_start`):

* the relaxation function starts from the two-term Prony fit of each record's normalised
  relaxation over its hold (:func:`ligfit.properties.protocols.relaxation_properties`, ramp
  corrected), the median over the records of ``g1``, ``tau1_s``, ``g2``, ``tau2_s``;
* the elastic response σᵉ = A (e^(Bε) − 1) starts from a least-squares fit to the loading
  ramps: stress F/A against engineering strain ΔL/L0 over every ramp, divided by the
  relaxation the ramp had time for (G at half the ramp time, to first order), with A linear
  for each B of a log-spaced grid (0.1–300) and the best B refined.

:func:`ligfit.fitting.fit` uses it when no ``initial`` is given, beside the model's default
start (and the Latin-hypercube starts around it), and keeps the best optimum.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

from ..properties.protocols import relaxation_properties

if TYPE_CHECKING:  # annotations only (issue 38: the import chain)
    from .curves import FitCurve


def _elastic_start(curves: Sequence[FitCurve], relax: Mapping[str, float]
                   ) -> tuple[float, float] | None:
    eps, sig = [], []
    g1, g2 = relax.get("g1", 0.0), relax.get("g2", 0.0)
    t1, t2 = relax.get("tau1_s", 1.0), relax.get("tau2_s", 100.0)
    for c in curves:
        k = int(np.argmax(c.elongation_mm))
        if k < 3:
            continue
        e = c.elongation_mm[: k + 1] / c.length_mm
        s = c.force_N[: k + 1] / c.area_mm2
        half = 0.5 * float(c.time_s[k] - c.time_s[0])
        G = 1 - g1 - g2 + g1 * np.exp(-half / t1) + g2 * np.exp(-half / t2)
        eps.append(e)
        sig.append(s / max(G, 1e-3))
    if not eps:
        return None
    e = np.concatenate(eps)
    s = np.concatenate(sig)
    best: tuple[float, float, float] | None = None
    for B in np.geomspace(0.1, 300.0, 60):
        b = np.expm1(B * e)
        bb = float(b @ b)
        if not bb > 0:
            continue
        A = float(b @ s) / bb
        if not A > 0:
            continue
        ss = float(np.sum((A * b - s) ** 2))
        if best is None or ss < best[0]:
            best = (ss, A, float(B))
    return None if best is None else (best[1], best[2])


def data_start(model: str, curves: Sequence[FitCurve], fixed: Mapping[str, float]
               ) -> dict[str, float]:
    """Data-driven starting values for ``model`` (``qlv`` on relaxation records; {} else).

    Parameters
    ----------
    model : str
        Registered model name.
    curves : sequence of FitCurve
        The fit's curves.
    fixed : mapping
        Fixed parameters (not started).
    """
    if model != "qlv":
        return {}
    rel = [c for c in curves if c.protocol == "relaxation"]
    if not rel:
        return {}
    vals: dict[str, list[float]] = {k: [] for k in ("g1", "tau1_s", "g2", "tau2_s")}
    for c in rel:
        try:
            v, _ = relaxation_properties(c.time_s, c.elongation_mm, c.force_N)
        except (ValueError, np.linalg.LinAlgError):
            continue
        if all(np.isfinite(v[k]) for k in vals) and v["g1"] > 0 and v["g2"] > 0 \
                and v["g1"] + v["g2"] < 0.98:
            for k in vals:
                vals[k].append(float(v[k]))
    out: dict[str, float] = {}
    if vals["g1"]:
        out = {k: float(np.median(x)) for k, x in vals.items()}
        # the parameter domains of qlv (weights below 0.49 each)
        out["g1"] = float(np.clip(out["g1"], 1e-3, 0.48))
        out["g2"] = float(np.clip(out["g2"], 1e-3, 0.48))
    elastic = _elastic_start(rel, out)
    if elastic is not None:
        out["A_MPa"], out["B"] = elastic
    return {k: v for k, v in out.items() if k not in fixed}


def start_values(model: str, curves: Sequence[FitCurve], fixed: Mapping[str, float],
                 initial: Mapping[str, Any] | None) -> dict[str, float]:
    """:func:`data_start` when the caller gave no ``initial``, else {}."""
    if initial:
        return {}
    return data_start(model, curves, fixed)
