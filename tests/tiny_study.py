"""A tiny SYNTHETIC study on disk (sheet, curves, manifest) for fast command-line tests.

The curves are generated from published-order De Vita-Slaughter parameters at constant
crosshead speed, then drop to zero (a failure); they are not measurements.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

import ligfit

TRUE = ligfit.DeVitaSlaughter(alpha=1.14, beta=2.0, K_MPa=1000.0, eta_MPa_s=70.0)


def write_tiny_study(folder: Path, rates: tuple[float, ...] = (0.01, 0.1),
                     per_rate: int = 2, n: int = 60, manifest: str = "",
                     study_keys: str = 'name = "SYNTHETIC tiny study"\nsynthetic = true\n'
                     ) -> Path:
    """Write ``specimens.csv``, ``curves/*.csv`` and ``study.toml`` (``[study]`` with
    ``study_keys``, then the extra manifest text ``manifest``) into ``folder``; returns the
    manifest's path.

    Each SYNTHETIC curve: ``n`` samples up to 35 % strain, then five samples at 2 % of the
    peak force (a clear failure drop); area 50 mm², length 30 mm (+1 mm per specimen).
    """
    (folder / "curves").mkdir(parents=True, exist_ok=True)
    rows = ["specimen,file,strain_rate_per_s,length_mm,area_mm2,rupture_site,data"]
    k = 0
    for rate in rates:
        for i in range(per_rate):
            L, A = 30.0 + k, 50.0
            sim = ligfit.simulate(TRUE, ligfit.ConstantCrosshead(rate, max_strain=0.35, n=n),
                                  area_mm2=A, length_mm=L)
            t, x, F = sim.time_s, sim.elongation_mm, sim.force_N
            dt = float(t[1] - t[0])
            tail = np.arange(1, 6)
            t = np.concatenate([t, t[-1] + dt * tail])
            x = np.concatenate([x, x[-1] + (x[1] - x[0]) * tail])
            F = np.concatenate([F, np.full(5, 0.02 * F.max())])
            sid = f"S{k + 1}"
            lines = ["time_s,elongation_mm,force_N"] + [
                f"{a:.6f},{b:.6f},{c:.6f}" for a, b, c in zip(t, x, F, strict=True)]
            (folder / "curves" / f"{sid}.csv").write_text("\n".join(lines) + "\n")
            rows.append(f"{sid},curves/{sid}.csv,{rate:g},{L:g},{A:g},{'FI' if i else 'MS'},"
                        "SYNTHETIC")
            k += 1
    (folder / "specimens.csv").write_text("\n".join(rows) + "\n")
    path = folder / "study.toml"
    path.write_text('[study]\nsheet = "specimens.csv"\n' + study_keys + manifest)
    return path
