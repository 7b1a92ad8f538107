"""Noise of a record, and changes that exceed it: a note about a curve ("the force decreases
with elongation") is made only when the change is larger than the noise measured from that
curve, once per curve (never per sample pair).

The noise level is the robust standard deviation of a curve's white noise from its second
differences: for samples y_i = f(x_i) + e_i with smooth f and independent e_i of SD σ,
Δ²y_i = y_{i+1} − 2 y_i + y_{i−1} has SD √6·σ (f's curvature adds little at a fine sampling),
so σ̂ = 1.4826 · MAD(Δ²y) / √6 (the MAD makes a few steps or spikes harmless).
"""

from __future__ import annotations

import math

import numpy as np

#: a drop is a change when it exceeds this many noise SDs ...
DROP_NOISE_FACTOR = 4.0
#: ... and this fraction of the curve's largest force (no note for a drop no figure shows)
DROP_RELATIVE_FLOOR = 1e-4


def noise_sd(y: np.ndarray) -> float:
    """Robust SD (same unit as ``y``) of the white noise of a sampled curve (0 when fewer
    than 5 samples)."""
    y = np.asarray(y, float)
    y = y[np.isfinite(y)]
    if y.size < 5:
        return 0.0
    d2 = np.diff(y, 2)
    mad = float(np.median(np.abs(d2 - np.median(d2))))
    return 1.4826 * mad / math.sqrt(6.0)


def significant_drop(elongation_mm: np.ndarray, force_N: np.ndarray
                     ) -> tuple[int, int, float] | None:
    """The largest fall of a positive force along increasing elongation that exceeds the
    curve's noise: (index of the force peak before it, index of the lowest force after that
    peak, the noise SD in N), or None.

    The force is followed along the samples where elongation increases; a fall is measured
    from the running maximum of that loading run, and counts only when it exceeds
    ``max(DROP_NOISE_FACTOR · noise_sd(force), DROP_RELATIVE_FLOOR · max |force|)``.
    """
    x = np.asarray(elongation_mm, float)
    F = np.asarray(force_N, float)
    if F.size < 2:
        return None
    loading = np.concatenate([[True], np.diff(x) > 0]) & (F > 0)
    if not np.any(loading):
        return None
    sigma = noise_sd(F[loading])
    floor = max(DROP_NOISE_FACTOR * sigma,
                DROP_RELATIVE_FLOOR * float(np.max(np.abs(F))), 1e-12)
    # the running maximum restarts with every loading run (after a hold or an unloading,
    # where the force may relax, a reload starting lower is no fall along elongation)
    run = np.cumsum(~loading)
    span = float(np.ptp(F[loading])) if np.any(loading) else 0.0
    shift = run * (2.0 * span + 1.0)
    Fl = np.where(loading, F + shift, -np.inf)
    peak = np.maximum.accumulate(Fl)
    depth = np.zeros(F.size)
    depth[loading] = peak[loading] - Fl[loading]
    i = int(np.argmax(depth))
    if not depth[i] > floor:
        return None
    j = int(np.flatnonzero(Fl[: i + 1] == peak[i])[0])
    return j, i, sigma


__all__ = ["DROP_NOISE_FACTOR", "DROP_RELATIVE_FLOOR", "noise_sd", "significant_drop"]
