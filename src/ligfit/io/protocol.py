"""Which loading protocol a record follows, from its history alone.

:func:`detect_protocol` tells apart, on the arrays of one record (tension positive):

``ramp``
    one loading ramp (to failure, or stopped): at most one force peak.
``preconditioning+ramp``
    load–unload cycles of small amplitude, then a ramp beyond them: the last
    force peak exceeds the earlier ones by more than ``ramp_ratio``.
``cyclic``
    repeated load–unload cycles at about constant amplitude (force-controlled
    cyclic or fatigue records): several force peaks, none far above the others.
``relaxation``
    a ramp, then elongation held (within ``hold_tolerance`` of its range) for at
    least ``hold_fraction`` of the ramp's duration while force decays by more than
    ``decay_fraction`` yet stays above ``failure_fraction`` of the peak (a failure
    drops it below).

Cycles are found in the elongation history: maxima of elongation with
topographic prominence (``scipy.signal.find_peaks``) of at least ``prominence`` ×
its range, i.e. the actuator reverses and unloads after them, so noise does not
count and a failure in stages (force drops and rises again while elongation
keeps growing) stays a ramp.  The force at each cycle top decides between
preconditioning (the last top far above the others) and cyclic (similar tops).
The functions are pure: arrays in, a frozen result out.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

KINDS = ("ramp", "preconditioning+ramp", "cyclic", "relaxation")
#: Protocols whose record is not a failure test: no failure properties are claimed.
NOT_FAILURE = ("cyclic", "relaxation")


@dataclass(frozen=True)
class Protocol:
    """The detected protocol of a record.

    Attributes
    ----------
    kind : str
        One of :data:`KINDS`.
    reason : str
        What in the history decided it (in words, for messages).
    peaks : tuple of int
        Sample indices of the force peaks (load–unload cycles) found.
    """

    kind: str
    reason: str
    peaks: tuple[int, ...] = ()

    @property
    def is_failure_test(self) -> bool:
        """False for relaxation and cyclic records."""
        return self.kind not in NOT_FAILURE


def cycle_tops(elongation_mm: np.ndarray, prominence: float = 0.05) -> np.ndarray:
    """Indices of elongation maxima after which the actuator reverses (load-unload tops).

    A maximum counts when its prominence is at least ``prominence`` × the range of
    elongation; the end of the record counts as a top when elongation rose to it.
    """
    x = np.nan_to_num(np.asarray(elongation_mm, dtype=float), nan=-np.inf)
    finite = x[np.isfinite(x)]
    span = float(finite.max() - finite.min()) if finite.size else 0.0
    if not span > 0:
        return np.zeros(0, int)
    p = prominence * span
    # Fast exact answer without scipy.signal (whose import pulls in scipy.stats: 0.4 s): a
    # maximum that is not the highest point is separated from higher ground by a descent
    # smaller than its prominence, so when no descent in the record reaches p (largest
    # drop below the running maximum < p), only the highest point can count, and a single
    # highest sample is a top (the padding below makes its prominence infinite).
    with np.errstate(invalid="ignore"):  # a missing sample (-inf here): NaN, no fast answer
        below = np.maximum.accumulate(x)
        np.subtract(below, x, out=below)  # in place: one record-sized temporary
        drawdown = float(np.max(below))
        del below
    top = int(np.argmax(x))
    if drawdown < p and np.count_nonzero(x == x[top]) == 1:
        return np.array([top])
    from scipy.signal import find_peaks

    padded = np.concatenate([[-np.inf], x, [-np.inf]])
    peaks, _ = find_peaks(padded, prominence=p)
    return (peaks - 1).astype(int)


def detect_protocol(time_s: np.ndarray | None, elongation_mm: np.ndarray, force_N: np.ndarray,
                    *, prominence: float = 0.05, ramp_ratio: float = 1.3,
                    hold_tolerance: float = 0.02, hold_fraction: float = 0.2,
                    decay_fraction: float = 0.05, failure_fraction: float = 0.3) -> Protocol:
    """Detect the loading protocol of one record (see the module docstring).

    Parameters
    ----------
    time_s : array_like or None
        Test time (s); without it, sample numbers stand for time.
    elongation_mm, force_N : array_like
        The record, tension positive (mm, N).
    prominence, ramp_ratio, hold_tolerance, hold_fraction, decay_fraction, failure_fraction
        Thresholds, as fractions (see the module docstring).

    Returns
    -------
    Protocol
    """
    x = np.asarray(elongation_mm, dtype=float)
    F = np.asarray(force_N, dtype=float)
    n = len(F)
    t = np.arange(n, dtype=float) if time_s is None else np.asarray(time_s, dtype=float)
    if n < 5 or not np.nanmax(F) > 0:
        return Protocol("ramp", "too short or no positive force to tell a protocol")
    finite = x[np.isfinite(x)]
    span = float(finite.max() - finite.min()) if finite.size else 0.0
    tops = cycle_tops(x, prominence)
    if len(tops) >= 2:
        # largest force of each cycle: from the previous top to this one (last: to the end)
        starts = np.concatenate([[0], tops[:-1] + 1])
        amp = np.maximum.reduceat(np.nan_to_num(F, nan=-np.inf), starts)
        earlier = amp[:-1]
        if amp[-1] > ramp_ratio * float(np.median(earlier)):
            return Protocol("preconditioning+ramp",
                            f"{len(earlier)} load-unload cycle(s) up to "
                            f"{float(earlier.max()):.3g} N, then a ramp to "
                            f"{float(np.nanmax(F)):.3g} N", tuple(int(p) for p in tops))
        lo, hi = float(amp.min()), float(amp.max())
        return Protocol("cyclic", f"{len(tops)} load-unload cycles with peak forces "
                        f"{lo:.3g}-{hi:.3g} N", tuple(int(p) for p in tops))
    k = int(np.nanargmax(F))
    if span > 0 and k < n - 2:
        off = np.abs(x[k:] - x[k]) > hold_tolerance * span
        end = k + (int(np.argmax(off)) if off.any() else len(off))  # first sample off the hold
        hold = F[k:end]
        ramp_time = t[k] - t[0]
        hold_time = t[end - 1] - t[k]
        if (hold.size >= 5 and ramp_time > 0 and hold_time >= hold_fraction * ramp_time
                and hold[-1] < (1 - decay_fraction) * F[k]
                and hold.min() >= failure_fraction * F[k]):
            return Protocol("relaxation",
                            f"elongation held at {x[k]:.3g} mm for {hold_time:.3g} s after the "
                            f"peak while force decayed from {F[k]:.3g} to {hold[-1]:.3g} N",
                            (k,))
    return Protocol("ramp", "a single loading ramp (no unloading cycles, no hold)",
                    tuple(int(p) for p in tops))
