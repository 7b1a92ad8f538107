"""``ligfit plan``: argv to settings, one call of the API, what is printed."""

from __future__ import annotations

import argparse
import sys

from ...output.folder import check_out_file


def cmd_plan(a: argparse.Namespace) -> int:
    if a.out:
        check_out_file(a.out)
    from ...fitting import FitResult
    from ...predict.extrapolation import extrapolation_notes
    from ...predict.plan import plan

    res = FitResult.from_json(a.fit)
    if not a.quiet:  # a computation the user sizes: say its size first
        print(f"plan: {a.draws:,} simulated studies at each number of specimens tried "
              "(--draws)", file=sys.stderr)
    p = plan(res, a.rates, a.strain, power=a.power, alpha=a.alpha, draws=a.draws, seed=a.seed,
             within_log_sd=a.within_log_sd, area_log_sd=a.area_log_sd)
    for w in extrapolation_notes(res, max(p.rates_per_s), a.strain) + extrapolation_notes(res,
            min(p.rates_per_s)):
        print(f"ligfit: warning: {w}", file=sys.stderr)
    if res.settings.synthetic:
        print(f"ligfit: note: {a.fit} was fitted to SYNTHETIC data", file=sys.stderr)
    print(p.summary() if a.quiet else p.text())
    if a.out:
        from ...io import write_csv_atomic

        write_csv_atomic(a.out, p.table)
        if not a.quiet:
            print(f"wrote the power at every n computed to {a.out}", file=sys.stderr)
    return 0
