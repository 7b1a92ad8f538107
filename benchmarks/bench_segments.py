"""Multi-ramp split of a 1,000,000-sample SYNTHETIC record (goal < 1 s)."""

from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))

from _common import best_of  # noqa: E402

import ligfit  # noqa: E402
from ligfit.datasets.synthetic import multi_ramp_record  # noqa: E402
from ligfit.properties.segments import split_ramps  # noqa: E402


def main() -> None:
    model = ligfit.DeVitaSlaughter(alpha=0.06, beta=2.5, K_MPa=400.0, eta_MPa_s=10.0)
    # SYNTHETIC: three sub-failure ramps and a final ramp to failure, sampled so that the
    # record holds about one million samples
    rec = multi_ramp_record(model, sample_hz=17_600.0)
    n = len(rec.time_s)
    ramps = split_ramps(rec.time_s, rec.elongation_mm, rec.force_N, length_mm=rec.length_mm)
    assert [(r.start, r.peak, r.stop) for r in ramps] == rec.ramps
    t = best_of(lambda: split_ramps(rec.time_s, rec.elongation_mm, rec.force_N,
                                    length_mm=rec.length_mm), repeat=5)
    print(f"split_ramps: {n:,} samples, {len(ramps)} ramps found exactly: {t * 1e3:.1f} ms "
          f"(goal < 1000 ms)")


if __name__ == "__main__":
    main()
