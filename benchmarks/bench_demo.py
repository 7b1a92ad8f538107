"""Wall time of `ligfit demo` against importing numpy, scipy, pandas and matplotlib in a fresh
interpreter (goal <= 6x)."""

from __future__ import annotations

import subprocess
import sys
import tempfile
import time


def wall(cmd: list[str], repeat: int = 3) -> float:
    best = float("inf")
    for _ in range(repeat):
        t = time.perf_counter()
        subprocess.run(cmd, check=True, capture_output=True)
        best = min(best, time.perf_counter() - t)
    return best


def main() -> None:
    base = wall([sys.executable, "-c", "import numpy, scipy, pandas, matplotlib"])
    with tempfile.TemporaryDirectory() as d:
        demo = wall([sys.executable, "-m", "ligfit", "demo", "--out", d, "--quiet"])
    print(f"import numpy, scipy, pandas, matplotlib: {base:.2f} s")
    print(f"ligfit demo (full pipeline, 18 curves, 4 models, 6 figures, report): {demo:.2f} s")
    print(f"ratio: {demo / base:.1f}x (goal <= 6x)")


if __name__ == "__main__":
    main()
