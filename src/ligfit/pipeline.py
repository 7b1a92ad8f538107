"""The full pipeline behind ``ligfit analyze`` and ``ligfit demo``.

Everything is computed in memory first; only then are the files written, each
atomically, so bad input leaves nothing half-written.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pandas as pd

from .fitting import FitResult, average_curves, compare_models, fit, leave_one_rate_out
from .io.study import Study, load_study
from .io.write import atomic_write_bytes, atomic_write_text, write_csv_atomic
from .properties import (
    PROPERTY_COLUMNS,
    NoFailureDropWarning,
    analyze_study,
    properties_table,
    study_settings,
)
from .stats import group_statistics, rupture_sites

DEFAULT_PREDICTION_RATES = (0.1, 1.0)


@dataclass
class AnalysisOutput:
    """Everything ``analyze`` computed, before or after writing."""

    study: Study
    properties: pd.DataFrame
    summary: pd.DataFrame
    kruskal: pd.DataFrame
    pairwise: pd.DataFrame
    sites: pd.DataFrame
    site_tests: dict[str, float]
    fit: FitResult
    fit_paper: FitResult | None
    average: pd.DataFrame
    predictions: pd.DataFrame
    loro: pd.DataFrame
    comparison: pd.DataFrame
    prediction_rates: tuple[float, ...]
    figures: dict[str, bytes] = field(default_factory=dict)
    files: list[str] = field(default_factory=list)
    literature: pd.DataFrame | None = None


def run(study: Study | str | Path, *, mwu: str = "exact", correction: str = "none",
        model: str | None = None, max_strain: float | None = None,
        prediction_rates: tuple[float, ...] | None = None, figures: bool = True,
        compare: bool = True, progress: bool = False, log: Any = None) -> AnalysisOutput:
    """Properties, statistics, fit, predictions, validation and figures for one study."""
    say = log or (lambda msg: None)
    st = study if isinstance(study, Study) else load_study(study, progress=progress)
    say(f"read {len(st)} specimens from {st.source}")
    settings = study_settings(st)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", NoFailureDropWarning)
        analyses = analyze_study(st, settings, progress=progress)
    props = properties_table(st, analyses=analyses)
    say("computed per-specimen properties")
    gcol = st.group_column
    cols = [c for c in PROPERTY_COLUMNS if c in props.columns]
    summary, kw, pw = group_statistics(props, gcol, cols, mwu=mwu, correction=correction,
                                       order=st.groups)
    sites, site_tests = rupture_sites(props, gcol) if props["rupture_site"].astype(str).str.strip(
    ).ne("").any() else (pd.DataFrame(), {})
    say("computed group statistics")
    mname = model or st.fit.get("model", "devita-slaughter")
    ms = float(max_strain if max_strain is not None else st.fit.get("max_strain", 0.3))
    res = fit(st, mname, max_strain=ms, analyses=analyses, n_starts=3)
    res_paper = fit(st, mname, max_strain=ms, analyses=analyses, mode="paper", n_starts=3) \
        if len(st.groups) > 1 else None
    say(f"fitted {mname}: R² {res.goodness['r2']:.3f}")
    avg = average_curves(st, analyses, ms)
    rates = tuple(prediction_rates or st.report.get("prediction_rates_per_s",
                                                    DEFAULT_PREDICTION_RATES))
    tested = sorted({float(r) for r in res.settings["rates_per_s"]})
    pred_rows = []
    for r in sorted(set(tested) | set(float(x) for x in rates)):
        sim = res.predict(r, ms)
        pred_rows.append(pd.DataFrame({"strain_rate_per_s": r, "elongation_mm": sim.elongation_mm,
                                       "force_N": sim.force_N, "time_s": sim.time_s,
                                       "log_strain_rate_per_s": sim.log_strain_rate_per_s,
                                       "tested": r in tested}))
    predictions = pd.concat(pred_rows, ignore_index=True)
    loro = leave_one_rate_out(st, mname, analyses=analyses, max_strain=ms,
                              max_points_per_curve=200) \
        if len(st.groups) > 2 else pd.DataFrame()
    comparison = compare_models(st, analyses=analyses, max_strain=ms, max_points_per_curve=200) \
        if compare and len(st.groups) > 2 else pd.DataFrame()
    say("validated by leave-one-rate-out and compared models")
    lit = None
    if st.tissue.upper() == "ACL":
        from .datasets.literature import load_literature

        lit = load_literature()
    out = AnalysisOutput(st, props, summary, kw, pw, sites, site_tests, res, res_paper, avg,
                         predictions, loro, comparison, rates, literature=lit)
    if figures:
        out.figures = make_figures(out, analyses)
        say(f"drew {len(out.figures) // 2} figures")
    return out


def make_figures(o: AnalysisOutput, analyses: list[Any]) -> dict[str, bytes]:
    from . import plots

    plt = plots._plt()
    figs: dict[str, bytes] = {}
    gcol = o.study.group_column
    fig, axes = plt.subplots(2, 4, figsize=(15, 7), constrained_layout=True)
    for ax, prop in zip(axes.flat, PROPERTY_COLUMNS, strict=True):
        plots.plot_property(o.properties, prop, gcol, o.pairwise, o.study.groups, ax=ax)
    figs.update(plots.save(fig, "properties"))
    if len(o.sites):
        figs.update(plots.save(plots.plot_rupture_sites(o.sites, gcol), "rupture_sites"))
    figs.update(plots.save(plots.plot_curves(o.study, analyses), "curves"))
    fig, axes = plt.subplots(1, 2, figsize=(11, 4), constrained_layout=True)
    plots.plot_fit(o.average, o.fit_paper or o.fit, o.study, ax=axes[0])
    plots.plot_predictions(o.fit, o.prediction_rates, o.fit.settings["max_strain"], ax=axes[1])
    figs.update(plots.save(fig, "fit"))
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.8), constrained_layout=True,
                             width_ratios=[1.5, 1])
    plots.plot_residuals(o.fit, ax=axes[0])
    plots.plot_correlation(o.fit, ax=axes[1])
    figs.update(plots.save(fig, "fit_diagnostics"))
    if o.literature is not None:
        fig, axes = plt.subplots(2, 3, figsize=(15, 7), constrained_layout=True)
        for ax, prop in zip(axes.flat, ("failure_force_N", "stiffness_N_per_mm",
                                        "energy_to_failure_Nmm", "failure_stress_MPa",
                                        "youngs_modulus_MPa", "strain_energy_density_mJ_per_mm3"),
                            strict=True):
            plots.plot_literature(o.literature, prop, o.summary, gcol,
                                  "this study (SYNTHETIC)" if o.study.synthetic else
                                  "this study", ax=ax)
        figs.update(plots.save(fig, "literature"))
    return figs


def write(o: AnalysisOutput, out_dir: str | Path) -> list[Path]:
    """Write every output of SPEC §6 into ``out_dir`` (each file atomically)."""
    from .report import render_report

    d = Path(out_dir)
    d.mkdir(parents=True, exist_ok=True)
    written = [write_csv_atomic(d / "properties.csv", o.properties),
               write_csv_atomic(d / "group_summary.csv", o.summary),
               write_csv_atomic(d / "kruskal_wallis.csv", o.kruskal),
               write_csv_atomic(d / "pairwise.csv", o.pairwise)]
    if len(o.sites):
        written.append(write_csv_atomic(d / "rupture_sites.csv", o.sites.reset_index()))
    o.fit.to_json(d / "fit.json")
    written.append(d / "fit.json")
    if o.fit_paper is not None:
        o.fit_paper.to_json(d / "fit_paper_mode.json")
        written.append(d / "fit_paper_mode.json")
    written.append(write_csv_atomic(d / "predictions.csv", o.predictions))
    written.append(write_csv_atomic(d / "average_curves.csv", o.average))
    if len(o.loro):
        written.append(write_csv_atomic(d / "leave_one_rate_out.csv", o.loro))
    if len(o.comparison):
        written.append(write_csv_atomic(d / "model_comparison.csv", o.comparison))
    for name, data in o.figures.items():
        written.append(atomic_write_bytes(d / "figures" / name, data))
    atomic_write_text(d / "fit_report.txt", o.fit.report() + "\n")
    written.append(d / "fit_report.txt")
    atomic_write_text(d / "report.html", render_report(o, [p.relative_to(d) for p in written]))
    written.append(d / "report.html")
    o.files = [str(p) for p in written]
    return written


def table2(o: AnalysisOutput) -> pd.DataFrame:
    """Table-2-like layout: property × group cells 'mean ± SEM / median (min–max)', H, p."""
    rows = []
    for prop in dict.fromkeys(o.summary["property"]):
        s = o.summary[o.summary["property"] == prop]
        row: dict[str, Any] = {"property": prop}
        for r in s.itertuples():
            row[str(r.group)] = (f"{r.mean:.2f} ± {r.sem:.2f}\n{r.median:.2f} "
                                 f"({r.min:.2f}–{r.max:.2f})")
        k = o.kruskal[o.kruskal["property"] == prop]
        row["H"] = f"{float(k['H'].iloc[0]):.3f}" if len(k) else ""
        row["p"] = f"{float(k['p'].iloc[0]):.3f}" if len(k) else ""
        rows.append(row)
    return pd.DataFrame(rows)


def fmt_p(p: float) -> str:
    return "<0.001" if p < 0.001 else f"{p:.3f}"


