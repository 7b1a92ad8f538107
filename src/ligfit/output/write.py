"""Output sets: every file of ``analyze``/``demo``/``stats`` rendered in memory, then written."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING

from ..io.write import atomic_write_bytes
from .figures import analysis_figures, stats_figures
from .report import render_report
from .tables import csv_bytes

if TYPE_CHECKING:  # pragma: no cover
    from ..pipeline import AnalysisOutput, StatsOutput


def analysis_files(o: AnalysisOutput, *, figures: bool = True) -> dict[str, bytes]:
    """Every output of an analysis (docs/file-formats.md): relative file name -> bytes."""
    files: dict[str, bytes] = {
        "properties.csv": csv_bytes(o.properties), "group_summary.csv": csv_bytes(o.summary),
        "kruskal_wallis.csv": csv_bytes(o.kruskal), "pairwise.csv": csv_bytes(o.pairwise)}
    if len(o.sites):
        files["rupture_sites.csv"] = csv_bytes(o.sites.reset_index())
    files["fit.json"] = (o.fit.to_json() + "\n").encode("utf-8")
    if o.fit_paper is not None:
        files["fit_paper_mode.json"] = (o.fit_paper.to_json() + "\n").encode("utf-8")
    files["predictions.csv"] = csv_bytes(o.predictions)
    files["average_curves.csv"] = csv_bytes(o.average)
    if len(o.loro):
        files["leave_one_rate_out.csv"] = csv_bytes(o.loro)
    if len(o.comparison):
        files["model_comparison.csv"] = csv_bytes(o.comparison)
    figs = analysis_figures(o) if figures else {}
    files.update({f"figures/{k}": v for k, v in figs.items()})
    files["fit_report.txt"] = (o.fit.report() + "\n").encode("utf-8")
    files["report.html"] = render_report(o, figs, list(files)).encode("utf-8")
    return files


def stats_files(s: StatsOutput, *, figures: bool = True) -> dict[str, bytes]:
    """Every output of ``ligfit stats``: relative file name -> bytes."""
    files = {"group_summary.csv": csv_bytes(s.summary), "kruskal_wallis.csv": csv_bytes(s.kruskal),
             "pairwise.csv": csv_bytes(s.pairwise), "dunn.csv": csv_bytes(s.dunn)}
    if s.sites is not None:
        files["rupture_sites.csv"] = csv_bytes(s.sites.reset_index())
    if figures:
        files.update({f"figures/{k}": v for k, v in stats_figures(s).items()})
    return files


def write_set(files: Mapping[str, bytes], out_dir: str | Path) -> list[Path]:
    """Write an output set (relative name -> bytes) into ``out_dir``."""
    d = Path(out_dir)
    return [atomic_write_bytes(d / name, data) for name, data in files.items()]
