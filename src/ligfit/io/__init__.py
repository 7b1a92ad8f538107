"""Reading studies and testing-machine exports; the only place that knows file formats."""

from .inspection import Inspection, inspect
from .protocol import Protocol, detect_protocol
from .readers import READERS, RawCurve, detect_reader, read_curve
from .study import Curve, Specimen, Study, curve_from_raw, load_study
from .write import atomic_write_bytes, atomic_write_text, write_csv_atomic

__all__ = ["READERS", "Curve", "Inspection", "Protocol", "RawCurve", "Specimen", "Study",
           "atomic_write_bytes", "atomic_write_text", "curve_from_raw", "detect_protocol",
           "detect_reader", "inspect", "load_study", "read_curve", "write_csv_atomic"]
