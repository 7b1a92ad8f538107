"""A force-elongation record in ligfit units, made from what a reader read.

:class:`Curve` is the record every analysis works on (read-only arrays in N, mm, s);
:func:`curve_from_raw` converts a :class:`~ligfit.io.raw.RawCurve` (stress-strain or
force-strain exports with the specimen's geometry), drops missing rows, refuses infinite
values and short records, makes tension positive (:func:`apply_sign`) and detects the
test protocol from the history.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from ..core.errors import InputFileError, LigfitError
from .protocol import detect_protocol

if TYPE_CHECKING:  # annotations only (issue 38: the import chain)
    from .protocol import Protocol
    from .raw import RawCurve

MIN_POINTS = 10


@dataclass(frozen=True)
class Curve:
    """One force-elongation record in ligfit units (read-only arrays).

    Attributes
    ----------
    elongation_mm, force_N : ndarray
        As recorded (the load-bearing zero is found later by :mod:`ligfit.properties`).
    time_s : ndarray or None
        Test time, when the export has it.
    local_strain : ndarray or None
        The strain measured on the specimen (extensometer, video, DIC) beside the crosshead
        elongation, an engineering strain (fraction) on the channel's own zero; NaN where
        the channel has no value (an extensometer removed before failure).  None when the
        export has no such channel.
    local_strain_column : str
        Its column name in the export.
    vendor_results : mapping
        The testing software's own results in the export's header: property (e.g.
        ``failure_stress_MPa``) -> (value in ligfit units, header key).
    """

    elongation_mm: np.ndarray
    force_N: np.ndarray
    time_s: np.ndarray | None = None
    source: str = ""
    reader: str = ""
    units_as_read: Mapping[str, str] = field(default_factory=dict)
    notes: tuple[str, ...] = ()
    protocol: Protocol | None = None  # detected from the history (ligfit.io.protocol)
    local_strain: np.ndarray | None = None
    local_strain_column: str = ""
    vendor_results: Mapping[str, tuple[float, str]] = field(default_factory=dict)

    def __post_init__(self) -> None:
        for name in ("elongation_mm", "force_N", "time_s", "local_strain"):
            a = getattr(self, name)
            if a is not None:
                a = np.array(a, dtype=float)
                a.setflags(write=False)
                object.__setattr__(self, name, a)

    def __len__(self) -> int:
        return len(self.force_N)


SIGNS = ("auto", "flip", "none")


def _sign_setting(sign: str | Mapping[str, str]) -> dict[str, str]:
    """``"auto"`` or ``{force = "flip", elongation = "auto"}`` -> per-channel setting."""
    if isinstance(sign, str):
        per = {"force": sign, "elongation": sign}
    elif isinstance(sign, Mapping):
        bad = set(sign) - {"force", "elongation"}
        if bad:
            raise LigfitError(f"sign takes the channels force and elongation; found "
                              f"{sorted(bad)}; fix [import] sign, e.g. sign = {{force = \"flip\"}}")
        per = {"force": "auto", "elongation": "auto", **{k: str(v) for k, v in sign.items()}}
    else:
        raise LigfitError(f"sign must be 'auto', 'flip', 'none' or a table per channel; found "
                          f"{sign!r}; fix [import] sign")
    for k, v in per.items():
        if v not in SIGNS:
            raise LigfitError(f"sign of {k} must be 'auto', 'flip' or 'none'; found '{v}'; fix "
                              "the manifest ([import] sign) or --sign")
    return per


#: A force excursion counts as the loading when it first reaches this fraction of the
#: largest excursion from the unloaded level.
FIRST_EXCURSION = 0.2


def force_sign_evidence(force: np.ndarray) -> tuple[bool, str]:
    """Whether ``sign = auto`` flips the force, and a warning when the evidence is
    ambiguous ('' when clear).

    The force is compared with its unloaded level (the median of its first three samples).  The
    loading is the first excursion that reaches :data:`FIRST_EXCURSION` of the largest
    one.  The force is flipped only when both say compression-positive: the largest
    excursion is negative *and* so is the loading.  When they disagree (a torn strip: a
    positive peak, then a larger negative swing as it snaps) the record is kept as
    recorded, tension positive, with a warning naming both and the setting that settles it.
    """
    F = np.asarray(force, dtype=float)
    F = F[np.isfinite(F)]
    if F.size == 0:
        return False, ""
    F0 = float(np.median(F[:3]))  # the first samples: before the loading (a fast ramp
    # leaves the rest within a few samples, so no more are taken)
    d = F - F0
    pos, neg = float(d.max()), float(-d.min())
    big = max(pos, neg)
    if not big > 0:
        return False, ""
    first = int(np.argmax(np.abs(d) >= FIRST_EXCURSION * big))
    loading_negative = d[first] < 0
    if (neg > pos) == loading_negative:  # clear: both say the same
        return bool(loading_negative), ""
    ipos, ineg = int(np.argmax(d)), int(np.argmin(d))
    kept = "tension positive as recorded"
    return False, (f"force sign ambiguous: the force first rises to {F0 + pos:+.4g} N (sample "
                   f"{ipos + 1}) and swings to {F0 - neg:+.4g} N (sample {ineg + 1}); the "
                   f"first excursion is the loading, so it is kept {kept}"
                   + (" although the larger swing is negative" if neg > pos else
                      " although the loading went negative first")
                   + "; if the load cell records tension as negative, set [import] sign = "
                   "{force = \"flip\"} in the manifest (ligfit inspect --sign force=flip to "
                   "check), else sign = {force = \"none\"} to silence this")


def sign_decisions(force: np.ndarray, elong: np.ndarray, sign: str | Mapping[str, str] = "auto"
                   ) -> tuple[bool, bool]:
    """Whether :func:`apply_sign` flips (force, elongation) for this setting."""
    per = _sign_setting(sign)
    f_flip = per["force"] == "flip" or (per["force"] == "auto"
                                        and force_sign_evidence(force)[0])
    k = int(np.argmax(np.abs(force)))
    e_flip = per["elongation"] == "flip" or (per["elongation"] == "auto"
                                             and elong[k] - elong[0] < 0)
    return bool(f_flip), bool(e_flip)


def apply_sign(force: np.ndarray, elong: np.ndarray, sign: str | Mapping[str, str] = "auto"
               ) -> tuple[np.ndarray, np.ndarray, list[str]]:
    """Make tension positive, per channel.

    ``auto`` decides each channel on its own: force is flipped only when the evidence
    is unambiguous (:func:`force_sign_evidence`: its largest excursion and its loading
    are both negative, a compression-positive load cell), else it is kept and a note
    asks the user; elongation is flipped when it decreases from the start to the force
    extreme (the actuator moves in negative coordinates while pulling).
    ``flip`` always flips that channel, ``none`` never does.
    """
    f_flip, e_flip = sign_decisions(force, elong, sign)
    notes: list[str] = []
    if _sign_setting(sign)["force"] == "auto":
        doubt = force_sign_evidence(force)[1]
        if doubt:
            notes.append(doubt)
    if f_flip:
        force = -force
    if e_flip:
        elong = -elong
    how = {(True, True): "force and elongation were negative (compression-positive or "
                         "negative-tension export): signs flipped",
           (True, False): "force was negative while elongation increased (load cell wired in "
                          "compression): force sign flipped",
           (False, True): "elongation decreased while force rose (actuator pulling in negative "
                          "coordinates): elongation sign flipped"}
    if f_flip or e_flip:
        notes.append(how[(f_flip, e_flip)])
    return force, elong, notes


def _local_strain(raw: RawCurve, force: np.ndarray, notes: list[str]) -> np.ndarray | None:
    """The export's local strain channel (NaN where it is not finite), flipped when it falls
    while the specimen is pulled (with a note); None without one."""
    loc = raw.channels.get("local_strain")
    if loc is None or "elongation" not in raw.channels:
        return None
    loc = np.where(np.isfinite(loc), loc, np.nan)
    finite = np.flatnonzero(np.isfinite(loc))
    if finite.size < 2:
        notes.append(f"local strain column '{raw.columns.get('local_strain', '')}' has no "
                     "values: the material properties come from the crosshead")
        return None
    k = int(np.argmax(np.where(np.isfinite(loc), np.abs(force), -np.inf)))
    if loc[k] - loc[finite[0]] < 0:
        loc = -loc
        notes.append(f"local strain column '{raw.columns.get('local_strain', '')}' decreased "
                     "while the specimen was pulled: its sign was flipped")
    return loc


def curve_from_raw(raw: RawCurve, length_mm: float | None = None,
                   area_mm2: float | None = None, sign: str | Mapping[str, str] = "auto",
                   where: str | None = None) -> Curve:
    """Turn a :class:`RawCurve` into a validated :class:`Curve`.

    Stress-strain exports are converted with the specimen's area and length
    (from the sheet, else from the export's metadata block).  ``sign`` is
    ``"auto"``, ``"flip"``, ``"none"`` or a mapping per channel
    (``{"force": "flip"}``); see :func:`apply_sign`.
    """
    ch = raw.channels
    notes = list(raw.notes)
    src = raw.source
    if "force" in ch and "elongation" in ch:
        force, elong = ch["force"], ch["elongation"]
    elif "force" in ch and "strain" in ch:
        L = length_mm if length_mm is not None else \
            raw.geometry_from_metadata().get("length_mm")
        if L is None:
            raise InputFileError(src, "the export has force and strain but no elongation, and "
                                 "no resting length to convert the strain",
                                 "give length_mm in the specimen sheet", where)
        force, elong = ch["force"], ch["strain"] * L
        notes.append(f"elongation computed from strain with L0 = {L:g} mm")
    else:
        geo = raw.geometry_from_metadata()
        L = length_mm if length_mm is not None else geo.get("length_mm")
        A = area_mm2 if area_mm2 is not None else geo.get("area_mm2")
        if L is None or A is None:
            raise InputFileError(src, "the export has stress and strain but no force and "
                                 "elongation, and no area or length to convert them",
                                 "give length_mm and area_mm2 in the specimen sheet", where)
        force, elong = ch["stress"] * A, ch["strain"] * L
        notes.append(f"force and elongation computed from stress and strain with "
                     f"A = {A:g} mm², L0 = {L:g} mm")
    t = ch.get("time")
    cols = [force, elong] + ([t] if t is not None else [])
    # column by column, not np.column_stack: no n x 3 copy of a large record (memory)
    inf = np.zeros(len(force), dtype=bool)
    nan = np.zeros(len(force), dtype=bool)
    for col in cols:
        inf |= np.isinf(col)
        nan |= np.isnan(col)
    if inf.any():
        row = int(np.argmax(inf))
        raise InputFileError(src, "an infinite value is in the data",
                             "remove or fix that row in the export", where or f"data row {row + 1}")
    ok = ~nan
    del inf, nan
    local = _local_strain(raw, force, notes) if "force" in ch and "elongation" in ch else None
    if not ok.any():
        raise InputFileError(src, "every force or elongation value is missing (NaN)",
                             "export the curve again with its data", where)
    if not ok.all():
        notes.append(f"{int((~ok).sum())} rows with missing values were dropped")
        force, elong = force[ok], elong[ok]
        t = t[ok] if t is not None else None
        local = local[ok] if local is not None else None
    if len(force) < MIN_POINTS:
        raise InputFileError(src, f"only {len(force)} data points; at least {MIN_POINTS} are "
                             "needed", "export the full test record", where)
    force, elong, sign_notes = apply_sign(force, elong, sign)
    notes += sign_notes
    proto = detect_protocol(t, elong, force)
    if proto.ambiguous:
        notes.append(proto.ambiguous)
    if not proto.is_failure_test:
        notes.append(f"{proto.kind} record ({proto.reason}): not a failure test, so failure "
                     "properties are not reported")
    return Curve(elongation_mm=elong, force_N=force, time_s=t, source=src, reader=raw.reader,
                 units_as_read=raw.units_as_read, notes=tuple(notes), protocol=proto,
                 local_strain=local, vendor_results=raw.vendor_results(),
                 local_strain_column=raw.columns.get("local_strain", "") if local is not None
                 else "")


def history_from_raw(raw: RawCurve) -> tuple[np.ndarray, np.ndarray]:
    """The time (s) and elongation (mm) of a loading history (``ligfit predict --history``),
    every row checked.

    A missing or infinite value is refused, not dropped: a history is the protocol to
    simulate, and a row left out (or a gap the rate is differentiated across) would change
    the loading the prediction is of.

    Raises
    ------
    InputFileError
        Naming the data row (and the time it is at, when that is known) for a missing or
        infinite time or elongation, a time that does not increase, or fewer than two rows.
    """
    t, x = raw.channels["time"], raw.channels["elongation"]
    src = raw.source
    cols = raw.columns
    for name, col in (("time", t), ("elongation", x)):
        bad = ~np.isfinite(col)
        if bad.any():
            i = int(np.argmax(bad))
            what = "missing (NaN)" if np.isnan(col[i]) else "infinite"
            at = f" (time {t[i]:g} s)" if name != "time" and np.isfinite(t[i]) else ""
            more = f", and {int(bad.sum()) - 1} more row(s) like it" if bad.sum() > 1 else ""
            raise InputFileError(src, f"the {name} ('{cols.get(name, name)}') is {what}{more}; "
                                 "a loading history needs a finite time and elongation in "
                                 "every row", "fill in the value, or delete the row",
                                 f"data row {i + 1}{at}")
    if len(t) < 2:
        raise InputFileError(src, f"only {len(t)} data row(s); a loading history needs at "
                             "least two", "give the whole history")
    step = np.diff(t)
    if (step <= 0).any():
        i = int(np.argmax(step <= 0)) + 1
        raise InputFileError(src, f"the time does not increase ({t[i - 1]:g} s, then "
                             f"{t[i]:g} s); a loading history's time must rise row by row",
                             "sort the rows by time and remove repeated times",
                             f"data row {i + 1}")
    return t, x
