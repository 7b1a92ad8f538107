"""Splitting a multi-ramp record into its loading ramps (sheet ``protocol = ramps``).

A ``ramps`` record holds several loading ramps on one specimen, each up from near the
origin to a peak, back down, perhaps a rest, typically at different crosshead speeds with
the last one to failure.  :func:`split_ramps` finds them with one documented, deterministic
rule on the elongation channel:

1. **Rest band.**  A sample is *at rest* when its elongation is within ``rest_tol_mm`` of
   the record's minimum elongation.  The default comes from the record itself, not from
   its range: ``REST_SIGMAS`` (10) × its elongation noise (robust SD of the second
   differences, :func:`ligfit.io.protocol.noise_sd`), at least two steps of its resolution
   and 0.1 % of its range (noise-free records).
2. **Excursions.**  Each maximal run of consecutive samples *not* at rest is an excursion.
   An excursion whose peak rises less than ``min_peak_mm`` above the minimum (default:
   5 × ``rest_tol_mm``, i.e. 50 noise SDs) is noise and is ignored; any larger one is a
   ramp, however small beside the last one (sub-failure ramps to 4 % strain before a ramp
   to failure at 40 %).
3. **Ramp.**  Each remaining excursion is one ramp.  It starts at the last local minimum
   of elongation before it (``start``: walking back from the excursion through the rest
   band to the last sample after which elongation only rises), loads up to its largest
   elongation (``peak``) and ends at the first local minimum after it (walking on from the
   excursion to the first sample after which elongation no longer falls), or at the end
   of the record (``stop`` is one past that sample).
4. **Measured rate.**  The crosshead speed of a ramp is the least-squares slope of
   elongation against time between 10 % and 90 % of its rise (the constant-speed part of a
   machine ramp, free of the acceleration at its ends); ``strain_rate_per_s`` is that speed
   divided by the resting length (the nominal rate, as in the sheet).
5. **To failure.**  A ramp ends in failure when it never returns to rest, its force at the
   end of the record is below half of its peak force, and its elongation there is still at
   least 90 % of its peak elongation (the crosshead kept pulling while the force dropped; a
   record that simply stops during an unloading is not a failure).

Everything is vectorised: the rest mask, the run boundaries and the per-ramp peaks are
whole-array operations; only the handful of ramps found is looped over.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from ..core.errors import LigfitError
from .protocol import SERVO_RESOLUTION, noise_sd, resolution

RISE_FRACTIONS = (0.1, 0.9)
#: Half-width of the default rest band, in elongation noise SDs.
REST_SIGMAS = 10.0


@dataclass(frozen=True)
class Ramp:
    """One loading ramp of a multi-ramp record (indices into the record's arrays).

    Attributes
    ----------
    index : int
        0-based position in the record.
    start, peak, stop : int
        First sample (last rest sample before the ramp), sample of the largest elongation,
        one past the last sample (first rest sample after the ramp, or the record's length).
    crosshead_mm_per_s : float
        Measured crosshead speed (mm/s) over 10-90 % of the rise.
    strain_rate_per_s : float
        ``crosshead_mm_per_s / length_mm`` (1/s); NaN when no length was given.
    peak_elongation_mm : float
        Peak elongation above the record's minimum (mm).
    peak_force_N : float
        Largest force within the ramp (N).
    to_failure : bool
        The ramp does not return to rest, its force ends below half of its peak and its
        elongation is still near its peak (rule 5).
    """

    index: int
    start: int
    peak: int
    stop: int
    crosshead_mm_per_s: float
    strain_rate_per_s: float
    peak_elongation_mm: float
    peak_force_N: float
    to_failure: bool

    @property
    def loading(self) -> slice:
        """Samples from the ramp's start to its peak, inclusive."""
        return slice(self.start, self.peak + 1)

    @property
    def samples(self) -> slice:
        """All samples of the ramp, loading and unloading."""
        return slice(self.start, self.stop)

    def to_dict(self) -> dict[str, Any]:
        return {"ramp": self.index, "start": self.start, "peak": self.peak, "stop": self.stop,
                "crosshead_mm_per_s": self.crosshead_mm_per_s,
                "strain_rate_per_s": self.strain_rate_per_s,
                "peak_elongation_mm": self.peak_elongation_mm,
                "peak_force_N": self.peak_force_N, "to_failure": self.to_failure}


def split_ramps(time_s: Any, elongation_mm: Any, force_N: Any, *,
                length_mm: float | None = None, rest_tol_mm: float | None = None,
                min_peak_mm: float | None = None, name: str = "record") -> list[Ramp]:
    """Split a multi-ramp record into loading ramps by the rule of this module's docstring.

    Parameters
    ----------
    time_s, elongation_mm, force_N : array_like
        The record (s, mm, N), time strictly increasing.
    length_mm : float, optional
        Resting length L0 (mm), for each ramp's nominal ``strain_rate_per_s``.
    rest_tol_mm : float, optional
        Half-width of the rest band above the minimum elongation (mm); default from the
        record's noise and resolution (rule 1).
    min_peak_mm : float, optional
        Smallest peak elongation above the minimum that counts as a ramp (mm); default
        5 × ``rest_tol_mm``.
    name : str
        Used in messages.

    Returns
    -------
    list of Ramp
        In time order.

    Raises
    ------
    LigfitError
        Arrays of different length, non-increasing time, or no ramp found.
    """
    t = np.asarray(time_s, float)
    x = np.asarray(elongation_mm, float)
    F = np.asarray(force_N, float)
    if not (t.shape == x.shape == F.shape) or t.ndim != 1:
        raise LigfitError(f"{name}: time, elongation and force must be 1-D arrays of one "
                          f"length; found {t.shape}, {x.shape}, {F.shape}")
    if len(t) < 3:
        raise LigfitError(f"{name}: a multi-ramp record needs at least 3 samples")
    if np.any(np.diff(t) <= 0):
        raise LigfitError(f"{name}: time must increase strictly to split ramps; found repeated "
                          "or decreasing time samples; sort or resample the record")
    x0 = float(x.min())
    span = float(x.max()) - x0
    if not span > 0:
        raise LigfitError(f"{name}: the elongation never changes; no ramp to find")
    if rest_tol_mm is None:
        tol = max(REST_SIGMAS * noise_sd(x), 2.0 * resolution(x), SERVO_RESOLUTION * span)
    else:
        tol = float(rest_tol_mm)
    min_peak = 5.0 * tol if min_peak_mm is None else float(min_peak_mm)
    if not 0 < tol < min_peak:
        raise LigfitError(f"{name}: need 0 < rest_tol_mm < min_peak_mm; found {tol:g}, "
                          f"{min_peak:g}")
    moving = (x - x0) > tol
    edges = np.diff(moving.astype(np.int8))
    starts = np.flatnonzero(edges == 1) + 1  # first moving sample of each excursion
    ends = np.flatnonzero(edges == -1) + 1  # first rest sample after each excursion
    if moving[0]:
        starts = np.concatenate([[0], starts])
    if moving[-1]:
        ends = np.concatenate([ends, [len(x)]])
    if starts.size == 0:
        raise LigfitError(f"{name}: no ramp rises more than {tol:g} mm above the minimum "
                          "elongation; is this a multi-ramp record?")
    peak_x = np.maximum.reduceat(x, starts) - x0
    # argmax within each excursion: the first index where x equals the excursion's maximum
    marker = np.zeros(len(x), np.int64)
    marker[starts] = 1
    run_id = np.cumsum(marker) - 1
    at_max = moving & (x - x0 == peak_x[np.maximum(run_id, 0)])
    idx = np.flatnonzero(at_max)  # sorted, so np.unique's first occurrence is the first max
    runs, first = np.unique(run_id[idx], return_index=True)
    first_max = np.full(starts.size, -1)
    first_max[runs] = idx[first]
    keep = peak_x >= min_peak
    dx = np.diff(x)
    not_rising = np.flatnonzero(dx <= 0)  # j: x[j + 1] <= x[j]
    not_falling = np.flatnonzero(dx >= 0)
    # start: one past the last non-rising step before the excursion's first moving sample
    k0 = np.searchsorted(not_rising, starts - 1, side="left") - 1
    start_idx = np.where(k0 >= 0, not_rising[np.maximum(k0, 0)] + 1, 0)
    start_idx = np.minimum(start_idx, np.maximum(starts - 1, 0))
    # stop: the first non-falling step at or after the excursion's first rest sample
    k1 = np.searchsorted(not_falling, ends - 1, side="left")
    last = np.where(k1 < not_falling.size, not_falling[np.minimum(k1, not_falling.size - 1)],
                    len(x) - 1)
    stop_idx = np.where(ends >= len(x), len(x), last + 1)
    ramps: list[Ramp] = []
    for s0, e, p, px in zip(start_idx[keep], stop_idx[keep], first_max[keep], peak_x[keep],
                            strict=True):
        s0, e, p = int(s0), int(e), int(p)
        rise = x[s0:p + 1] - x[s0]
        lo, hi = RISE_FRACTIONS
        sel = (rise >= lo * rise[-1]) & (rise <= hi * rise[-1])
        if sel.sum() >= 2:
            tt, xx = t[s0:p + 1][sel], x[s0:p + 1][sel]
            v = float(np.polyfit(tt - tt.mean(), xx, 1)[0])
        else:
            v = float((x[p] - x[s0]) / (t[p] - t[s0])) if p > s0 else float("nan")
        Fpk = float(F[s0:e].max())
        failed = bool(e == len(x) and F[-1] < 0.5 * Fpk and x[-1] - x0 >= 0.9 * px)
        ramps.append(Ramp(index=len(ramps), start=s0, peak=int(p), stop=int(e),
                          crosshead_mm_per_s=v,
                          strain_rate_per_s=v / length_mm if length_mm else float("nan"),
                          peak_elongation_mm=float(px), peak_force_N=Fpk, to_failure=failed))
    if not ramps:
        raise LigfitError(f"{name}: no ramp reaches {min_peak:g} mm above the minimum "
                          "elongation; lower min_peak_mm")
    return ramps


#: The protocols of a record (as :data:`ligfit.io.protocol.PROTOCOL_NAMES`; not imported
#: from there: ligfit.io imports this module).
PROTOCOL_NAMES = ("failure", "subfailure", "load-unload", "cyclic", "ramps", "relaxation",
                  "creep")
#: Protocols whose record is a failure test (failure properties reported).
FAILURE_PROTOCOLS = ("failure", "ramps")
#: Sheet values read as another protocol name.
PROTOCOL_ALIASES = {"ramp": "failure", "load-unload": "load-unload", "loadunload": "load-unload",
                    "load_unload": "load-unload", "sub-failure": "subfailure"}
#: Declared and detected protocols that are not a disagreement: a multi-ramp record looks
#: like cycles to the detector, one load-unload cycle is the first of a cyclic test.
COMPATIBLE = {("ramps", "cyclic"), ("ramps", "load-unload"), ("ramps", "failure"),
              ("ramps", "subfailure"), ("cyclic", "load-unload"), ("load-unload", "cyclic")}


@dataclass(frozen=True)
class RecordProtocol:
    """The protocol of one record, decided once (:func:`record_protocol`).

    Attributes
    ----------
    name : str
        One of :data:`ligfit.io.protocol.PROTOCOL_NAMES`.
    source : str
        ``sheet`` (the sheet's ``protocol`` column) or ``detected`` (from the history).
    detected : str
        The protocol detected from the history ('' when the record was not judged).
    reason : str
        What in the history the detector saw.
    """

    name: str
    source: str
    detected: str
    reason: str

    @property
    def failure_test(self) -> bool:
        """Failure properties are reported (``failure``, ``ramps``)."""
        return self.name in FAILURE_PROTOCOLS

    @property
    def fit_kind(self) -> str:
        """How the fit reads the record: ``ramps`` (one curve per ramp), ``relaxation``
        (the whole history) or ``ramp`` (the loading part up to the peak or failure)."""
        return self.name if self.name in ("ramps", "relaxation") else "ramp"

    @property
    def evidence(self) -> str:
        """``sheet``, or ``detected: <what in the history decided it>`` (the
        ``protocol_source`` column of ``properties.csv``)."""
        if self.source == "sheet":
            return "sheet" + (f" (detected as {self.detected}: {self.reason})"
                              if self.disagrees else "")
        return f"detected: {self.reason}"

    @property
    def disagrees(self) -> bool:
        """The sheet declares a protocol the history does not look like."""
        return (self.source == "sheet" and bool(self.detected) and self.detected != self.name
                and (self.name, self.detected) not in COMPATIBLE)

    def words(self) -> str:
        """'protocol subfailure (detected: ...)' for figures and checks."""
        how = (f"detected: {self.reason}" if self.source == "detected"
               else "declared in the sheet" + (f"; detected as {self.detected}"
                                               if self.disagrees else ""))
        return f"protocol {self.name} ({how})"


def canonical_protocol(text: str) -> str:
    """A sheet's protocol cell as a protocol name ('' when empty; unknown names kept)."""
    p = str(text or "").strip().lower()
    return PROTOCOL_ALIASES.get(p, p)


def declared_protocol(specimen: Any) -> str:
    """The sheet's ``protocol`` cell of a specimen as written (stripped; '' when none)."""
    return str(dict(getattr(specimen, "metadata", {}) or {}).get("protocol", "") or "").strip()


def record_protocol(specimen: Any) -> RecordProtocol:
    """The one protocol of a specimen's record: the sheet's ``protocol`` column when given,
    else the one detected from the history (:func:`ligfit.io.protocol.detect_protocol`).

    Raises
    ------
    LigfitError
        A declared protocol that is not one of :data:`PROTOCOL_NAMES`.
    """
    detected = getattr(getattr(specimen, "curve", None), "protocol", None)
    dname = detected.name if detected is not None else ""
    reason = detected.reason if detected is not None else "no history judged"
    p = canonical_protocol(declared_protocol(specimen))
    if p:
        if p not in PROTOCOL_NAMES:
            raise LigfitError(f"specimen {getattr(specimen, 'id', '?')}: protocol '{p}' is "
                              f"not known; use one of {', '.join(PROTOCOL_NAMES)}")
        return RecordProtocol(p, "sheet", dname, reason)
    return RecordProtocol(dname or "failure", "detected", dname, reason)


def protocol_of(specimen: Any) -> str:
    """How analysis and fitting read a specimen's record: ``ramp``, ``ramps`` or
    ``relaxation`` (:attr:`RecordProtocol.fit_kind` of :func:`record_protocol`)."""
    return record_protocol(specimen).fit_kind


def is_failure_test(specimen: Any) -> bool:
    """Whether failure properties are claimed: the record's protocol (declared, else
    detected) is ``failure`` or ``ramps``."""
    return record_protocol(specimen).failure_test


def specimen_ramps(specimen: Any) -> list[Ramp]:
    """:func:`split_ramps` of a ``ramps`` specimen's record (needs a time column)."""
    c = specimen.curve
    if c.time_s is None:
        raise LigfitError(f"{c.source} (specimen {specimen.id}): a 'ramps' record needs a "
                          "time column to split and to give each ramp its rate; export time")
    return split_ramps(c.time_s, c.elongation_mm, c.force_N, length_mm=specimen.length_mm,
                       name=f"{c.source} (specimen {specimen.id})")
