"""The failure point and the load-bearing zero of a recorded force-elongation curve (steps 1
and 2 of :mod:`ligfit.properties.curve_analysis`): the peak before the first drop the force never
recovers from (or a hand-set point), and the last upward crossing of the zero-force
threshold before it (signal dropouts skipped; or a hand-set zero), with the notes on both.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from ..core.errors import AnalysisError
from ..core.noise import noise_sd

if TYPE_CHECKING:  # annotations only (issue 38: the import chain)
    from ..core.settings import AnalysisSettings


class NoFailureDropWarning(UserWarning):
    """The curve has no drop after its peak; failure was taken at the maximum force."""


class ForceSpikeWarning(UserWarning):
    """A one-sample force spike was excluded from the failure point."""


def refuse_spike(F: np.ndarray, Ff: float, name: str) -> None:
    """Refuse a failure force that only a few samples reach while every other sample stays
    below a fifth of it: a spike or an overflow value in the export (1e9 N, 99999), not a
    loading curve, whose samples climb continuously through half the peak."""
    high = F >= 0.5 * Ff
    n_high = int(np.count_nonzero(high))
    if n_high >= 20:
        return
    below = max(float(np.max(F, where=~high, initial=-np.inf)), 0.0)
    if below < 0.2 * Ff:
        rows = np.flatnonzero(high) + 1
        where = f"sample {rows[0]}" if n_high == 1 else f"samples {rows[0]}-{rows[-1]}"
        raise AnalysisError(f"{name}: the peak force {Ff:.6g} N is reached by {n_high} "
                            f"sample{'s' if n_high > 1 else ''} only ({where} of the curve) while "
                            "every other "
                            f"stays below {below:.4g} N: a spike or an overflow value in the "
                            "export, not a loading curve; remove those rows (or set failure_mm "
                            "in the overrides)")


#: a sample standing more than this many noise SDs above the line through its two
#: neighbours on each side is a one-sample spike (the prediction error of that line has
#: SD sqrt(6)·σ, so the threshold is ~6 of its SDs: a false alarm once in ~10⁹ samples)
SPIKE_NOISE_FACTOR = 15.0
#: ... and more than this fraction of the peak force (no spike is named within rounding)
SPIKE_RELATIVE_FLOOR = 1e-3
#: at most this many spikes are removed from the top of one curve
MAX_SPIKES = 5


def _is_spike(F: np.ndarray, i: int, limit: float) -> bool:
    """Whether sample ``i`` is a one-sample spike: it stands more than ``limit`` (N) above
    the straight-line extrapolation of its two neighbours on the left (2·F[i−1] − F[i−2])
    and of its two neighbours on the right (2·F[i+1] − F[i+2]).  A failure peak passes the
    left test only by noise (the loading curve leads smoothly into it), a spike fails both."""
    n = F.size
    if i < 2 or i > n - 3:
        return False
    left = F[i] - (2.0 * F[i - 1] - F[i - 2])
    right = F[i] - (2.0 * F[i + 1] - F[i + 2])
    return bool(left > limit and right > limit)


def remove_spikes(F: np.ndarray, i_peak: int, name: str, x: np.ndarray,
                  notes: list[str]) -> np.ndarray:
    """``F`` with the one-sample spikes at the top of the curve replaced by the mean of their
    neighbours (a copy; ``F`` itself when there is none).

    A spike is a sample held by itself far above its neighbours on both sides (see
    :func:`_is_spike`; the limit is :data:`SPIKE_NOISE_FACTOR` × the curve's robust noise SD,
    :func:`ligfit.core.noise.noise_sd`, and at least :data:`SPIKE_RELATIVE_FLOOR` × the
    peak).  Starting from the sample ``i_peak`` (the maximum), each spike found at the current
    maximum is replaced and the maximum taken again, up to :data:`MAX_SPIKES` times; each is
    named in ``notes`` and warned (:class:`ForceSpikeWarning`).
    """
    sigma = noise_sd(F)
    limit = max(SPIKE_NOISE_FACTOR * sigma, SPIKE_RELATIVE_FLOOR * float(np.max(np.abs(F))))
    out = F
    i = i_peak
    found: list[str] = []
    for _ in range(MAX_SPIKES):
        if not _is_spike(out, i, limit):
            break
        if out is F:
            out = F.copy()
        found.append(f"{float(out[i]):.5g} N at {float(x[i]):.4g} mm (recorded axis, sample "
                     f"{i + 1})")
        out[i] = 0.5 * (out[i - 1] + out[i + 1])
        i = int(np.argmax(out))
    if found:
        msg = (f"one-sample force spike(s) above the curve excluded from the failure point: "
               f"{'; '.join(found)}, each more than {limit:.3g} N ({SPIKE_NOISE_FACTOR:g} noise "
               f"SDs of {sigma:.3g} N) above the line through its neighbours on both sides; "
               "a glitch of the load cell or the export (check the QA figure, or set "
               "failure_mm by hand)")
        notes.append(msg)
        warnings.warn(f"{name}: {msg}", ForceSpikeWarning, stacklevel=4)
    return out


#: a run of at most this many samples below the zero threshold, after the force has carried
#: load (:data:`HELD_SAMPLES` samples above it, reaching :data:`HELD_FACTOR` × the
#: threshold), is a signal dropout: it does not move the load-bearing zero
DROPOUT_SAMPLES = 3


HELD_SAMPLES = 5


HELD_FACTOR = 3.0


def _held_crossing(below: np.ndarray, x: np.ndarray, F: np.ndarray, thr: float
                   ) -> tuple[int | None, list[str]]:
    """The last sample before the load-bearing zero: the end of the last run of samples
    below ``thr`` (up to the failure point) that is not a dropout.

    A dropout is a run of at most :data:`DROPOUT_SAMPLES` samples after the force held above
    the threshold (:data:`HELD_SAMPLES` samples, peaking above :data:`HELD_FACTOR` × thr);
    it is skipped and named.  A longer run after such a held load moves the zero past it,
    and is named too.  None: every run below is a dropout (the curve starts loaded).
    """
    d = np.diff(below.astype(np.int8))
    starts = np.flatnonzero(d == 1) + 1
    ends = np.flatnonzero(d == -1)  # below[-1] (the failure point) is False: every run ends
    if below[0]:
        starts = np.concatenate(([0], starts))
    notes: list[str] = []
    skipped: list[str] = []
    for k in range(len(starts) - 1, -1, -1):
        a, b = int(starts[k]), int(ends[k])
        held_from = int(ends[k - 1]) + 1 if k else 0
        held = a - held_from >= HELD_SAMPLES and a > 0 and \
            float(F[held_from:a].max()) >= HELD_FACTOR * thr
        if held and b - a + 1 <= DROPOUT_SAMPLES:
            skipped.append(f"{b - a + 1} sample(s) at {float(x[a]):.4g} mm (recorded axis, "
                           f"{float(F[a:b + 1].min()):.4g} N)")
            continue
        if held:
            notes.append(f"the force fell below the zero threshold ({thr:.4g} N) for {b - a + 1} "
                         f"samples at {float(x[a]):.4g}-{float(x[b]):.4g} mm (recorded axis) after "
                         f"carrying up to {float(F[held_from:a].max()):.4g} N: the load-bearing "
                         "zero is placed after it; if that was a signal dropout or a grip slip, "
                         "set zero_mm by hand (overrides)")
        if skipped:
            notes.append("signal dropout(s) below the zero threshold inside the loading ramp "
                         f"ignored for the load-bearing zero: {'; '.join(skipped)}")
        return b, notes
    if skipped:
        notes.append("signal dropout(s) below the zero threshold inside the loading ramp "
                     f"ignored for the load-bearing zero: {'; '.join(skipped)}")
    return None, notes


#: A record whose force varies by less than this fraction of its peak never loads the tissue.
CONSTANT_FORCE_FRACTION = 0.05


#: A median force below minus this fraction of the failure force before the load-bearing
#: zero is a load cell that was not zeroed (noise about zero stays well inside it).
TARE_OFFSET_FRACTION = 0.02


def _refuse_unloaded(F: np.ndarray, name: str) -> float:
    """The curve's peak force (N); refuses a record with fewer than 10 samples, no positive
    force, or a force that never rises (no loading curve)."""
    peak = float(F.max()) if F.size else 0.0
    if F.size < 10 or not peak > 0:
        raise AnalysisError(f"{name}: no positive force in the curve; check the force column "
                            "and the sign setting")
    if np.ptp(F) < CONSTANT_FORCE_FRACTION * peak:
        raise AnalysisError(f"{name}: the force never rises (it stays between {F.min():g} and "
                            f"{peak:g} N over the whole record), so there is no loading curve; "
                            "check that the force column is the load-cell channel")
    return peak


def _failure_drop(x: np.ndarray, F: np.ndarray, peak: float, s: AnalysisSettings,
                  note_recovered: bool, notes: list[str]) -> tuple[int, bool]:
    """The automatic failure point (step 1 of the module docstring): the index of the force
    peak before the first drop of more than ``drop_fraction`` below the running maximum that
    the force never climbs back from (else of the maximum force), and whether there is such
    a drop.  A recovered drop is named in ``notes`` when ``note_recovered``."""
    cm = np.maximum.accumulate(F)
    drop = (cm >= 0.1 * peak) & (F < (1.0 - s.drop_fraction) * cm)
    # a drop the force later climbs back above (noise in a toe region, a partial rupture)
    # is not the failure: the failure drop is the first one after which the force never
    # again exceeds its running maximum
    recovered = np.maximum.accumulate(F[::-1])[::-1] > cm
    kept = drop & ~recovered
    first_any = int(np.argmax(drop)) if drop.any() else -1
    first = int(np.argmax(kept)) if kept.any() else -1
    recovered_from_N = float(cm[first_any]) if 0 <= first_any != first else 0.0
    del cm, drop, recovered, kept  # memory: n-sized temporaries (80 MB each at 10 M samples)
    has_drop = first >= 0
    i_fail = int(np.argmax(F[:first])) if has_drop else int(np.argmax(F))
    if recovered_from_N and note_recovered:
        notes.append(f"a drop of more than {s.drop_fraction:.0%} from {recovered_from_N:.4g} N at "
                     f"{float(x[first_any]):.4g} mm (recorded axis) was followed by higher "
                     f"forces: not taken as the failure (noise, or a partial rupture); check "
                     "the QA figure, or set failure_mm by hand")
    return i_fail, has_drop


def _manual_failure(x: np.ndarray, F: np.ndarray, peak: float, failure_mm: float, name: str,
                    notes: list[str]) -> int:
    """The index of the sample nearest to a hand-set failure point ``failure_mm`` (mm, on
    the recorded axis); refused off the recorded range or where the specimen carries no
    load, noted as implausible below half the peak force."""
    i_fail = int(np.argmin(np.abs(x - failure_mm)))
    if abs(float(x[i_fail]) - failure_mm) > 0.05 * (np.ptp(x) or 1.0):
        raise AnalysisError(f"{name}: the manual failure point {failure_mm:g} mm is off the "
                            f"recorded elongation range {x.min():g}–{x.max():g} mm; fix "
                            "failure_mm in the overrides")
    notes.append(f"failure point set by hand at {float(x[i_fail]):.3f} mm (recorded axis)")
    if float(F[i_fail]) < 0.5 * peak:
        notes.append(f"implausible manual failure point: its force {float(F[i_fail]):.4g} N "
                     f"is {float(F[i_fail]) / peak:.0%} of the curve's peak {peak:.4g} N; "
                     "check failure_mm (on the recorded elongation axis)")
    return i_fail


def failure_point(x: np.ndarray, F: np.ndarray, s: AnalysisSettings, name: str = "curve",
                  failure_test: bool = True, failure_mm: float | None = None,
                  notes: list[str] | None = None) -> tuple[int, float, bool]:
    """The failure point of a recorded curve (step 1 of the module docstring).

    Parameters
    ----------
    x, F : numpy.ndarray
        Recorded elongation (mm) and force (N).
    s : AnalysisSettings
    name : str
        Used in messages.
    failure_test : bool
        False for a relaxation or cyclic record (a recovered drop is not named).
    failure_mm : float, optional
        Hand-set failure point on the recorded axis (mm).
    notes : list of str, optional
        Receives the notes on the failure point.

    Returns
    -------
    (int, float, bool)
        Index of the failure sample, failure force (N), and whether the curve has a failure
        drop (always True for a hand-set point).  Warns :class:`NoFailureDropWarning` when
        the failure is taken at the maximum force.
    """
    notes = [] if notes is None else notes
    peak = _refuse_unloaded(F, name)
    i_fail, has_drop = _failure_drop(x, F, peak, s, failure_mm is None and failure_test, notes)
    if failure_mm is not None:
        i_fail = _manual_failure(x, F, peak, failure_mm, name, notes)
        has_drop = True
    elif not has_drop:
        notes.append("no failure drop: failure taken at the maximum force")
        warnings.warn(f"{name}: no failure drop larger than {s.drop_fraction:.0%}; failure "
                      "taken at the maximum force", NoFailureDropWarning, stacklevel=3)
    Ff = float(F[i_fail])
    if failure_mm is None:
        refuse_spike(F, Ff, name)
    if failure_mm is not None and not Ff > 0:
        raise AnalysisError(f"{name}: the force at the manual failure point "
                            f"{float(x[i_fail]):g} mm is {Ff:.4g} N: the specimen carries no "
                            "load there; fix failure_mm in the overrides (on the recorded "
                            "elongation axis)")
    return i_fail, Ff, has_drop


@dataclass(frozen=True)
class LoadBearingZero:
    """The load-bearing zero of a curve and its loading part from there to failure.

    Attributes
    ----------
    offset_mm : float
        The zero on the recorded elongation axis (mm).
    index : int
        First recorded sample after the zero.
    elongation_mm, force_N : numpy.ndarray
        The loading curve from the zero (elongation from it, mm; the zero's own point first)
        to the failure sample (force, N).
    """

    offset_mm: float
    index: int
    elongation_mm: np.ndarray
    force_N: np.ndarray


def _manual_zero(x: np.ndarray, F: np.ndarray, i_fail: int, zero_mm: float, name: str,
                 linear_range_mm: tuple[float, float] | None,
                 notes: list[str]) -> LoadBearingZero:
    """A hand-set load-bearing zero ``zero_mm`` (mm, recorded axis), its force interpolated
    between samples; refused off the recorded range or not before the failure point."""
    if not float(np.min(x)) <= zero_mm <= float(np.max(x)):
        raise AnalysisError(f"{name}: the manual zero {zero_mm:g} mm is off the recorded "
                            f"elongation range {float(np.min(x)):g}-{float(np.max(x)):g} mm; "
                            "fix zero_mm in the overrides (on the recorded axis)")
    if linear_range_mm is not None:
        notes.append(f"the manual linear region {linear_range_mm[0]:g} to "
                     f"{linear_range_mm[1]:g} mm is measured from the hand-set zero "
                     f"({zero_mm:g} mm on the recorded axis): moving the zero moved it "
                     "along the curve")
    before = np.flatnonzero(x[: i_fail + 1] <= zero_mm)
    if not before.size or before[-1] >= i_fail - 1:
        raise AnalysisError(f"{name}: the manual zero {zero_mm:g} mm is not before the "
                            f"failure point ({float(x[i_fail]):g} mm on the recorded axis); "
                            "fix zero_mm in the overrides")
    j = int(before[-1])
    x0 = float(zero_mm)
    dxj = x[j + 1] - x[j]
    f0 = float(F[j] + (F[j + 1] - F[j]) * (x0 - x[j]) / dxj) if dxj > 0 else float(F[j])
    xs = np.concatenate([[0.0], x[j + 1: i_fail + 1] - x0])
    Fs = np.concatenate([[f0], F[j + 1: i_fail + 1]])
    notes.append(f"load-bearing zero set by hand at {x0:.3f} mm (recorded axis)")
    return LoadBearingZero(x0, j + 1, xs, Fs)


def _threshold_zero(x: np.ndarray, F: np.ndarray, i_fail: int, Ff: float, thr: float,
                    j_zero: int | None, notes: list[str]) -> LoadBearingZero:
    """The load-bearing zero at the upward crossing of ``thr`` (N) after sample ``j_zero``,
    interpolated between samples; None: the curve starts loaded (its first sample is the
    zero, with a note)."""
    if j_zero is not None:
        j = j_zero
        f0, f1 = F[j], F[j + 1]
        x0 = float(x[j] + (thr - f0) / (f1 - f0) * (x[j + 1] - x[j]))
        xs = np.concatenate([[0.0], x[j + 1: i_fail + 1] - x0])
        Fs = np.concatenate([[thr], F[j + 1: i_fail + 1]])
        return LoadBearingZero(x0, j + 1, xs, Fs)
    x0 = float(x[0])
    notes.append(f"the curve starts above the zero-force threshold, at {float(F[0]):.4g} N "
                 f"({float(F[0]) / Ff:.1%} of the failure force): a preload, or a load "
                 "cell not zeroed (its offset is in every force)")
    return LoadBearingZero(x0, 0, x[: i_fail + 1] - x0, F[: i_fail + 1])


#: the window of the noisy zero's fit reaches this many noise SDs below and above the
#: zero threshold
ZERO_WINDOW_SD = 4.0


def _noisy_zero(x: np.ndarray, F: np.ndarray, i_fail: int, thr: float, j: int,
                notes: list[str]) -> LoadBearingZero | None:
    """The load-bearing zero of a noisy curve, unbiased: the crossing of ``thr`` by a
    least-squares quadratic through the force over the samples around the last upward
    crossing ``j`` of the raw force (from the last sample below thr − 4σ to the first above
    thr + 4σ, σ the robust noise SD of the loading curve).  The last raw crossing is late by
    the largest noise dip below the threshold after the true crossing (≈ 3σ/slope at a fine
    sampling); the fit uses every sample of the crossing and is not.  None (keep the raw
    crossing) for a curve without noise or a window of fewer than 6 samples; a noise larger
    than a quarter of the threshold is named in ``notes`` (the window reaches the slack)."""
    sigma = noise_sd(F[: i_fail + 1])
    if not sigma > 0:
        return None
    h = ZERO_WINDOW_SD * sigma
    if h >= thr:
        notes.append(f"the zero-force threshold ({thr:.4g} N) is within {ZERO_WINDOW_SD:g} noise "
                     f"SDs ({sigma:.3g} N) of zero: the load-bearing zero is the last noisy "
                     "crossing and may be late; raise zero_force_N or zero_force_fraction")
        return None
    low = np.flatnonzero(F[: j + 1] < thr - h)
    high = np.flatnonzero(F[j + 1: i_fail + 1] > thr + h)
    if not low.size or not high.size:
        return None
    a, b = int(low[-1]), j + 1 + int(high[0])
    if b - a + 1 < 6:
        return None
    xc = float(x[j])
    u = x[a:b + 1] - xc
    if not np.ptp(u) > 0:
        return None
    q = np.polyfit(u, F[a:b + 1] - thr, 2)
    roots = np.roots(q)
    roots = roots[np.isreal(roots)].real
    roots = roots[(roots >= u[0]) & (roots <= u[-1])]
    if not roots.size:
        return None
    x0 = xc + float(roots[np.argmin(np.abs(roots))])
    k = int(np.searchsorted(x[: i_fail + 1], x0, side="right"))  # first sample after it
    if k >= i_fail - 3:
        return None
    xs = np.concatenate([[0.0], x[k: i_fail + 1] - x0])
    Fs = np.concatenate([[thr], F[k: i_fail + 1]])
    return LoadBearingZero(x0, k, xs, Fs)


def _tare_offset_note(F: np.ndarray, zero_idx: int, Ff: float, notes: list[str]) -> None:
    """Note a load cell not zeroed before the test: the slack region before the load-bearing
    zero (its first fifth) reads a steady negative force, and every force and the zero are
    off by it."""
    slack = F[: max(5, zero_idx // 5)] if zero_idx >= 5 else F[:0]  # its first fifth
    offset = float(np.median(slack)) if slack.size else 0.0
    if offset < -TARE_OFFSET_FRACTION * Ff:
        notes.append(f"implausible force offset: the force before loading reads {offset:.4g} N "
                     f"({-offset / Ff:.1%} of the failure force) where a slack specimen "
                     "carries none: the load cell was not zeroed? Every force, the zero and "
                     "the failure values are off by it; re-zero the export or shift it")


def load_bearing_zero(x: np.ndarray, F: np.ndarray, i_fail: int, Ff: float,
                      s: AnalysisSettings, name: str = "curve", zero_mm: float | None = None,
                      linear_range_mm: tuple[float, float] | None = None,
                      notes: list[str] | None = None) -> LoadBearingZero:
    """The load-bearing zero (step 2 of the module docstring) and the loading curve from it.

    Parameters
    ----------
    x, F : numpy.ndarray
        Recorded elongation (mm) and force (N).
    i_fail : int
        Index of the failure sample (:func:`failure_point`).
    Ff : float
        Failure force (N).
    s : AnalysisSettings
        ``zero_force_N`` or ``zero_force_fraction`` set the threshold.
    name : str
        Used in messages.
    zero_mm : float, optional
        Hand-set zero on the recorded axis (mm).
    linear_range_mm : (float, float), optional
        A manual linear region (named in a note when the zero is set by hand).
    notes : list of str, optional
        Receives the notes (dropouts, preload, force offset, hand-set values).

    Returns
    -------
    LoadBearingZero
    """
    notes = [] if notes is None else notes
    thr = s.zero_force_N if s.zero_force_N is not None else s.zero_force_fraction * Ff
    if thr >= Ff:
        raise AnalysisError(f"{name}: zero_force_N ({thr:g} N) is not below the failure force "
                            f"({Ff:g} N); lower it")
    below = F[: i_fail + 1] < thr  # the last such sample, without an index array of all
    j_zero = None
    if zero_mm is None and below.any():
        j_zero, zero_notes = _held_crossing(below, x, F, thr)
        notes.extend(zero_notes)
    del below
    if zero_mm is not None:
        zero = _manual_zero(x, F, i_fail, zero_mm, name, linear_range_mm, notes)
    else:
        zero = _threshold_zero(x, F, i_fail, Ff, thr, j_zero, notes)
        if j_zero is not None:
            zero = _noisy_zero(x, F, i_fail, thr, j_zero, notes) or zero
    _tare_offset_note(F, zero.index, Ff, notes)
    if zero.elongation_mm.size < 5:
        raise AnalysisError(f"{name}: only {zero.elongation_mm.size} points between the "
                            "load-bearing zero and failure; at least 5 are needed (record at "
                            "a higher sampling rate)")
    if not float(zero.elongation_mm[-1]) > 0:
        raise AnalysisError(f"{name}: the failure elongation is not positive; check the "
                            "elongation column and its sign")
    return zero
