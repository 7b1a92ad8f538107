"""Issue 13 ("Fast at every size"): every row of its table as a ratio against a baseline run in
this same script.  Whole processes through the public CLI (``python -m ligfit``), medians of
``--repeat`` runs; peak memory is the child's maximum resident set size (``ru_maxrss``).

    python benchmarks/bench_issue13.py            # all rows (10 M-sample rows take minutes)
    python benchmarks/bench_issue13.py --quick    # skip the 10 M-sample rows
    python benchmarks/bench_issue13.py --only demo,startup

Rows (baseline in brackets):

* ``demo``     ``ligfit demo``  [``python -c "import numpy, scipy, pandas, matplotlib"``],
  goal ≤ 6×; also without its helper process (``LIGFIT_JOBS=1``), and the two against each
  other (the three commands alternate, so that they see the same load)
* ``startup``  ``ligfit --version`` / ``--help``  [``python -c pass``], goal ≤ 0.3 s
* ``1M``, ``10M``  ``ligfit fit`` on one curve of 1 M / 10 M samples  [``ligfit properties`` on
  the same file], goal ≤ 2×
* ``memory``   peak memory of ``ligfit properties`` on the 10 M-sample file  [file size],
  goal ≤ 1.5 GB (the issue: 3.1 GB for a 303 MB file)
* ``study``    ``ligfit fit`` of a 1 800-curve study  [the same for 180 curves], goal ≤ 11×
* ``model``    De Vita–Slaughter stress at 1e6 points  [``scipy.special.gammainc`` alone at the
  same points], goal ≤ 1.5×, in-process (best of 20)

The large curves and studies are SYNTHETIC (a toe–linear–yield ramp with a failure drop and
load-cell noise, written here), cached in the system temporary folder, never in the repository.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))  # this checkout's ligfit, installed or not
CACHE = Path(tempfile.gettempdir()) / "ligfit-bench-issue13"
ENV = {**os.environ, "PYTHONPATH": str(ROOT / "src") + os.pathsep
       + os.environ.get("PYTHONPATH", "")}
LIGFIT = [sys.executable, "-m", "ligfit"]

# A child that runs a command and reports its wall time, its CPU time (user + system, all
# threads) and its peak resident set size.  CPU time is far less disturbed by other load on
# the machine than wall time; both are printed.
_MEASURE = ("import resource, subprocess, sys, time\n"
            "t = time.perf_counter()\n"
            "r = subprocess.run(sys.argv[1:], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)\n"
            "dt = time.perf_counter() - t\n"
            "if r.returncode: sys.exit(r.stderr.decode()[-2000:])\n"
            "u = resource.getrusage(resource.RUSAGE_CHILDREN)\n"
            "print(dt, u.ru_utime + u.ru_stime, u.ru_maxrss)\n")


def run(cmd: list[str], env: dict[str, str] | None = None) -> tuple[float, float, float]:
    """Wall time (s), CPU time (s) and peak resident memory (bytes) of one whole process."""
    out = subprocess.run([sys.executable, "-c", _MEASURE, *cmd], capture_output=True,
                         text=True, env={**ENV, **(env or {})}, check=False)
    if out.returncode:
        raise SystemExit(f"failed: {' '.join(cmd)}\n{out.stderr}")
    dt, cpu, kib = out.stdout.split()
    return float(dt), float(cpu), float(kib) * 1024.0


def median_run(cmd: list[str], repeat: int, env: dict[str, str] | None = None
               ) -> tuple[tuple[float, float], float]:
    """Median (wall, CPU) times over ``repeat`` runs, and the largest peak memory."""
    runs = [run(cmd, env) for _ in range(repeat)]
    return ((statistics.median(r[0] for r in runs), statistics.median(r[1] for r in runs)),
            max(r[2] for r in runs))


def row(name: str, value: float, base: float, unit: str, goal: str,
        cpu: tuple[float, float] | None = None) -> None:
    """One table row: value vs baseline and their ratio; ``cpu``: (value, baseline) CPU s."""
    extra = f"  cpu {cpu[0] / cpu[1]:6.2f}x" if cpu else ""
    print(f"{name:<58} {value:9.3g} {unit:<3} vs {base:9.3g} {unit:<3} = {value / base:6.2f}x"
          f"{extra}   (goal {goal})", flush=True)


def timed_row(name: str, value: tuple[float, float], base: tuple[float, float],
              goal: str) -> None:
    """A row of whole-process (wall, CPU) medians."""
    row(name, value[0], base[0], "s", goal, cpu=(value[1], base[1]))


# ---------------------------------------------------------------- SYNTHETIC data
def synthetic_curve(path: Path, n: int, seed: int = 0) -> Path:
    """Write a SYNTHETIC canonical curve of ``n`` samples (time_s, elongation_mm, force_N)."""
    if path.exists():
        return path
    path.parent.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(seed)
    v = 0.083  # mm/s, the study's slowest crosshead speed
    x_fail, toe, k = 12.0, 3.0, 60.0  # mm, mm, N/mm
    t_end = (x_fail + 1.0) / v
    tmp = path.with_suffix(".part")
    with tmp.open("w") as fh:
        fh.write("# SYNTHETIC benchmark curve (bench_issue13.py), not measured data\n"
                 "time_s,elongation_mm,force_N\n")
        for lo in range(0, n, 1_000_000):
            i = np.arange(lo, min(n, lo + 1_000_000))
            t = t_end * i / (n - 1)
            x = v * t - 0.5  # 0.5 mm of slack
            F = np.where(x < 0, 0.0, np.where(x < toe, k * x**2 / (2 * toe), k * (x - toe / 2)))
            F = np.where(x > 0.8 * x_fail, F - k * (x - 0.8 * x_fail) ** 2 / (0.8 * x_fail), F)
            F = np.where(x > x_fail, 0.03 * F, F) + rng.normal(0.0, 0.3, len(i))
            np.savetxt(fh, np.column_stack([t, x, F]), fmt=("%.9g", "%.7f", "%.4f"),
                       delimiter=",")
    tmp.replace(path)
    return path


def one_curve_study(n: int) -> tuple[Path, Path]:
    """A one-specimen sheet around a SYNTHETIC n-sample curve; returns (sheet, curve)."""
    d = CACHE / f"curve{n}"
    curve = synthetic_curve(d / "curve.csv", n)
    sheet = d / "specimens.csv"
    sheet.write_text("specimen,file,strain_rate_per_s,length_mm,area_mm2,crosshead_mm_per_s\n"
                     "B1,curve.csv,0.003,30,60,0.083\n")
    return sheet, curve


def replicated_demo_study(copies: int) -> Path:
    """The bundled SYNTHETIC demo sheet with every row repeated ``copies`` times."""
    import pandas as pd

    demo = ROOT / "src" / "ligfit" / "data" / "demo"
    sheet = pd.read_csv(demo / "specimens.csv", dtype=str, keep_default_na=False)
    rows = []
    for c in range(copies):
        s = sheet.copy()
        s["specimen"] = s["specimen"] + f"_{c}"
        s["file"] = [str(demo / f) for f in s["file"]]
        rows.append(s)
    out = CACHE / f"demo_x{copies}.csv"
    CACHE.mkdir(parents=True, exist_ok=True)
    pd.concat(rows).to_csv(out, index=False)
    return out


# ---------------------------------------------------------------- rows
def bench_demo(repeat: int) -> None:
    # baseline, demo and serial demo alternate, so that all three see the same load
    cmds = [([sys.executable, "-c", "import numpy, scipy, pandas, matplotlib"], None),
            (LIGFIT + ["demo", "--out", "{d}", "--quiet"], None),
            (LIGFIT + ["demo", "--out", "{d}", "--quiet"], {"LIGFIT_JOBS": "1"})]
    times: list[list[tuple[float, float, float]]] = [[], [], []]
    with tempfile.TemporaryDirectory() as d:
        for _ in range(repeat):
            for k, (cmd, env) in enumerate(cmds):
                times[k].append(run([c.format(d=d) for c in cmd], env))
    base, demo, serial = ((statistics.median(r[0] for r in t), statistics.median(r[1] for r in t))
                          for t in times)
    timed_row("ligfit demo  [import numpy, scipy, pandas, matplotlib]", demo, base, "<= 6x")
    timed_row("ligfit demo, no helper (LIGFIT_JOBS=1)  [same baseline]", serial, base,
              "for comparison")
    timed_row("ligfit demo with helper  [LIGFIT_JOBS=1]", demo, serial, "< 1x")


def bench_startup(repeat: int) -> None:
    base, _ = median_run([sys.executable, "-c", "pass"], repeat)
    for arg in ("--version", "--help"):
        t, _ = median_run(LIGFIT + [arg], repeat)
        timed_row(f"ligfit {arg}  [python -c pass]", t, base, "<= 0.3 s absolute")


def bench_curve(n: int, repeat: int, memory: bool) -> None:
    sheet, curve = one_curve_study(n)
    with tempfile.TemporaryDirectory() as d:
        tp, mem = median_run(LIGFIT + ["properties", str(sheet), "--quiet", "--out",
                                       str(Path(d) / "p.csv")], repeat)
        tf, _ = median_run(LIGFIT + ["fit", str(sheet), "--quiet", "--out",
                                     str(Path(d) / "f.json")], repeat)
    label = f"{n / 1e6:g} M"
    timed_row(f"ligfit fit, one {label}-sample curve  [ligfit properties]", tf, tp, "<= 2x")
    if memory:
        size = curve.stat().st_size
        print(f"{'ligfit properties peak memory, ' + label + ' samples  [file size]':<58} "
              f"{mem / 1e9:9.3g} GB  vs {size / 1e9:9.3g} GB  = {mem / size:6.2f}x"
              f"   (goal <= 1.5 GB)", flush=True)


def bench_study(repeat: int) -> None:
    small, large = replicated_demo_study(10), replicated_demo_study(100)
    with tempfile.TemporaryDirectory() as d:
        t1, _ = median_run(LIGFIT + ["fit", str(small), "--quiet", "--out",
                                     str(Path(d) / "a.json")], repeat)
        t2, _ = median_run(LIGFIT + ["fit", str(large), "--quiet", "--out",
                                     str(Path(d) / "b.json")], repeat)
    timed_row("ligfit fit, 1 800-curve study  [180-curve study]", t2, t1, "<= 11x")


def bench_model() -> None:
    from scipy.special import gammainc

    import ligfit

    m = ligfit.DeVitaSlaughter(alpha=1.14, beta=2.0, K_MPa=1000.0, eta_MPa_s=70.0)
    rng = np.random.default_rng(0)
    e = rng.uniform(0.0, 0.3, 1_000_000)
    r = rng.uniform(0.003, 0.3, 1_000_000)
    s = 1.0 + 1.0 / m.beta
    z = (e / m.alpha) ** m.beta

    tm = tg = float("inf")
    for _ in range(20):  # alternate the two, so both see the same load; best of 20 each
        t = time.perf_counter()
        m.nominal_stress_MPa(e, r)
        tm = min(tm, time.perf_counter() - t)
        t = time.perf_counter()
        gammainc(s, z)
        tg = min(tg, time.perf_counter() - t)
    row("De Vita-Slaughter stress, 1e6 points  [gammainc alone]", tm * 1e3, tg * 1e3, "ms",
        "<= 1.5x")


def compile_bytecode() -> None:
    """Compile this checkout's ligfit to bytecode first, as ``pip install`` does for an
    installed ligfit and had done for the baseline's libraries: without it (and with
    ``PYTHONDONTWRITEBYTECODE`` set, as on the development machine) every process would
    compile ligfit's 54 modules from source, 0.14 s that no installed copy pays."""
    import compileall

    compileall.compile_dir(str(ROOT / "src" / "ligfit"), quiet=1)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3, help="runs per command (median)")
    ap.add_argument("--quick", action="store_true", help="skip the 10 M-sample rows")
    ap.add_argument("--only", default="", help="comma-separated rows: demo,startup,1M,10M,"
                    "memory,study,model")
    a = ap.parse_args()
    only = set(filter(None, a.only.split(",")))

    def want(name: str) -> bool:
        return not only or name in only

    compile_bytecode()
    print(f"python {sys.version.split()[0]}, {os.cpu_count()} CPUs, load "
          f"{os.getloadavg()[0]:.2f}; medians of {a.repeat} whole-process runs; ligfit "
          "compiled to bytecode first, as installed", flush=True)
    if want("startup"):
        bench_startup(max(a.repeat, 5))
    if want("model"):
        bench_model()
    if want("demo"):
        bench_demo(a.repeat)
    if want("1M"):
        bench_curve(1_000_000, a.repeat, memory=False)
    if not a.quick and (want("10M") or want("memory")):
        bench_curve(10_000_000, 1 if a.repeat < 3 else 2, memory=True)
    if want("study"):
        bench_study(a.repeat)


if __name__ == "__main__":
    main()
