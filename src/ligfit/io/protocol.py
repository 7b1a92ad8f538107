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
    one loading ramp, then any return of elongation towards its start (by more than the
    reversal threshold below) while the specimen still carried load at the turnaround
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
    a ramp, then elongation held (within ``hold_tolerance`` of its range, or the
    reversal threshold when larger, and moving by less than ``HOLD_SPEED_FRACTION`` (a
    tenth) of what the ramp's speed would cover meanwhile: a yield drop while the
    crosshead keeps pulling is no hold) for at least ``hold_fraction`` of the ramp's duration
    while force decays by more than the force noise, whatever the size of the decay, and
    never falls to the unloaded level (the force before the ramp, within the noise): a
    rupture unloads the specimen, relaxation does not.
``creep``
    a ramp, then force held within ``hold_tolerance`` of its maximum for at least
    ``creep_fraction`` (1) × the ramp's duration while elongation keeps growing by more
    than ``decay_fraction`` of the elongation reached.

The rules are tried in the order cycles, relaxation, creep, load–unload, then
failure/subfailure.  Cycles are found in the elongation history: maxima of elongation with
topographic prominence (``scipy.signal.find_peaks``) of at least the *reversal threshold*
(:func:`reversal_threshold`): ``REVERSAL_SIGMAS`` (8) × the record's own elongation noise
(robust SD of its second differences, :func:`noise_sd`), at least two steps of its
resolution (the smallest step it records) and at least 0.1 % of its range (the servo
resolution of any testing machine, for noise-free records).  So a dip within the noise is
no unload, and a small real cycle (a sub-failure ramp to 4 % before a ramp to 40 %) is
one however small beside the last ramp; a failure in stages (force drops and rises again
while elongation keeps growing) stays a ramp.  Every decision keeps its evidence in
:attr:`Protocol.reason`; a decision within a factor of two of its threshold is *ambiguous*
(:attr:`Protocol.candidates`), and the reader warns, naming the candidates and the sheet's
``protocol`` column that settles it.  The force at each cycle top decides between
preconditioning (the last top far above the others) and cyclic (similar tops).  The
functions are pure: arrays in, a frozen result out.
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


#: Multiples of the elongation noise a reversal must exceed to count as an unload.
REVERSAL_SIGMAS = 8.0
#: Multiples of the force noise: a decay must exceed it, a rupture falls within it of the
#: unloaded level.
FORCE_SIGMAS = 5.0
#: Smallest return of an unload, as a fraction of the rise it ends: a hold's drift (the
#: crosshead settling by 2 % of the stretch, a dip of 0.001 %) returns a sliver of it.
RETURN_FRACTION = 0.1
#: A hold moves by less than this fraction of what the ramp's mean speed covers in its time.
HOLD_SPEED_FRACTION = 0.1
#: Smallest reversal that counts, as a fraction of the elongation range: the servo
#: resolution of a testing machine; decides only for noise-free (synthetic) records.
SERVO_RESOLUTION = 1e-3


def noise_sd(values: np.ndarray) -> float:
    """Robust SD (same unit) of the sample-to-sample noise of a record.

    From the second differences, which remove any ramp or hold: for white noise of SD σ
    they have SD √6 σ, and their median absolute deviation (× 1.4826) ignores the few
    corners of the history.  0 for a noise-free record.
    """
    a = np.asarray(values, dtype=float)
    a = a[np.isfinite(a)]
    if a.size < 5:
        return 0.0
    d2 = np.diff(a, 2)
    return float(1.4826 * np.median(np.abs(d2 - np.median(d2))) / np.sqrt(6.0))


def resolution(values: np.ndarray) -> float:
    """The smallest non-zero step between consecutive samples (the record's resolution:
    the last digit written or the encoder's count; tiny for a continuous noisy record)."""
    a = np.asarray(values, dtype=float)
    d = np.abs(np.diff(a[np.isfinite(a)]))
    d = d[d > 0]
    return float(d.min()) if d.size else 0.0


def reversal_threshold(elongation_mm: np.ndarray) -> tuple[float, str]:
    """The smallest return of elongation (mm) that is an unload, and its evidence in words:
    the largest of :data:`REVERSAL_SIGMAS` × the noise, two resolution steps and
    :data:`SERVO_RESOLUTION` × the range."""
    x = np.asarray(elongation_mm, dtype=float)
    finite = x[np.isfinite(x)]
    span = float(finite.max() - finite.min()) if finite.size else 0.0
    sd, q = noise_sd(finite), resolution(finite)
    parts = {"noise": REVERSAL_SIGMAS * sd, "resolution": 2.0 * q,
             "servo": SERVO_RESOLUTION * span}
    thr = max(parts.values())
    which = max(parts, key=lambda k: parts[k])
    words = {"noise": f"{REVERSAL_SIGMAS:g} x its noise SD {sd:.2g} mm",
             "resolution": f"2 x its resolution {q:.2g} mm",
             "servo": f"{SERVO_RESOLUTION:.1%} of its range {span:.4g} mm (noise-free record)"}
    return thr, f"{thr:.2g} mm = {words[which]}"


@dataclass(frozen=True)
class Protocol:
    """The detected protocol of a record.

    Attributes
    ----------
    kind : str
        One of :data:`KINDS` (what the history looks like).
    reason : str
        What in the history decided it, with the noise it was compared with (in words,
        for ``ligfit inspect``, the QA title and ``properties.csv``).
    peaks : tuple of int
        Sample indices of the force peaks (load–unload cycles) found.
    final : str
        For ``preconditioning+ramp``: the protocol of its final ramp (``failure`` or
        ``subfailure``); else empty.
    candidates : tuple of str
        For an ambiguous record (the evidence within a factor of two of a threshold): the
        protocols it could be, the detected one first; else empty.
    brief : str
        The deciding evidence in a few words (for the QA figure's title).
    """

    kind: str
    reason: str
    peaks: tuple[int, ...] = ()
    final: str = ""
    candidates: tuple[str, ...] = ()
    brief: str = ""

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

    @property
    def ambiguous(self) -> str:
        """'' when the evidence is clear; else a warning naming the candidates and the
        sheet column that settles it."""
        if len(self.candidates) < 2:
            return ""
        return (f"protocol ambiguous: {' or '.join(self.candidates)} ({self.reason}); "
                f"'{self.name}' is used; declare the protocol in the sheet's protocol column "
                f"(protocol = {' or '.join(self.candidates)})")


def cycle_tops(elongation_mm: np.ndarray, prominence: float | None = None) -> np.ndarray:
    """Indices of elongation maxima after which the actuator reverses (load-unload tops).

    By default a maximum counts when it is an unload (:func:`unload_tops`: its return
    exceeds the record's reversal threshold and a tenth of the rise it ends).  With
    ``prominence`` (a fraction), a maximum counts when its topographic prominence is at
    least ``prominence`` × the range of elongation.  The end of the record counts as a top
    when elongation rose to it.
    """
    x = np.nan_to_num(np.asarray(elongation_mm, dtype=float), nan=-np.inf)
    finite = x[np.isfinite(x)]
    span = float(finite.max() - finite.min()) if finite.size else 0.0
    if not span > 0:
        return np.zeros(0, int)
    if prominence is not None:
        return _prominent(x, prominence * span)
    return unload_tops(x, reversal_threshold(finite)[0])


def _prominent(x: np.ndarray, p: float) -> np.ndarray:
    """Maxima of ``x`` (-inf for missing samples) with prominence of at least ``p``."""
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


def unload_tops(x: np.ndarray, thr: float) -> np.ndarray:
    """The maxima of elongation ``x`` (mm; -inf for missing samples) that are unloads.

    A maximum is an unload when elongation returns after it by more than ``thr`` (mm,
    :func:`reversal_threshold`) and by at least :data:`RETURN_FRACTION` of the rise that
    led to it (a hold that drifts or dips by a sliver of its stretch is no unload, however
    long it lasts).  The highest maximum (the last one when tied) always counts: the top
    of the main ramp.
    """
    peaks = _prominent(x, thr)
    if peaks.size <= 1:
        return peaks
    from scipy.signal import peak_prominences

    padded = np.concatenate([[-np.inf], x, [-np.inf]])
    _, left, right = peak_prominences(padded, peaks + 1)
    n = len(x)
    finite = np.where(np.isfinite(x), x, np.inf)
    rest = np.minimum.accumulate(finite[::-1])[::-1]  # lowest elongation from i to the end
    start = np.minimum.accumulate(finite)  # lowest elongation up to i
    base_r = np.where(right == n + 1, rest[peaks], padded[right])
    base_l = np.where(left == 0, start[peaks], padded[left])
    back, rise = x[peaks] - base_r, x[peaks] - base_l
    main = n - 1 - int(np.argmax(x[::-1]))  # the highest maximum (the last, when tied)
    keep = ((back > thr) & (back >= RETURN_FRACTION * rise)) | (peaks == main)
    return peaks[keep].astype(int)


def _ends_at(F: np.ndarray) -> str:
    """'ends at 20 % of its peak' (the brief evidence of a single ramp)."""
    Fmax = float(np.nanmax(F))
    return f"ends at {float(F[np.isfinite(F)][-1]) / Fmax:.0%} of its peak"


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


def _cycles(F: np.ndarray, tops: np.ndarray, ramp_ratio: float, end_tolerance: float,
            why_thr: str) -> Protocol:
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
                        f"{float(earlier.max()):.3g} N (each returning by more than "
                        f"{why_thr}), then a ramp to {float(np.nanmax(F)):.3g} N "
                        f"({final}: {why})",
                        tuple(int(p) for p in tops), final=final,
                        brief=f"{len(earlier)} cycle(s), then a ramp")
    lo, hi = float(amp.min()), float(amp.max())
    return Protocol("cyclic", f"{len(tops)} load-unload cycles with peak forces "
                    f"{lo:.3g}-{hi:.3g} N, each returning by more than {why_thr}",
                    tuple(int(p) for p in tops),
                    brief=f"{len(tops)} cycles returning > {why_thr.split(' ')[0]} mm")


def _relaxation(x: np.ndarray, F: np.ndarray, t: np.ndarray, k: int, span: float,
                thr: float, hold_tolerance: float, hold_fraction: float, sdF: float,
                F0: float) -> Protocol | None:
    """Relaxation: elongation (mm) held after the peak force (sample ``k``) for at least
    ``hold_fraction`` of the ramp time (s) while force decays by more than its noise
    (``sdF``, N) and stays above the unloaded level ``F0`` (N); else None."""
    Fk = float(F[k])
    tol = max(hold_tolerance * span, thr)
    off = np.abs(x[k:] - x[k]) > tol
    end = k + (int(np.argmax(off)) if off.any() else len(off))  # first sample off the hold
    hold = F[k:end]
    ramp_time = t[k] - t[0]
    hold_time = t[end - 1] - t[k]
    if not (hold.size >= 5 and ramp_time > 0 and hold_time >= hold_fraction * ramp_time):
        return None
    # held, not still pulling: over the hold the elongation moves by less than a tenth of
    # what the ramp's mean speed would cover in that time (a yield drop or a necking
    # polymer keeps pulling at the ramp speed while the force falls)
    speed = abs(float(x[k] - np.nanmin(x[: k + 1]))) / ramp_time
    drift = float(np.nanmax(np.abs(x[k:end] - x[k])))
    if drift > HOLD_SPEED_FRACTION * speed * hold_time:
        return None
    decay = Fk - float(hold[-1])
    lowest = float(np.min(hold))
    if not decay > FORCE_SIGMAS * sdF:
        return None
    carried = lowest - F0  # what the specimen still carries at the lowest point
    if carried <= FORCE_SIGMAS * sdF or carried <= 0.02 * (Fk - F0):
        return None  # unloaded during the hold: a rupture, not relaxation
    reason = (f"elongation held at {x[k]:.4g} mm for {hold_time:.4g} s (within {tol:.2g} mm) "
              f"after the peak while force decayed from {Fk:.3g} to {hold[-1]:.3g} N "
              f"({decay / max(Fk - F0, 1e-300):.0%}; force noise SD {sdF:.2g} N) and never "
              f"fell to the unloaded level {F0:.3g} N")
    cands = ("relaxation", "failure") if carried < 0.1 * (Fk - F0) else ()
    return Protocol("relaxation", reason, (k,), candidates=cands,
                    brief=f"held {hold_time:.3g} s, force -{decay / max(Fk - F0, 1e-300):.0%}")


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
                        (k0,), brief=f"force held {held_time:.3g} s")
    return None


def _load_unload(x: np.ndarray, F: np.ndarray, Fk: float, span: float, thr: float,
                 why_thr: str, relative: bool = True) -> Protocol | None:
    """Load-unload: elongation (mm) returns by more than the reversal threshold ``thr``
    after its maximum while the specimen still carried at least half the peak force ``Fk``
    (N) at the turnaround; else None."""
    top = int(np.nanargmax(x))
    back = float(x[top] - np.nanmin(x[top:]))
    rise = float(x[top] - np.nanmin(x[: top + 1]))
    frac = RETURN_FRACTION if relative else 0.0
    if back > thr and back >= frac * rise and F[top] >= 0.5 * Fk:
        cands = ("load-unload", "subfailure") if back < 2 * thr else ()
        return Protocol("load-unload",
                        f"loaded to {x[top]:.4g} mm ({float(F[top]):.4g} N), then "
                        f"elongation returned by {back:.4g} mm ({back / span:.0%} of its "
                        f"range; more than {why_thr}) while the specimen still carried "
                        "load at the turnaround", (top,), candidates=cands,
                        brief=f"returned {back:.3g} mm under load")
    return None


def detect_protocol(time_s: np.ndarray | None, elongation_mm: np.ndarray, force_N: np.ndarray,
                    *, prominence: float | None = None, ramp_ratio: float = 1.3,
                    hold_tolerance: float = 0.02, hold_fraction: float = 0.2,
                    decay_fraction: float = 0.05, end_tolerance: float = 0.05,
                    creep_fraction: float = 1.0) -> Protocol:
    """Detect the loading protocol of one record (see the module docstring).

    Parameters
    ----------
    time_s : array_like or None
        Test time (s); without it, sample numbers stand for time.
    elongation_mm, force_N : array_like
        The record, tension positive (mm, N).
    prominence : float, optional
        A fixed reversal threshold as a fraction of the elongation range, instead of the
        record's noise and resolution (:func:`reversal_threshold`).
    ramp_ratio, hold_tolerance, hold_fraction, decay_fraction, end_tolerance, creep_fraction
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
    if prominence is None:
        thr, why_thr = reversal_threshold(finite)
    else:
        thr, why_thr = prominence * span, f"{prominence:.0%} of its range"
    xx = np.nan_to_num(x, nan=-np.inf)
    if span > 0:
        tops = _prominent(xx, thr) if prominence is not None else unload_tops(xx, thr)
    else:
        tops = np.zeros(0, int)
    if len(tops) >= 2:
        proto = _cycles(F, tops, ramp_ratio, end_tolerance, why_thr)
        # a cycle whose return is within twice the threshold: perhaps only a dip
        from scipy.signal import peak_prominences

        prom = peak_prominences(np.concatenate([[-np.inf], xx, [-np.inf]]), tops + 1)[0]
        if np.any(prom[:-1] < 2 * thr):
            others = ("relaxation", "failure") if proto.kind == "cyclic" else ("failure",)
            return Protocol(proto.kind, proto.reason, proto.peaks, proto.final,
                            candidates=(proto.name, *others), brief=proto.brief)
        return proto
    k = int(np.nanargmax(F))
    Fv = F[np.isfinite(F)]
    sdF = noise_sd(Fv)
    # the unloaded level: the force before elongation first rose above the threshold
    xs = np.nan_to_num(x[: k + 1], nan=-np.inf)
    moved = np.flatnonzero(xs - float(np.nanmin(x[: k + 1])) > thr)
    F0 = float(np.nanmedian(F[: max(int(moved[0]) if moved.size else 1, 1)]))
    held: Protocol | None = None
    if span > 0 and k < n - 2:
        held = _relaxation(x, F, t, k, span, thr, hold_tolerance, hold_fraction, sdF,
                           F0) or _creep(x, F, t, k, hold_tolerance, decay_fraction,
                                         creep_fraction)
    if held is None and span > 0:
        held = _load_unload(x, F, float(F[k]), span, thr, why_thr, prominence is None)
    if held is not None:
        return held
    kind, why = _ramp_end(F, end_tolerance)
    return Protocol(kind, why, tuple(int(p) for p in tops), brief=_ends_at(F))
