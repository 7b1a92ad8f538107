"""Per-specimen analysis: one curve's points, linear region, protocol properties and the
properties table (SPEC §2).

The modules, in the order a curve passes them: ``derivative`` (Savitzky–Golay slopes),
``points`` (load-bearing zero, failure point, yield), ``linear_region`` (the linear region and
toe end), ``segments`` (ramps and cycles of a record), ``protocols`` (the properties of each
test protocol: hysteresis, relaxation), ``curve_analysis`` (one curve's
:class:`CurveAnalysis`), ``table`` (a study's properties table).
"""

from __future__ import annotations

from .table import (
    FAILURE_COLUMNS,
    AnalysisSettings,
    CurveAnalysis,
    NoFailureDropWarning,
    analyze_curve,
    analyze_specimen,
    analyze_study,
    properties_table,
    specimen_warnings,
    study_settings,
)

__all__ = ["FAILURE_COLUMNS", "AnalysisSettings", "CurveAnalysis", "NoFailureDropWarning",
           "analyze_curve", "analyze_specimen", "analyze_study", "properties_table",
           "specimen_warnings", "study_settings"]
