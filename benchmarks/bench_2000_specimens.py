"""Wall time and peak memory of ``ligfit analyze`` on a SYNTHETIC study of 2 000 specimens
(issue 30, goal <= 3 minutes on 2 cores, with figures).

The study is generated, not measured: every curve is the demo's toe-linear-yield shape
(:class:`ligfit.datasets.demo.Shape`) with a seeded random failure force, failure
elongation and shape, sampled at 100 Hz at one of the demo's three crosshead speeds
(:func:`ligfit.datasets.demo.synth_curve`: slack, load-cell noise, failure drop).  Every
file says SYNTHETIC.

Usage::

    python benchmarks/bench_2000_specimens.py [--n 2000] [--keep DIR] [--mwu exact]

Prints the wall time of the run, the peak resident memory of the ``ligfit`` process
(``getrusage`` of the child: the largest of its processes) and the per-step times that
``analyze`` logs on stderr.  The machine these numbers are measured on is shared: read
them as an upper bound of an idle machine's.
"""

from __future__ import annotations

import argparse
import os
import re
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np


def write_study(out: Path, n: int, seed: int = 30) -> Path:
    """Write a SYNTHETIC study of ``n`` specimens into ``out``; returns the manifest."""
    from ligfit.datasets.demo import CROSSHEAD_MM_PER_S, Shape, synth_curve

    rng = np.random.default_rng(seed)
    (out / "curves").mkdir(parents=True, exist_ok=True)
    rates = list(CROSSHEAD_MM_PER_S)
    sites = ["FI", "TI", "MS"]
    rows = ["specimen,file,strain_rate_per_s,length_mm,area_mm2,rupture_site,"
            "crosshead_mm_per_s,data"]
    for i in range(n):
        rate = rates[i % len(rates)]
        v = CROSSHEAD_MM_PER_S[rate]
        L = float(rng.uniform(28.0, 36.0))
        A = float(rng.uniform(40.0, 90.0))
        D = float(rng.uniform(8.0, 16.0))
        shape = Shape(toe_end_mm=D * rng.uniform(0.15, 0.35),
                      yield_start_mm=D * rng.uniform(0.6, 0.8), failure_mm=D,
                      force_N=float(rng.uniform(800.0, 2000.0) * (1 + 0.3 * np.log10(
                          rate / 0.003))))
        t, x, F = synth_curve(shape, v, rng)
        body = np.column_stack([t, x, F])
        path = out / "curves" / f"B{i + 1}.csv"
        with path.open("w") as fh:
            fh.write("# SYNTHETIC benchmark curve (bench_2000_specimens.py); NOT measured data\n"
                     "time_s,elongation_mm,force_N\n")
            np.savetxt(fh, body, fmt=("%.2f", "%.5f", "%.3f"), delimiter=",")
        rows.append(f"B{i + 1},curves/B{i + 1}.csv,{rate},{L:.2f},{A:.2f},"
                    f"{sites[int(rng.integers(3))]},{v},SYNTHETIC")
    (out / "specimens.csv").write_text("\n".join(rows) + "\n")
    manifest = out / "study.toml"
    manifest.write_text(f'# SYNTHETIC benchmark study of {n} specimens\n[study]\n'
                        f'sheet = "specimens.csv"\nname = "SYNTHETIC benchmark, {n} '
                        'specimens"\nsynthetic = true\n')
    return manifest


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=2000)
    ap.add_argument("--keep", default=None, help="folder for the study and outputs (kept)")
    ap.add_argument("--mwu", default="exact", choices=["exact", "asymptotic"])
    ap.add_argument("--extra", default="", help="extra analyze arguments, space-separated")
    a = ap.parse_args()
    tmp = None
    if a.keep:
        root = Path(a.keep)
        root.mkdir(parents=True, exist_ok=True)
    else:
        tmp = tempfile.TemporaryDirectory()
        root = Path(tmp.name)
    manifest = root / "study" / "study.toml"
    t = time.perf_counter()
    if not manifest.is_file() or len((root / "study" / "specimens.csv").read_text()
                                     .splitlines()) != a.n + 1:
        write_study(root / "study", a.n)
    print(f"generated a SYNTHETIC study of {a.n} specimens in {time.perf_counter() - t:.1f} s")
    cmd = [sys.executable, "-m", "ligfit", "analyze", str(manifest), "--out",
           str(root / "out"), "--mwu", a.mwu, *a.extra.split()]
    t = time.perf_counter()
    load0 = os.getloadavg()[0]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    tail: list[str] = []
    assert proc.stderr is not None
    for line in proc.stderr:  # the run's own step log, as it comes
        if re.match(r"\[\s*\d+\.\d s\]", line):
            print(line.rstrip()[:200], flush=True)
        tail = (tail + [line])[-30:]
    code = proc.wait()
    wall = time.perf_counter() - t
    use = resource.getrusage(resource.RUSAGE_CHILDREN)
    if code:
        print("".join(tail), file=sys.stderr)
        raise SystemExit(f"analyze failed (exit {code})")
    print(f"analyze, {a.n} SYNTHETIC specimens (mwu {a.mwu}): wall {wall:.1f} s, CPU "
          f"{use.ru_utime + use.ru_stime:.1f} s (all its processes), peak memory "
          f"{use.ru_maxrss / 1024:.0f} MB (largest process); load average {load0:.1f} at the "
          f"start, {os.getloadavg()[0]:.1f} at the end (a shared 2-core machine)")
    if tmp is not None:
        tmp.cleanup()


if __name__ == "__main__":
    main()
