"""Speed-up of the worker pool (issue 39): whole ``ligfit`` commands with ``--jobs 1``, ``2``
and ``4``, runs alternated and paired.

Each repeat runs every job count once, in a rotated order (so a minute of load on the shared
machine falls on each count alike), and the ratio ``wall(--jobs J) / wall(--jobs 1)`` is
taken within the repeat; the medians of those paired ratios are printed with their range,
beside the median wall and CPU time (this process's children: the command and its workers).
On a 2-core machine ``--jobs 4`` measures the pool's overhead (more processes than cores).

Usage::

    python benchmarks/bench_parallel.py [--repeat 5] [--jobs 1,2,4] [--work demo,plan]
                                        [--draws 10000] [--n 200]

``demo``: ``ligfit demo`` (the bundled SYNTHETIC study: 18 curves, 4 models, 24 figures).
``plan``: ``ligfit plan`` on a population fit of the demo study, ``--draws`` simulated studies
at each n.  ``study``: ``ligfit analyze`` with figures on a SYNTHETIC study of ``--n``
specimens (``bench_2000_specimens.write_study``; ``--n 2000`` is the issue's study, minutes
per run).  The outputs of every job count are compared file by file (the manifest's time
aside) and the script fails if they differ.
"""

from __future__ import annotations

import argparse
import hashlib
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent


def _cmd(*args: str) -> list[str]:
    return [sys.executable, "-m", "ligfit", *args]


def run(argv: list[str]) -> tuple[float, float]:
    """Wall and CPU time (s) of one command (its CPU: every child process it waited for)."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t = time.perf_counter()
    subprocess.run(argv, check=True, capture_output=True)
    wall = time.perf_counter() - t
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return wall, cpu


def digest(folder: Path) -> dict[str, str]:
    """sha256 of every file under ``folder`` but the outputs' manifest (its time differs)."""
    out = {}
    for p in sorted(folder.rglob("*")):
        if p.is_file() and p.name != "ligfit-outputs.json":
            out[str(p.relative_to(folder))] = hashlib.sha256(p.read_bytes()).hexdigest()
    return out


def prepare(work: str, tmp: Path, draws: int, n: int) -> tuple[list[str], str]:
    """The command of ``work`` (``--out`` and ``--jobs`` added per run) and its output kind
    (``folder`` or ``file``)."""
    from ligfit.datasets.demo import demo_study_path

    if work == "demo":
        return _cmd("demo", "--quiet"), "folder"
    if work == "plan":
        fit = tmp / "population-fit.json"
        if not fit.exists():
            subprocess.run(_cmd("fit", str(demo_study_path()), "--population",
                                "--out", str(fit), "--quiet", "--jobs", "1"),
                           check=True, capture_output=True)
        return _cmd("plan", str(fit), "--rates", "0.01,1", "--strain", "0.1",
                    "--draws", str(draws), "--quiet"), "file"
    if work == "study":
        sys.path.insert(0, str(HERE))
        from bench_2000_specimens import write_study

        manifest = tmp / f"study{n}" / "study.toml"
        if not manifest.exists():
            manifest = write_study(tmp / f"study{n}", n)
        return _cmd("analyze", str(manifest), "--quiet"), "folder"
    raise SystemExit(f"unknown work {work!r}: demo, plan or study")


def bench(work: str, jobs: list[int], repeat: int, tmp: Path, draws: int, n: int) -> None:
    base, kind = prepare(work, tmp, draws, n)
    walls: dict[int, list[float]] = {j: [] for j in jobs}
    cpus: dict[int, list[float]] = {j: [] for j in jobs}
    ratios: dict[int, list[float]] = {j: [] for j in jobs}
    outputs: dict[int, object] = {}
    for r in range(repeat):
        order = jobs[r % len(jobs):] + jobs[:r % len(jobs)]
        this: dict[int, float] = {}
        for j in order:
            out = tmp / f"{work}-out-{j}" / ("plan.csv" if kind == "file" else "")
            argv = [*base, "--jobs", str(j), "--out", str(out)]
            wall, cpu = run(argv)
            this[j] = wall
            walls[j].append(wall)
            cpus[j].append(cpu)
            got = hashlib.sha256(out.read_bytes()).hexdigest() if kind == "file" \
                else digest(out)
            if outputs.setdefault(0, got) != got:  # 0: the first run's
                raise SystemExit(f"{work}: --jobs {j} wrote other outputs than the first run")
        for j in jobs:
            ratios[j].append(this[j] / this[jobs[0]])
    print(f"\n{work} ({repeat} paired repeats, load {os.getloadavg()[0]:.1f} at the end; "
          f"outputs identical for --jobs {', '.join(map(str, jobs))})")
    print(f"| --jobs | median wall s | median CPU s | wall / --jobs {jobs[0]} (median, range) |")
    print("|---|---|---|---|")
    for j in jobs:
        rs = ratios[j]
        print(f"| {j} | {statistics.median(walls[j]):.2f} | {statistics.median(cpus[j]):.2f} | "
              f"{statistics.median(rs):.2f} ({min(rs):.2f}–{max(rs):.2f}) |")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--jobs", default="1,2,4")
    ap.add_argument("--work", default="demo,plan")
    ap.add_argument("--draws", type=int, default=10000)
    ap.add_argument("--n", type=int, default=200)
    a = ap.parse_args()
    jobs = [int(x) for x in a.jobs.split(",")]
    print(f"{os.cpu_count()} cores; python {sys.version.split()[0]}")
    with tempfile.TemporaryDirectory() as d:
        for work in a.work.split(","):
            bench(work, jobs, a.repeat, Path(d), a.draws, a.n)


if __name__ == "__main__":
    main()
