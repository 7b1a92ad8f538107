"""``ligfit predict``: argv to settings, one call of the API, what is printed."""

from __future__ import annotations

import argparse
import json
import sys

from ..._version import __version__
from ...errors import LigfitError
from ...neutral import write_data
from ...output.folder import check_out_file
from ..common import (
    _command,
    _geometry_warnings,
)


def cmd_predict(a: argparse.Namespace) -> int:
    check_out_file(a.out)  # before any data is read or heavy module loaded

    import numpy as np

    from ...fitting import FitResult
    from ...io import write_csv_atomic
    from ...io.write import atomic_write_text, csv_text
    from ...prediction import predict_frame, strain_limits
    from ...simulate import Measured

    res = FitResult.from_json(a.fit)
    if a.band is not None and not res.population:
        raise LigfitError(f"{a.fit}: --band needs a population fit (ligfit fit --population); "
                          "this fit has one parameter set and no between-specimen spread")
    proto = None
    if a.history:
        from ...io import read_curve

        raw = read_curve(a.history, history=True)  # time and elongation; no force needed
        proto = Measured(raw.channels["time"], raw.channels["elongation"])
    elif a.strain_rate is None:
        raise LigfitError("predict needs --strain-rate R (1/s) or --history FILE")
    area = a.area_mm2 if a.area_mm2 is not None else res.settings.reference_area_mm2
    length = a.length_mm if a.length_mm is not None else res.settings.reference_length_mm
    defaulted = [n for n, v in (("--area-mm2", a.area_mm2), ("--length-mm", a.length_mm))
                 if v is None]
    if defaulted and not a.quiet:
        print(f"ligfit: note: {' and '.join(defaulted)} not given: using the fit's reference "
              f"geometry (area {area:g} mm², length {length:g} mm, the fitted study's "
              "averages); give them for your specimen", file=sys.stderr)
    # one prediction table for predict and analyze (ligfit.prediction: one extrapolation rule)
    df, sim, pred_notes = predict_frame(res, a.strain_rate, a.max_strain, area_mm2=area,
                                        length_mm=length, protocol=proto, n=a.points,
                                        band=a.band)
    band_notes = [w for w in pred_notes if w.startswith("band: ")]
    first = ["strain_rate_per_s", "time_s", "elongation_mm", "force_N"]  # CURVE.csv's order
    df = df[first + [c for c in df.columns if c not in first]]
    geometry_notes = _geometry_warnings(res, a.area_mm2, a.length_mm)
    if len(sim.elongation_mm) and float(np.max(sim.elongation_mm)) <= 0:
        geometry_notes.append("the history never stretches the specimen beyond its resting "
                              "length (elongation <= 0 throughout): every force is 0 (check "
                              "the sign of the elongation column)")
    for w in list(sim.meta.get("warnings", [])) + geometry_notes + band_notes:
        print(f"ligfit: warning: {w}", file=sys.stderr)
    _, old_fit = strain_limits(res)
    if old_fit:
        print(f"ligfit: note: {old_fit}", file=sys.stderr)
    synthetic = res.settings.synthetic
    if synthetic and not a.quiet:
        print(f"ligfit: note: {a.fit} was fitted to SYNTHETIC data: this prediction is not "
              "based on measurements", file=sys.stderr)
    if a.band is not None and not a.quiet:
        print(f"ligfit: note: band: {a.band:.0%} of specimens of this geometry are "
              "predicted between force_low_N and force_high_N (population spread and "
              "parameter uncertainty; geometry scatter not included)", file=sys.stderr)
    if a.out:
        meta = {"ligfit_version": __version__, "command": _command(a), "fit": str(a.fit),
                "model": res.model.name, "protocol": sim.protocol, "area_mm2": area,
                "length_mm": length, "max_strain": a.max_strain,
                "geometry": ("the fit's reference geometry (not given)" if defaulted
                             else "given on the command line"),
                "defaulted": defaulted,
                "extrapolated": bool(df["extrapolated"].any()),
                "warnings": list(sim.meta.get("warnings", [])) + geometry_notes + band_notes,
                **({"band": a.band} if a.band is not None else {}),
                **({"data": "SYNTHETIC"} if synthetic else {})}
        write_csv_atomic(a.out, df)
        atomic_write_text(f"{a.out}.json", json.dumps(meta, indent=2) + "\n")
        if not a.quiet:
            print(f"wrote {len(df)} points ({sim.protocol}, {res.model.name}) to {a.out} "
                  f"(settings in {a.out}.json)", file=sys.stderr)
    else:
        write_data(csv_text(df))
    return 0
