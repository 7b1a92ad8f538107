"""Reading studies and testing-machine exports; the only place that knows file formats."""

from .curve import Curve, curve_from_raw
from .inspection import Inspection, inspect
from .layouts import READERS, detect_reader
from .protocol import Protocol, detect_protocol
from .raw import RawCurve
from .readers import read_curve
from .specimen import Specimen
from .study import Study, load_study
from .write import atomic_write_bytes, atomic_write_text, write_csv_atomic

__all__ = ["READERS", "Curve", "Inspection", "Protocol", "RawCurve", "Specimen", "Study",
           "atomic_write_bytes", "atomic_write_text", "curve_from_raw", "detect_protocol",
           "detect_reader", "inspect", "load_study", "read_curve", "write_csv_atomic"]
