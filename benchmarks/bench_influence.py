"""The demo's main fit (De Vita–Slaughter, 18 SYNTHETIC curves, three starts, profile
intervals, as ``ligfit demo`` runs it) with and without the influence of each specimen
(18 leave-one-out refits warm-started from the optimum; goal: at most +50 % of the fit's
time).  ``python benchmarks/bench_influence.py [on|off|none]`` runs one of the two five times
(``none``: the set-up alone) for ``farm-bench --vs`` from outside; without an argument
both, best of five each."""

from __future__ import annotations

import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))

from _common import best_of  # noqa: E402

from ligfit.core.threads import single_blas_thread  # noqa: E402
from ligfit.datasets import demo_study_path  # noqa: E402
from ligfit.fitting import fit  # noqa: E402
from ligfit.io import load_study  # noqa: E402
from ligfit.properties import analyze_study, study_settings  # noqa: E402


def main() -> None:
    st = load_study(demo_study_path())
    an = analyze_study(st, study_settings(st))

    def one(influence: bool) -> None:
        fit(st, "devita-slaughter", analyses=an, n_starts=3, intervals="profile",
            influence=influence)

    with single_blas_thread():
        if len(sys.argv) > 1:
            t = time.perf_counter()
            for _ in range(5 if sys.argv[1] in ("on", "off") else 0):  # "none": set-up only
                one(sys.argv[1] == "on")
            print(f"influence {sys.argv[1]}: {(time.perf_counter() - t) / 5:.3f} s per fit")
            return
        off = best_of(lambda: one(False))
        on = best_of(lambda: one(True))
    print(f"fit {off:.3f} s, with influence {on:.3f} s (+{on / off - 1:.0%})")


if __name__ == "__main__":
    main()
