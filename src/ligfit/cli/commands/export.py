"""``ligfit export``: argv to settings, one call of the API, what is printed."""

from __future__ import annotations

import argparse
import sys

from ...output.folder import check_out_file
from ..common import (
    _geometry_warnings,
)


def cmd_export(a: argparse.Namespace) -> int:
    check_out_file(a.out)  # before any data is read or heavy module loaded
    from ...export.opensim import export_opensim
    from ...fitting import FitResult
    from ...predict.extrapolation import extrapolation_notes

    res = FitResult.from_json(a.fit)
    for w in extrapolation_notes(res, a.strain_rate, a.max_strain) + _geometry_warnings(
            res, a.area_mm2, a.length_mm):
        print(f"ligfit: warning: {w}", file=sys.stderr)
    info = export_opensim(res, a.out, strain_rate_per_s=a.strain_rate, area_mm2=a.area_mm2,
                          length_mm=a.length_mm, max_strain=a.max_strain,
                          forces_only=a.forces_only, blankevoort=not a.no_blankevoort,
                          band=a.band, reference_strain=a.reference_strain,
                          reference_force_N=a.reference_force_N)
    if info.get("synthetic") and not a.quiet:
        print(f"ligfit: note: {a.fit} was fitted to SYNTHETIC data: this ligament is not "
              "based on measurements (the .osim file says so in its header comment)",
              file=sys.stderr)
    if not a.quiet:
        print(f"wrote {a.out}: Ligament ({info['ligament_points']} spline points, pcsa_force "
              f"{info['pcsa_force_N']:.1f} N)" + (
                  f" and Blankevoort1991Ligament (fit RMSE {info['blankevoort_rmse_N']:.2f} N, "
                  f"{info['blankevoort_nrmse']:.1%} of peak)" if 'blankevoort_rmse_N' in info
                  else ""), file=sys.stderr)
        if a.reference_strain is not None or a.reference_force_N is not None:
            print(f"slack length {info['slack_length_m'] * 1000:.4g} mm: the ligament is "
                  f"{a.length_mm:g} mm long at strain {info['reference_strain']:.4g} in the "
                  "reference pose (slider coordinate 0)", file=sys.stderr)
    return 0
