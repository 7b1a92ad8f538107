"""Exports: OpenSim models (optional extra ``ligfit[opensim]``) and plain CSV/JSON."""

from .plain import export_curve_csv, export_parameters_csv

__all__ = ["export_curve_csv", "export_parameters_csv"]
