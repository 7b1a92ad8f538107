"""The record a reader returns: an export's channels in ligfit units and what was read.

:class:`RawCurve` holds the channels (N, mm, s, strain fraction, MPa) before any
checking, the file's metadata and the reading details ``ligfit inspect`` shows; the
specimen's :class:`~ligfit.io.curve.Curve` is made from it
(:func:`ligfit.io.curve_from_raw`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .metadata import geometry_from_values, metadata_values, vendor_results


@dataclass(frozen=True)
class RawCurve:
    """Channels of one export in ligfit units (N, mm, s, strain fraction, MPa)."""

    source: str
    reader: str
    channels: dict[str, np.ndarray]
    columns: dict[str, str]  # channel -> column name in the file
    units_as_read: dict[str, str]
    metadata: dict[str, str] = field(default_factory=dict)
    notes: tuple[str, ...] = ()
    details: dict[str, Any] = field(default_factory=dict)  # what inspect reports

    def metadata_values(self) -> dict[str, Any]:
        """Geometry, rate and label stated in the metadata, in ligfit units.

        Returns a dict with any of ``length_mm``, ``area_mm2``, ``diameter_mm``,
        ``width_mm``, ``thickness_mm``, ``crosshead_mm_per_s`` (float) and
        ``specimen_label`` (str); each entry's source key is in ``"<name>_key"``
        (:func:`ligfit.io.metadata.metadata_values`).
        """
        return metadata_values(self.metadata, str(self.details.get("decimal", ".")))

    def vendor_results(self) -> dict[str, tuple[float, str]]:
        """The testing software's own results stated in the header (tensile strength,
        strain at tensile strength, modulus ...): property -> (value in ligfit units, key)
        (:func:`ligfit.io.metadata.vendor_results`)."""
        return vendor_results(self.metadata, str(self.details.get("decimal", ".")))

    def geometry_from_metadata(self) -> dict[str, float]:
        """Length (mm) and area (mm²) stated in the metadata block, if any.

        The area is taken as stated, else π d²/4 from a diameter, else width ×
        thickness.
        """
        return geometry_from_values(self.metadata_values())


def finite_range(col: np.ndarray) -> tuple[float, float]:
    """The smallest and largest finite value of a column (NaN, NaN when it has none)."""
    finite = col[np.isfinite(col)]
    return (float(finite.min()), float(finite.max())) if finite.size else (np.nan, np.nan)
