"""``ligfit predict``: argv to settings, one call of the API, what is printed."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from ..._version import __version__
from ...core.errors import LigfitError
from ...core.neutral import write_data
from ...output.folder import check_out_file
from ..common import _command


def cmd_predict(a: argparse.Namespace) -> int:
    check_out_file(a.out)  # before any data is read or heavy module loaded

    from ...fitting import FitResult
    from ...io import write_csv_atomic
    from ...io.write import atomic_write_text, csv_text
    from ...predict.prediction import predict_specimen

    res = FitResult.from_json(a.fit)
    if a.band is not None and not res.population:
        raise LigfitError(f"{a.fit}: --band needs a population fit (ligfit fit --population); "
                          "this fit has one parameter set and no between-specimen spread")
    if not a.history and a.strain_rate is None:
        raise LigfitError("predict needs --strain-rate R (1/s) or --history FILE")
    sized = any(x.startswith("--points") for x in getattr(a, "argv", []))
    if sized and not a.quiet:  # a computation the user sized: say its size first
        print(f"predict: {a.points:,} samples (--points)"
              + (" and a band of 1,000 simulated specimens" if a.band is not None else ""),
              file=sys.stderr)
    # one prediction table for predict and analyze
    # (ligfit.predict.prediction: one extrapolation rule)
    p = predict_specimen(res, a.strain_rate, a.max_strain, area_mm2=a.area_mm2,
                         length_mm=a.length_mm, history=a.history or None, n=a.points,
                         band=a.band, names=("--area-mm2", "--length-mm"))
    if p.defaulted and not a.quiet:
        print(f"ligfit: note: {' and '.join(p.defaulted)} not given: using the fit's reference "
              f"geometry (area {p.area_mm2:g} mm², length {p.length_mm:g} mm, the fitted "
              "study's averages); give them for your specimen", file=sys.stderr)
    for w in p.warnings:
        print(f"ligfit: warning: {w}", file=sys.stderr)
    if p.old_fit:
        print(f"ligfit: note: {p.old_fit}", file=sys.stderr)
    if p.synthetic and not a.quiet:
        print(f"ligfit: note: {a.fit} was fitted to SYNTHETIC data: this prediction is not "
              "based on measurements", file=sys.stderr)
    if a.band is not None and not a.quiet:
        print(f"ligfit: note: band: {a.band:.0%} of specimens of this geometry are "
              "predicted between force_low_N and force_high_N (population spread and "
              "parameter uncertainty; geometry scatter not included)", file=sys.stderr)
    if a.out:
        meta = {"ligfit_version": __version__, "command": _command(a),
                "fit": Path(a.fit).name,
                **p.record(res.model.name)}
        write_csv_atomic(a.out, p.table)
        atomic_write_text(f"{a.out}.json", json.dumps(meta, indent=2) + "\n")
        if not a.quiet:
            print(f"wrote {len(p.table)} points ({p.simulation.protocol}, {res.model.name}) "
                  f"to {a.out} (settings in {a.out}.json)", file=sys.stderr)
    else:
        write_data(csv_text(p.table))
    return 0
