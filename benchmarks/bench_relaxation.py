"""Wall time of `ligfit fit STUDY --model qlv` on five SYNTHETIC ramp-hold records of 1e5
samples each (goal <= 10 s on 2 cores; issue 28), in specimen mode and in paper mode.

The records come from a Fung QLV with a continuous (box) spectrum, `qlv-fung`, fitted with
the two-term `qlv`: the model does not match the data exactly, as on real tendon.
"""

from __future__ import annotations

import subprocess
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))
from _common import best_of  # noqa: E402


def write_records(out: Path) -> Path:
    import numpy as np

    from ligfit.datasets.synthetic import relaxation_record, write_study
    from ligfit.models import get_model

    true = get_model("qlv-fung")(A_MPa=0.08, B=60.0, C=0.25, tau1_s=0.05, tau2_s=3000.0)
    rng = np.random.default_rng(2)
    specs = []
    for i in range(5):  # 2 s ramp to 4 % strain, 600 s hold: 1e5 samples each
        rec = relaxation_record(true, rate_per_s=0.02, strain=0.04, hold_s=600.0,
                                length_mm=float(rng.uniform(20, 26)),
                                area_mm2=float(rng.uniform(3, 6)), noise_N=0.05,
                                sample_hz=1e5 / 602, seed=10 + i)
        specs.append({"specimen": f"RX-{i}", "record": rec, "strain_rate_per_s": 0.02})
    return write_study(out, specs, "relaxation benchmark")


def main() -> None:
    with tempfile.TemporaryDirectory() as d:
        sheet = write_records(Path(d))
        for mode in ("specimen", "paper"):
            cmd = [sys.executable, "-m", "ligfit", "fit", str(sheet), "--model", "qlv",
                   "--mode", mode, "--out", str(Path(d) / f"{mode}.json"), "--quiet"]
            t = best_of(lambda cmd=cmd: subprocess.run(cmd, check=True, capture_output=True),
                        repeat=3)
            print(f"ligfit fit --model qlv --mode {mode}, 5 x 1e5 samples: {t:.2f} s "
                  f"(goal <= 10 s)")


if __name__ == "__main__":
    main()
