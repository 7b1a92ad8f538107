"""Which loading protocol a record follows, from its history alone.

:func:`detect_protocol` tells apart, on the arrays of one record (tension positive), the
protocols of the sheet's ``protocol`` column (ligfit/docs/file-formats.md):

``failure``
    one loading ramp to failure: the force ends more than ``end_tolerance`` (5 %) below
    its maximum.
``subfailure``
    one loading ramp stopped before failure: no drop, the force at the end of the record
    is within ``end_tolerance`` of its maximum.
``load-unload``
    one loading ramp, then any return of elongation towards its start (by more than
    ``prominence`` × its range) while the specimen still carried load at the turnaround
    (the force at the largest elongation is at least half the maximum force; a record
    whose crosshead returns after a rupture is a ``failure``).  One cycle is enough.
``preconditioning+ramp``
    load–unload cycles of small amplitude, then a ramp beyond them: the last force peak
    exceeds the earlier ones by more than ``ramp_ratio``.  Its protocol
    (:attr:`Protocol.name`) is ``failure`` or ``subfailure``, from the end of the record.
``cyclic``
    repeated load–unload cycles at about constant amplitude (force-controlled cyclic or
    fatigue records): several force peaks, none far above the others.
``relaxation``
    a ramp, then elongation held (within ``hold_tolerance`` of its range) for at least
    ``hold_fraction`` of the ramp's duration while force decays by more than
    ``decay_fraction`` yet stays above ``failure_fraction`` of the peak (a failure drops it
    below).
``creep``
    a ramp, then force held within ``hold_tolerance`` of its maximum for at least
    ``creep_fraction`` (1) × the ramp's duration while elongation keeps growing by more
    than ``decay_fraction`` of the elongation reached.

The rules are tried in the order cycles, relaxation, creep, load–unload, then
failure/subfailure.  Cycles are found in the elongation history: maxima of elongation with
topographic prominence (``scipy.signal.find_peaks``) of at least ``prominence`` × its
range, i.e. the actuator reverses and unloads after them, so noise does not count and a
failure in stages (force drops and rises again while elongation keeps growing) stays a
ramp.  The force at each cycle top decides between preconditioning (the last top far above
the others) and cyclic (similar tops).  The functions are pure: arrays in, a frozen result
out.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

KINDS = ("failure", "subfailure", "load-unload", "preconditioning+ramp", "cyclic",
         "relaxation", "creep")
#: The protocols a record can have (the sheet's ``protocol`` column; ``ramp`` is read as
#: ``failure``): :attr:`Protocol.name` is one of them.
PROTOCOL_NAMES = ("failure", "subfailure", "load-unload", "cyclic", "ramps", "relaxation",
                  "creep")
#: Protocols whose record is a failure test: failure properties are reported.
FAILURE_PROTOCOLS = ("failure", "ramps")


@dataclass(frozen=True)
class Protocol:
    """The detected protocol of a record.

    Attributes
    ----------
    kind : str
        One of :data:`KINDS` (what the history looks like).
    reason : str
        What in the history decided it (in words, for messages).
    peaks : tuple of int
        Sample indices of the force peaks (load–unload cycles) found.
    final : str
        For ``preconditioning+ramp``: the protocol of its final ramp (``failure`` or
        ``subfailure``); else empty.
    """

    kind: str
    reason: str
    peaks: tuple[int, ...] = ()
    final: str = ""

    @property
    def name(self) -> str:
        """The protocol (one of :data:`PROTOCOL_NAMES`): ``kind``, with a preconditioned
        ramp named by its final ramp and the old name ``ramp`` read as ``failure``."""
        if self.kind == "preconditioning+ramp":
            return self.final or "failure"
        return "failure" if self.kind == "ramp" else self.kind

    @property
    def is_failure_test(self) -> bool:
        """True only for a ramp to failure (failure properties are reported)."""
        return self.name in FAILURE_PROTOCOLS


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


def _ramp_end(F: np.ndarray, end_tolerance: float) -> tuple[str, str]:
    """``failure`` or ``subfailure`` for a single ramp, from the force at its end."""
    Fmax = float(np.nanmax(F))
    Fend = float(F[np.isfinite(F)][-1])
    if Fend >= (1.0 - end_tolerance) * Fmax:
        return "subfailure", (f"no drop: the force at the end of the record ({Fend:.4g} N) is "
                              f"within {end_tolerance:.0%} of its maximum ({Fmax:.4g} N), so the "
                              "test stopped before failure; if the export was cut at the "
                              "rupture, declare protocol = failure in the sheet")
    return "failure", (f"a single loading ramp to {Fmax:.4g} N, ending at {Fend:.4g} N "
                       f"({Fend / Fmax:.0%} of the peak; no unloading, no hold)")


def _cycles(F: np.ndarray, tops: np.ndarray, ramp_ratio: float, end_tolerance: float
            ) -> Protocol:
    """A record with two or more elongation maxima: cyclic, or preconditioning cycles and
    then a ramp whose force exceeds ``ramp_ratio`` times the cycles' median peak (N)."""
    # largest force of each cycle: from the previous top to this one (last: to the end)
    starts = np.concatenate([[0], tops[:-1] + 1])
    amp = np.maximum.reduceat(np.nan_to_num(F, nan=-np.inf), starts)
    earlier = amp[:-1]
    if amp[-1] > ramp_ratio * float(np.median(earlier)):
        final, why = _ramp_end(F, end_tolerance)
        return Protocol("preconditioning+ramp",
                        f"{len(earlier)} load-unload cycle(s) up to "
                        f"{float(earlier.max()):.3g} N, then a ramp to "
                        f"{float(np.nanmax(F)):.3g} N ({final}: {why})",
                        tuple(int(p) for p in tops), final=final)
    lo, hi = float(amp.min()), float(amp.max())
    return Protocol("cyclic", f"{len(tops)} load-unload cycles with peak forces "
                    f"{lo:.3g}-{hi:.3g} N", tuple(int(p) for p in tops))


def _relaxation(x: np.ndarray, F: np.ndarray, t: np.ndarray, k: int, span: float,
                hold_tolerance: float, hold_fraction: float, decay_fraction: float,
                failure_fraction: float) -> Protocol | None:
    """Relaxation: elongation (mm) held after the peak force (sample ``k``) for at least
    ``hold_fraction`` of the ramp time (s) while force decays, without failing; else None."""
    Fk = float(F[k])
    off = np.abs(x[k:] - x[k]) > hold_tolerance * span
    end = k + (int(np.argmax(off)) if off.any() else len(off))  # first sample off the hold
    hold = F[k:end]
    ramp_time = t[k] - t[0]
    hold_time = t[end - 1] - t[k]
    if (hold.size >= 5 and ramp_time > 0 and hold_time >= hold_fraction * ramp_time
            and hold[-1] < (1 - decay_fraction) * Fk
            and hold.min() >= failure_fraction * Fk):
        return Protocol("relaxation",
                        f"elongation held at {x[k]:.3g} mm for {hold_time:.3g} s after the "
                        f"peak while force decayed from {Fk:.3g} to {hold[-1]:.3g} N",
                        (k,))
    return None


def _creep(x: np.ndarray, F: np.ndarray, t: np.ndarray, k: int, hold_tolerance: float,
           decay_fraction: float, creep_fraction: float) -> Protocol | None:
    """Creep: the force (N) held near its maximum (sample ``k``) for at least
    ``creep_fraction`` of the ramp time (s) while elongation (mm) grows; else None."""
    Fk = float(F[k])
    n = len(F)
    k0 = int(np.argmax(F >= (1 - hold_tolerance) * Fk))
    low = np.flatnonzero(F[k0:] < (1 - hold_tolerance) * Fk)
    e = k0 + (int(low[0]) if low.size else n - k0)  # one past the held run
    held_time = t[e - 1] - t[k0]
    ramp_time = t[k0] - t[0]
    grown = float(x[e - 1] - x[k0])
    reach = float(x[k0] - np.nanmin(x[: k0 + 1]))
    if (e - k0 >= 5 and ramp_time > 0 and held_time >= creep_fraction * ramp_time
            and reach > 0 and grown > decay_fraction * reach):
        return Protocol("creep", f"force held at {Fk:.3g} N (within {hold_tolerance:.0%}) "
                        f"for {held_time:.3g} s while elongation grew by {grown:.3g} mm",
                        (k0,))
    return None


def _load_unload(x: np.ndarray, F: np.ndarray, Fk: float, span: float, prominence: float
                 ) -> Protocol | None:
    """Load-unload: elongation (mm) returns by more than ``prominence`` of its range after
    its maximum while the specimen still carried at least half the peak force ``Fk`` (N)
    at the turnaround; else None."""
    top = int(np.nanargmax(x))
    back = float(x[top] - np.nanmin(x[top:]))
    if back > prominence * span and F[top] >= 0.5 * Fk:
        return Protocol("load-unload",
                        f"loaded to {x[top]:.4g} mm ({float(F[top]):.4g} N), then "
                        f"elongation returned by {back:.4g} mm ({back / span:.0%} of its "
                        "range) while the specimen still carried load at the turnaround",
                        (top,))
    return None


def detect_protocol(time_s: np.ndarray | None, elongation_mm: np.ndarray, force_N: np.ndarray,
                    *, prominence: float = 0.05, ramp_ratio: float = 1.3,
                    hold_tolerance: float = 0.02, hold_fraction: float = 0.2,
                    decay_fraction: float = 0.05, failure_fraction: float = 0.3,
                    end_tolerance: float = 0.05, creep_fraction: float = 1.0) -> Protocol:
    """Detect the loading protocol of one record (see the module docstring).

    Parameters
    ----------
    time_s : array_like or None
        Test time (s); without it, sample numbers stand for time.
    elongation_mm, force_N : array_like
        The record, tension positive (mm, N).
    prominence, ramp_ratio, hold_tolerance, hold_fraction, decay_fraction, failure_fraction,
    end_tolerance, creep_fraction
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
        return Protocol("failure", "too short or no positive force to tell a protocol")
    finite = x[np.isfinite(x)]
    span = float(finite.max() - finite.min()) if finite.size else 0.0
    tops = cycle_tops(x, prominence)
    if len(tops) >= 2:
        return _cycles(F, tops, ramp_ratio, end_tolerance)
    k = int(np.nanargmax(F))
    held: Protocol | None = None
    if span > 0 and k < n - 2:
        held = _relaxation(x, F, t, k, span, hold_tolerance, hold_fraction, decay_fraction,
                           failure_fraction) or _creep(x, F, t, k, hold_tolerance,
                                                       decay_fraction, creep_fraction)
    if held is None and span > 0:
        held = _load_unload(x, F, float(F[k]), span, prominence)
    if held is not None:
        return held
    kind, why = _ramp_end(F, end_tolerance)
    return Protocol(kind, why, tuple(int(p) for p in tops))
