"""What ligfit reads from one export, before any analysis (``ligfit inspect``)."""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import pandas as pd

from ..core.errors import LigfitError
from .curve import apply_sign, curve_from_raw, sign_decisions
from .layouts import READERS
from .manifest import read_manifest
from .protocol import Protocol, detect_protocol
from .readers import read_curve
from .segments import split_ramps
from .write import write_csv_atomic

if TYPE_CHECKING:  # annotations only (issue 38: the import chain)
    from .channels import ChannelInfo
    from .curve import Curve
    from .raw import RawCurve
    from .segments import Ramp

_DELIM_NAMES = {"TDMS": "TDMS channels (binary)", "\t": "TAB", ",": "','", ";": "';'",
                " ": "spaces"}


@dataclass(frozen=True)
class Inspection:
    """Everything :func:`inspect` found in one export.

    Attributes
    ----------
    raw : RawCurve
        The channels as read (ligfit units), metadata and reading details.
    curve : Curve or None
        The force-elongation record with the requested sign (None when a
        stress-strain export states no geometry to convert it).
    protocol : Protocol
        Detected from the history (tension positive, see :mod:`ligfit.io.protocol`).
    geometry : dict
        Length, area (mm, mm²) and crosshead rate (mm/s) stated in the metadata.
    auto_sign : list of str
        What ``sign = "auto"`` would flip.
    ramps : tuple of Ramp
        The loading ramps :func:`ligfit.io.segments.split_ramps` finds in a record with more
        than one load-unload cycle (empty for a single ramp or without a time channel).
    """

    raw: RawCurve
    curve: Curve | None
    protocol: Protocol
    geometry: dict[str, Any] = field(default_factory=dict)
    sign: str | Mapping[str, str] = "none"
    auto_sign: tuple[str, ...] = ()
    ramps: tuple[Ramp, ...] = ()

    @property
    def channels(self) -> list[ChannelInfo]:
        """Every column of the data block with its unit, role and why."""
        return list(self.raw.details.get("channels", []))

    def canonical(self) -> pd.DataFrame:
        """The record as ``time_s, elongation_mm, force_N`` (N, mm, s; time empty if absent),
        and ``local_strain`` (fraction) when the export has a local strain channel."""
        if self.curve is None:
            raise LigfitError(f"{self.raw.source}: a stress-strain export with no length or "
                              "area in its metadata cannot be converted to force and "
                              "elongation; analyse it through a sheet that gives length_mm and "
                              "area_mm2")
        c = self.curve
        t = c.time_s if c.time_s is not None else np.full(len(c), np.nan)
        cols = {"time_s": t, "elongation_mm": c.elongation_mm, "force_N": c.force_N}
        if c.local_strain is not None:
            cols["local_strain"] = c.local_strain
        return pd.DataFrame(cols)

    def write_canonical(self, path: Path | str) -> Path:
        """Write :meth:`canonical` atomically to ``path``."""
        return write_csv_atomic(path, self.canonical())

    def text(self) -> str:
        """A plain-text account, one topic per line (what ``ligfit inspect`` prints)."""
        conv = self.raw.details.get("conversions") or []
        lines = [*_reading_lines(self.raw), f"geometry    {_geometry_text(self.geometry)}",
                 "channels", *_channel_lines(self.channels),
                 f"conversions {'; '.join(conv) or 'none (already N, mm, s)'}"]
        if self.curve is not None:
            lines.append(f"ranges      {_ranges_text(self.curve)}")
        lines.append(f"sign        {_sign_text(self.sign, self.auto_sign)}")
        lines += _protocol_lines(self.protocol, self.ramps)
        notes = list(self.curve.notes if self.curve is not None else self.raw.notes)
        notes = [n for n in notes if "not a failure test" not in n]
        if notes:
            lines.append(f"notes       {'; '.join(notes)}")
        return "\n".join(lines)


def _reading_lines(raw: RawCurve) -> list[str]:
    """How the file was read: file, reader and why, encoding, separators, data, metadata."""
    d = raw.details
    r = READERS.get(raw.reader)
    lines = [f"file        {raw.source}",
             f"reader      {raw.reader}: {r.description if r else ''} "
             f"({d.get('reason', '')})",
             f"encoding    {d.get('encoding', '')}"]
    sep = (f"fields {_DELIM_NAMES.get(str(d.get('delimiter')), repr(d.get('delimiter')))}, "
           f"decimal '{d.get('decimal')}'")
    declared = d.get("declared") or {}
    if declared:
        sep += " (declared in the first line: " + ", ".join(
            f"{k} '{v}'" for k, v in declared.items() if k != "language") + ")"
    lines.append(f"separators  {sep}")
    lines.append(f"data        {d.get('rows')} rows from line {d.get('first_data_line')} "
                 f"({d.get('blocks')} data block{'s' if d.get('blocks') != 1 else ''})")
    meta = "; ".join(f"{k} = {v}" for k, v in raw.metadata.items() if v)
    lines.append(f"metadata    {meta or 'none'}")
    return lines


def _area_text(g: Mapping[str, Any]) -> str | None:
    """The area (mm²) the metadata states or implies, and from what; None without one."""
    if "area_mm2" in g:
        return f"area {g['area_mm2']:.6g} mm² ('{g['area_mm2_key']}')"
    if "diameter_mm" in g:
        d_mm = float(g["diameter_mm"])
        return (f"area {math.pi * d_mm**2 / 4:.6g} mm² = π d²/4 from diameter "
                f"{d_mm:.6g} mm ('{g['diameter_mm_key']}')")
    if "width_mm" in g and "thickness_mm" in g:
        return (f"area {float(g['width_mm']) * float(g['thickness_mm']):.6g} mm² = "
                f"width {g['width_mm']:.6g} mm × thickness {g['thickness_mm']:.6g} mm")
    return None


def _geometry_text(g: Mapping[str, Any]) -> str:
    """Length (mm), area (mm²), crosshead rate (mm/s, and v/L0 in 1/s) and label stated in
    the metadata (:meth:`RawCurve.metadata_values`), each with its key."""
    geo = []
    if "length_mm" in g:
        geo.append(f"length {g['length_mm']:.6g} mm ('{g['length_mm_key']}')")
    area = _area_text(g)
    if area is not None:
        geo.append(area)
    if "crosshead_mm_per_s" in g:
        v = float(g["crosshead_mm_per_s"])
        rate = (f", strain rate v/L0 = {v / g['length_mm']:.4g} 1/s"
                if "length_mm" in g else "")
        geo.append(f"crosshead {v:.6g} mm/s ('{g['crosshead_mm_per_s_key']}'){rate}")
    if "specimen_label" in g:
        geo.append(f"specimen '{g['specimen_label']}'")
    return "; ".join(geo) or "none stated"


def _channel_lines(channels: list[ChannelInfo]) -> list[str]:
    """The channel table: column, name, unit, role, range as in the file, why."""
    rows = [("#", "name", "unit", "role", "range (as in file)", "why")]
    for c in channels:
        rng = "" if math.isnan(c.minimum) else f"{c.minimum:.6g} .. {c.maximum:.6g}"
        rows.append((str(c.column), c.name, c.unit or "-", c.role, rng, c.why))
    widths = [max(len(row[i]) for row in rows) for i in range(5)]
    return ["  " + "  ".join(row[i].ljust(widths[i]) for i in range(5)) + "  " + row[5]
            for row in rows]


def _ranges_text(cv: Curve) -> str:
    """Force (N), elongation (mm) and time (s) ranges of the record, in ligfit units."""
    return (f"force {cv.force_N.min():.6g} .. {cv.force_N.max():.6g} N; "
            f"elongation {cv.elongation_mm.min():.6g} .. {cv.elongation_mm.max():.6g} mm" + (
                f"; time {cv.time_s.min():.6g} .. {cv.time_s.max():.6g} s"
                if cv.time_s is not None else "; no time channel"))


def _sign_text(sign: str | Mapping[str, str], auto_sign: tuple[str, ...]) -> str:
    """The sign setting and what ``sign = auto`` would flip."""
    shown = sign if isinstance(sign, str) else ", ".join(f"{k} {v}" for k, v in sign.items())
    auto = ", ".join(auto_sign) or "nothing"
    return f"{shown} (sign = auto would flip: {auto})"


def _protocol_lines(protocol: Protocol, ramps: tuple[Ramp, ...]) -> list[str]:
    """The detected protocol and, for a multi-ramp record, one line per loading ramp."""
    lines = [f"protocol    {protocol.kind}: {protocol.reason}" + (
        "" if protocol.is_failure_test else
        " -- not a failure test; failure properties are not reported")]
    for rp in ramps:
        rate = ("" if math.isnan(rp.strain_rate_per_s)
                else f" = {rp.strain_rate_per_s:.4g} 1/s at the stated length")
        lines.append(f"ramp {rp.index + 1:<6d} samples {rp.start}..{rp.stop - 1}, peak "
                     f"{rp.peak_elongation_mm:.4g} mm, {rp.peak_force_N:.4g} N, crosshead "
                     f"{rp.crosshead_mm_per_s:.4g} mm/s{rate}"
                     + (", to failure" if rp.to_failure else ""))
    if ramps:
        lines.append("            (a multi-ramp test: declare protocol = ramps in the sheet "
                     "to take failure from the last ramp and fit every ramp)")
    return lines


#: the ``[import]`` keys :func:`inspect` applies as ``analyze`` would
IMPORT_KEYS = ("format", "encoding", "block", "sign", "columns", "units", "delimiter",
               "decimal", "wide")


def import_settings(manifest: Path | str) -> dict[str, Any]:
    """The ``[import]`` section of a study manifest, checked as ``analyze`` checks it."""
    p = Path(manifest)
    if not p.is_file():
        raise LigfitError(f"{p}: the manifest does not exist; check the path")
    return dict(read_manifest(p).get("import", {}))


def inspect(path: Path | str, format: str | None = None, *, encoding: str | None = None,
            sign: str | Mapping[str, str] = "none", columns: dict[str, str] | None = None,
            units: dict[str, str] | None = None, block: int | None = None,
            delimiter: str | None = None, decimal: str | None = None,
            wide: str | None = None) -> Inspection:
    """Read one export and report what was read, before any analysis.

    Parameters
    ----------
    path : path-like
        The export.
    format, encoding, columns, units, block, delimiter, decimal, wide : optional
        As in :func:`ligfit.io.read_curve` (the manifest's ``[import]`` keys, see
        :func:`import_settings`).
    sign : str or mapping
        ``"none"`` (default: as read), ``"auto"``, ``"flip"`` or per channel
        (``{"force": "flip"}``), as in the manifest's ``[import] sign``.

    Returns
    -------
    Inspection
    """
    raw = read_curve(path, format, encoding=encoding, columns=columns, units=units,
                     block=block, delimiter=delimiter, decimal=decimal, wide=wide)
    geometry = raw.metadata_values()
    geo = raw.geometry_from_metadata()
    curve: Curve | None = None
    if ("force" in raw.channels and "elongation" in raw.channels) or (
            "length_mm" in geo and "area_mm2" in geo):
        curve = curve_from_raw(raw, sign=sign)
    auto: tuple[str, ...] = ()
    if curve is not None:
        as_read = curve_from_raw(raw, sign="none")
        flips = sign_decisions(as_read.force_N, as_read.elongation_mm, "auto")
        auto = tuple(k for k, f in zip(("force", "elongation"), flips, strict=True) if f)
        f_auto, e_auto, _ = apply_sign(as_read.force_N, as_read.elongation_mm, "auto")
        # the protocol is judged with tension positive, whatever sign is asked for output
        protocol = detect_protocol(as_read.time_s, e_auto, f_auto)
    else:
        protocol = Protocol("ramp", "not judged: stress-strain export without geometry")
    ramps: tuple[Ramp, ...] = ()
    if (curve is not None and curve.time_s is not None
            and protocol.kind in ("cyclic", "preconditioning+ramp")):
        try:
            ramps = tuple(split_ramps(as_read.time_s, e_auto, f_auto,
                                      length_mm=geo.get("length_mm"), name=str(path)))
        except LigfitError:  # time not increasing, or no excursion: nothing to show
            ramps = ()
    return Inspection(raw=raw, curve=curve, protocol=protocol, geometry=geometry, sign=sign,
                      auto_sign=auto, ramps=ramps)
