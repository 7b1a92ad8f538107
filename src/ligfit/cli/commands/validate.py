"""``ligfit validate``: argv to settings, one call of the API, what is printed."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from ...core.settings import ValidationSettings
from ...output import folder as _folder
from ...output.folder import check_out_set
from ..common import (
    _command,
    _input_paths,
    _refuse_out_on_input,
)


def cmd_validate(a: argparse.Namespace) -> int:
    # before any data is read or heavy module loaded
    check_out_set(a.out, inputs=_input_paths(a), names=_folder.VALIDATION_NAMES, force=a.force)
    from ...fitting import FitResult
    from ...io import load_study
    from ...output.validation import validation_files
    from ...output.write import write_set
    from ...predict.validation import validate_study

    res = FitResult.from_json(a.fit)
    st = load_study(a.study, progress=not a.quiet)
    _refuse_out_on_input(a, [sp.curve.source for sp in st.specimens if sp.curve.source])
    # the study's file name: an output set does not carry the folders of the user's machine
    vs = ValidationSettings(study=Path(a.study).name)  # cut-off: the fit's own
    v = validate_study(res, st, max_strain=vs.max_strain, strains=vs.strains)
    for w in v.warnings:
        print(f"ligfit: warning: {w}", file=sys.stderr)
    synthetic = st.synthetic or res.settings.synthetic
    # everything rendered before anything written
    files = validation_files(v, res.model.name, synthetic=synthetic)
    write_set(files, a.out, _command(a), force=a.force, settings={"validation": vs.to_dict()})
    if not a.quiet:
        cols = ["strain_rate_per_s", "n_curves", "nrmse_mean", "nrmse_max", "bias_fraction",
                "extrapolated"]
        print(v.per_rate[cols].to_string(index=False))
        print(v.verdict)
        if synthetic:
            print("NOTE: SYNTHETIC data — not measurements.", file=sys.stderr)
        print(f"wrote {len(files)} files to {Path(a.out).resolve()}", file=sys.stderr)
    return 0
