"""``ligfit fit``: argv to settings, one call of the API, what is printed."""

from __future__ import annotations

import argparse
import contextlib
import sys
from typing import Any

from ...core.errors import LigfitError
from ...core.settings import FitSettings, layered
from ...output.folder import check_out_file
from ..common import (
    _analyse,
    _bound,
    _kv,
    _load,
    _print_checks,
    _print_kept_going,
    _print_specimen_warnings,
    compute_settings,
    run_pool,
)


def _fit_options(a: argparse.Namespace) -> dict[str, Any]:
    """The ``ligfit fit`` options as settings keys; ``None``: not given on the command line."""
    fixed = dict(_kv(x) for x in a.fix or [])
    bounds = dict(_bound(x) for x in a.bound or [])
    for k in sorted(set(fixed) & set(bounds)):
        lo, hi = bounds[k]
        if not lo <= fixed[k] <= hi:
            raise LigfitError(f"--fix {k}={fixed[k]:g} lies outside its own --bound {k}={lo:g}:"
                              f"{hi:g}; a fixed parameter is not fitted: drop one of the two")
    weights = dict(_kv(x, "--weight", "S1=2") for x in a.weight) if a.weight else None
    return {"model": a.model, "max_strain": a.max_strain, "mode": a.mode, "rate": a.rate,
            "origin": a.origin, "intervals": a.intervals, "weights": weights,
            "starts": a.starts, "bootstrap": a.bootstrap, "seed": a.seed,
            "population": a.population, "per_specimen": a.per_specimen,
            "length_mm": a.length_mm,
            "parameters": FitSettings.from_maps(fixed=fixed, bounds=bounds) or None}


def cmd_fit(a: argparse.Namespace) -> int:
    check_out_file(a.out)  # before any data is read or heavy module loaded
    options = _fit_options(a)
    layered(FitSettings(), None, options)  # the command line's own values, before any work
    compute_settings(a)  # [run] and --jobs/--scheduler checked before any work
    full = _load(a, a.study)
    # built-in default < manifest [fit] < command line
    settings = layered(FitSettings(), full.fit, options, manifest_where=f"{a.study} [fit]")
    if a.length_mm is not None and settings.mode != "paper":
        raise LigfitError(f"--length-mm {a.length_mm:g} sets the reference length of paper mode "
                          "(the rate-average curves); a specimen fit uses each specimen's own "
                          "length_mm from the sheet: add --mode paper or drop --length-mm")
    from ...fitting import fit_study
    from ...models import get_model
    from ...report.text import fit_report

    get_model(settings.model)  # an unknown name: refused before the curves are analysed
    if settings.population:
        from ...fitting.population import check_population_model

        check_population_model(settings.model)
    if not a.quiet:
        print(f"fit settings: {settings.summary()}", file=sys.stderr)
        if settings.length_mm is not None and settings.mode != "paper":
            print(f"ligfit: note: [fit] length_mm = {settings.length_mm:g} is the length of "
                  "paper mode (analyze's fit_paper_mode.json); this specimen-mode fit uses "
                  "each specimen's own length_mm", file=sys.stderr)
    # the included specimens analysed first: --keep-going excludes those that cannot be
    # read or analysed (their problems all listed otherwise)
    all_analyses, kept = _analyse(a, full.included())
    st = kept.included()  # excluded specimens are not fitted
    if not len(st):
        raise LigfitError(f"{a.study}: every specimen is excluded; keep at least one")
    if len(st) < len(full) and not a.quiet:
        print(f"left out {len(full) - len(st)} excluded specimen(s): "
              + ", ".join(s.id for s in full.excluded_specimens), file=sys.stderr)
    # the properties' plausibility checks (a curve in kN under a force_N header, a rate typo)
    # concern the fit as much as the statistics: say them here too, before the fit
    from ...properties.table import properties_table

    analyses = [an for sp, an in zip(kept.specimens, all_analyses, strict=True)
                if not sp.excluded]
    if a.quiet:
        _print_specimen_warnings(properties_table(st, analyses=analyses))
    else:
        _print_checks(st, analyses, verbose=a.verbose)
    if settings.bootstrap and not a.quiet:  # a computation the user sizes: its size first
        print(f"bootstrap: {settings.bootstrap:,} specimen resamples, each a refit of "
              f"{settings.model} (--bootstrap)", file=sys.stderr)
    # the bootstrap's refits across the pool (--jobs, [run]); a fit without one needs none
    with run_pool(a) if settings.bootstrap else contextlib.nullcontext():
        res = fit_study(st, settings)  # (no analyses: every sample up to the cut-off)
    res.to_json(a.out)
    if not a.quiet:
        print(fit_report(res))  # with the population or per-specimen table when asked for
    for w in res.warnings:
        print(f"ligfit: warning: {w}", file=sys.stderr)
    if not a.quiet:
        print(f"wrote {a.out}", file=sys.stderr)
    _print_kept_going(kept, total=len(full))
    return 0
