"""The full pipeline behind ``ligfit analyze`` and ``ligfit demo``.

Everything is computed in memory first; only then are the files written, each
atomically, so bad input leaves nothing half-written.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pandas as pd

from .errors import LigfitError
from .fitting import FitResult, average_curves, compare_models, fit, leave_one_rate_out
from .io.study import Study, load_study
from .io.write import atomic_write_bytes
from .properties import PROPERTY_COLUMNS, analyze_study, properties_table, study_settings
from .stats import group_statistics, rupture_sites

DEFAULT_PREDICTION_RATES = (0.1, 1.0)
# the models of SPEC §1 compared in every report (qlv-fung is slower; fit it on request)
COMPARED_MODELS = ("devita-slaughter", "qlv", "blankevoort", "exponential")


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
    #: one analysis per specimen of ``study`` (excluded ones too), in sheet order
    analyses: list[Any] = field(default_factory=list)
    #: every warning of the run, study-level first, then per specimen (``"S3: ..."``)
    checks: list[str] = field(default_factory=list)

    @property
    def included(self) -> Study:
        """The specimens that statistics, average curves and fits used."""
        return self.study.included()


def specimen_warnings(study: Study, analyses: list[Any]) -> dict[str, list[str]]:
    """Warnings of each specimen (analysis, import and exclusion), by id in sheet order."""
    out: dict[str, list[str]] = {}
    for sp, a in zip(study.specimens, analyses, strict=True):
        w = list(a.warnings) + list(sp.curve.notes)
        if sp.excluded:
            w.insert(0, f"excluded: {sp.exclude_reason}")
        if sp.overridden:
            w.append("manual values: " + ", ".join(sp.overridden))
        if w:
            out[sp.id] = w
    return out


def run_checks(study: Study, analyses: list[Any]) -> list[str]:
    """Study-level notes, group-sanity warnings and every specimen's warnings, as sentences."""
    from .stats import group_sanity

    kept = study.included()
    checks = list(study.notes)
    checks += group_sanity([s.group for s in kept.specimens], study.group_column)
    checks += [f"{sid}: {w}" for sid, ws in specimen_warnings(study, analyses).items()
               for w in ws]
    return checks


def run(study: Study | str | Path, *, mwu: str = "exact", correction: str = "none",
        model: str | None = None, max_strain: float | None = None,
        prediction_rates: tuple[float, ...] | None = None, figures: bool = True,
        compare: bool = True, progress: bool = False, log: Any = None) -> AnalysisOutput:
    """Properties, statistics, fit, predictions, validation and figures for one study."""
    say = log or (lambda msg: None)
    full = study if isinstance(study, Study) else load_study(study, progress=progress)
    say(f"read {len(full)} specimens from {full.source}")
    all_analyses = analyze_study(full, study_settings(full), progress=progress)
    all_props = properties_table(full, analyses=all_analyses)
    say("computed per-specimen properties")
    # excluded specimens are analysed and shown, but statistics, averages and fits use the rest
    st = full.included()
    if not len(st):
        raise LigfitError(f"{full.source}: every specimen is excluded; keep at least one "
                          "(empty or 'no' in the exclude column)")
    if len(st) < len(full):
        say(f"left out {len(full) - len(st)} excluded specimen(s): "
            + ", ".join(s.id for s in full.excluded_specimens))
    analyses = [a for sp, a in zip(full.specimens, all_analyses, strict=True) if not sp.excluded]
    props = all_props[~all_props["excluded"].astype(bool)].reset_index(drop=True)
    gcol = st.group_column
    cols = [c for c in PROPERTY_COLUMNS if c in props.columns]
    if len(st.groups) >= 2:
        summary, kw, pw = group_statistics(props, gcol, cols, mwu=mwu, correction=correction,
                                           order=st.groups)
        say("computed group statistics")
    else:  # one group: descriptives only, nothing to compare
        from .stats import describe

        summary = pd.DataFrame([{"property": c, "group": st.groups[0],
                                 **describe(props[c].to_numpy(float))} for c in cols])
        kw = pd.DataFrame(columns=["property", "H", "df", "p"])
        pw = pd.DataFrame(columns=["property", "group_a", "group_b", "U", "p", "method"])
        say("one group only: descriptives written, no between-group tests")
    has_sites = props["rupture_site"].astype(str).str.strip().ne("").any()
    sites, site_tests = rupture_sites(props, gcol) if has_sites and len(st.groups) >= 2 \
        else (pd.DataFrame(), {})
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
    lit = None
    if st.tissue.upper() == "ACL":
        from .datasets.literature import load_literature

        lit = load_literature(st.report.get("literature"))
    out = AnalysisOutput(full, all_props, summary, kw, pw, sites, site_tests, res, res_paper,
                         avg, predictions, pd.DataFrame(), pd.DataFrame(), rates, literature=lit,
                         analyses=all_analyses, checks=run_checks(full, all_analyses))
    if len(st.groups) > 2:
        out.loro = leave_one_rate_out(st, mname, analyses=analyses, max_strain=ms,
                                      max_points_per_curve=200)
        if compare:  # the main model's validation (same settings) is reused, not redone
            out.comparison = compare_models(st, COMPARED_MODELS, analyses=analyses,
                                            max_strain=ms, max_points_per_curve=200,
                                            loro_done={mname: out.loro})
        say("validated by leave-one-rate-out and compared models")
    if figures:
        out.figures = make_figures(out, all_analyses)
        say(f"drew {len(out.figures) // 2} figures")
    return out


def make_figures(o: AnalysisOutput, analyses: list[Any]) -> dict[str, bytes]:
    from . import plots

    plt = plots.pyplot()
    figs: dict[str, bytes] = {}
    gcol = o.study.group_column
    kept = o.included
    kept_an = [a for sp, a in zip(o.study.specimens, analyses, strict=True) if not sp.excluded]
    kept_props = o.properties[~o.properties["excluded"].astype(bool)]
    fig, axes = plt.subplots(2, 4, figsize=(15, 7), constrained_layout=True)
    for ax, prop in zip(axes.flat, PROPERTY_COLUMNS, strict=True):
        plots.plot_property(kept_props, prop, gcol, o.pairwise, kept.groups, ax=ax)
    figs.update(plots.save(fig, "properties"))
    if len(o.sites):
        figs.update(plots.save(plots.plot_rupture_sites(o.sites, gcol), "rupture_sites"))
    figs.update(plots.save(plots.plot_curves(kept, kept_an), "curves"))
    fig, axes = plt.subplots(1, 2, figsize=(11, 4), constrained_layout=True)
    plots.plot_fit(o.average, o.fit_paper or o.fit, kept, ax=axes[0])
    plots.plot_predictions(o.fit, o.prediction_rates, o.fit.settings["max_strain"], ax=axes[1])
    figs.update(plots.save(fig, "fit"))
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.8), constrained_layout=True,
                             width_ratios=[1.5, 1])
    plots.plot_residuals(o.fit, ax=axes[0], group_by=gcol)
    plots.plot_correlation(o.fit, ax=axes[1])
    figs.update(plots.save(fig, "fit_diagnostics"))
    if o.literature is not None:
        fig, axes = plt.subplots(2, 3, figsize=(14, 7.5), constrained_layout=True)
        for ax, prop in zip(axes.flat, ("failure_force_N", "stiffness_N_per_mm",
                                        "energy_to_failure_Nmm", "failure_stress_MPa",
                                        "youngs_modulus_MPa", "strain_energy_density_mJ_per_mm3"),
                            strict=True):
            plots.plot_literature(o.literature, prop, o.summary, gcol,
                                  "this study (SYNTHETIC)" if o.study.synthetic else
                                  "this study", ax=ax, legend=False)
        handles: dict[str, Any] = {}
        for ax in axes.flat:
            for h, lab in zip(*ax.get_legend_handles_labels(), strict=True):
                handles.setdefault(lab, h)
        fig.legend(handles.values(), handles.keys(), loc="outside lower center", ncol=5,
                   frameon=False, fontsize=8)
        fig.suptitle("Published human ACL groups (mean ± spread; spreads mix SD and SEM as "
                     "published) and this study (mean ± SEM)", fontsize=9)
        figs.update(plots.save(fig, "literature"))
    return figs


def write(o: AnalysisOutput, out_dir: str | Path) -> list[Path]:
    """Write every output of SPEC §6 into ``out_dir``.

    Everything, the report included, is rendered in memory first; only then is each file
    written atomically, so a failure leaves no half-written set behind.
    """
    from .report import render_report

    def csv(df: pd.DataFrame) -> bytes:
        return df.to_csv(index=False, lineterminator="\n").encode("utf-8")

    files: dict[str, bytes] = {
        "properties.csv": csv(o.properties), "group_summary.csv": csv(o.summary),
        "kruskal_wallis.csv": csv(o.kruskal), "pairwise.csv": csv(o.pairwise)}
    if len(o.sites):
        files["rupture_sites.csv"] = csv(o.sites.reset_index())
    files["fit.json"] = (o.fit.to_json() + "\n").encode("utf-8")
    if o.fit_paper is not None:
        files["fit_paper_mode.json"] = (o.fit_paper.to_json() + "\n").encode("utf-8")
    files["predictions.csv"] = csv(o.predictions)
    files["average_curves.csv"] = csv(o.average)
    if len(o.loro):
        files["leave_one_rate_out.csv"] = csv(o.loro)
    if len(o.comparison):
        files["model_comparison.csv"] = csv(o.comparison)
    files.update({f"figures/{k}": v for k, v in o.figures.items()})
    files["fit_report.txt"] = (o.fit.report() + "\n").encode("utf-8")
    files["report.html"] = render_report(o, [Path(k) for k in files]).encode("utf-8")
    d = Path(out_dir)
    written = [atomic_write_bytes(d / name, data) for name, data in files.items()]
    o.files = [str(p) for p in written]
    return written


def read_table(path: str | Path) -> pd.DataFrame:
    """A per-specimen CSV table, with a ligfit error for a missing or unreadable file."""
    from .errors import InputFileError

    try:
        return pd.read_csv(path)
    except FileNotFoundError:
        raise InputFileError(path, "the table does not exist", "check the path") from None
    except (pd.errors.ParserError, pd.errors.EmptyDataError, UnicodeDecodeError) as exc:
        raise InputFileError(path, f"is not a readable CSV ({exc.__class__.__name__})",
                             "give a per-specimen CSV table with a header row") from None


def stats_outputs(df: pd.DataFrame, group_by: str, *, mwu: str = "exact",
                  correction: str = "none", labels: dict[str, str] | None = None,
                  figures: bool = True) -> tuple[dict[str, bytes], str]:
    """Files of ``ligfit stats`` (name -> bytes) and a Table-2-like text table."""
    from itertools import combinations

    from .stats import dunn, group_labels, group_order, group_unit

    df, _ = stats_table(df, group_by)
    if labels:
        df = df.copy()
        df[group_by] = group_labels(df[group_by]).map(lambda g: labels.get(g, g))
    s, kw, pw = group_statistics(df, group_by, mwu=mwu, correction=correction)

    def csv(d: pd.DataFrame) -> bytes:
        return d.to_csv(index=False, lineterminator="\n").encode("utf-8")

    files = {"group_summary.csv": csv(s), "kruskal_wallis.csv": csv(kw),
             "pairwise.csv": csv(pw)}
    dunn_rows = []
    for prop in dict.fromkeys(s["property"]):
        if not kw.loc[kw["property"] == prop, "H"].notna().any():
            continue  # no Kruskal-Wallis test, no post-hoc test
        m = dunn(df, group_by, prop, correction)
        for ga, gb in combinations(m.index, 2):
            dunn_rows.append({"property": prop, "group_a": ga, "group_b": gb,
                              "p": float(m.loc[ga, gb]), "correction": correction})
    files["dunn.csv"] = csv(pd.DataFrame(dunn_rows))
    tab = None
    if "rupture_site" in df.columns and group_by != "rupture_site":
        tab, _ = rupture_sites(df, group_by)
        if tab.empty:  # the column is there but no site was recorded
            tab = None
        else:
            files["rupture_sites.csv"] = csv(tab.reset_index())
    if figures:
        from . import plots

        groups = group_order(group_labels(df[group_by]).tolist())
        for prop in dict.fromkeys(s["property"]):
            for k, v in plots.save(plots.plot_property(df, prop, group_by, pw, groups),
                                   prop).items():
                files[f"figures/{k}"] = v
        if tab is not None:
            for k, v in plots.save(plots.plot_rupture_sites(tab, group_by),
                                   "rupture_sites").items():
                files[f"figures/{k}"] = v
    unit = group_unit(group_by)
    return files, format_table2(s, kw, f" {unit}" if unit and not labels else "")


def stats_table(df: pd.DataFrame, group_by: str) -> tuple[pd.DataFrame, list[str]]:
    """The rows of a per-specimen table that statistics use, and warnings about its groups.

    Rows marked ``excluded`` (a properties.csv column) are left out, as ``analyze`` does.
    """
    from .stats import group_sanity

    notes = []
    if group_by not in df.columns:
        raise LigfitError(f"group-by column '{group_by}' is not in the table (columns: "
                          f"{', '.join(map(str, df.columns))}); name an existing column")
    if "excluded" in df.columns:
        ex = df["excluded"].astype(str).str.strip().str.lower().isin({"true", "1", "yes"})
        if ex.any():
            ids = (", ".join(df.loc[ex, "specimen"].astype(str)) if "specimen" in df.columns
                   else f"{int(ex.sum())} rows")
            notes.append(f"left out {int(ex.sum())} excluded specimen(s): {ids}")
            df = df[~ex].reset_index(drop=True)
    notes += group_sanity(df[group_by].tolist(), group_by)
    return df, notes


def format_table2(summary: pd.DataFrame, kruskal: pd.DataFrame, unit: str = "") -> str:
    """Plain-text Table-2 layout: per property a 'mean ± SEM' and a 'median (min–max)' line."""
    from .plots import LABELS

    groups = list(dict.fromkeys(summary["group"]))
    w = 30
    lines = [f"{'property':<32}" + "".join(f"{g + unit:>{w}}" for g in groups)
             + f"{'H':>9}{'p':>8}"]
    for prop in dict.fromkeys(summary["property"]):
        sub = summary[summary["property"] == prop].set_index("group")
        k = kruskal[kruskal["property"] == prop]
        if len(k) and pd.notna(k["H"].iloc[0]):
            hp = f"{k['H'].iloc[0]:>9.3f}{k['p'].iloc[0]:>8.3f}"
        elif len(k):
            hp = "  " + str(k["note"].iloc[0] if "note" in k.columns else "no test")
        else:
            hp = ""
        top, bottom = [], []
        for g in groups:
            r = sub.loc[g]
            sem = f"{r['sem']:.2f}" if r["n"] > 1 else "–"
            top.append(f"{r['mean']:.2f} ± {sem}".rjust(w))
            bottom.append(f"{r['median']:.2f} ({r['min']:.2f}–{r['max']:.2f})".rjust(w))
        lines.append(f"{LABELS.get(prop, prop)[:31]:<32}" + "".join(top) + hp)
        lines.append(" " * 32 + "".join(bottom))
    return "\n".join(lines)


def table2(o: AnalysisOutput) -> pd.DataFrame:
    """Table-2-like layout: property × group cells 'mean ± SEM / median (min–max)', H, p."""
    rows = []
    for prop in dict.fromkeys(o.summary["property"]):
        s = o.summary[o.summary["property"] == prop]
        row: dict[str, Any] = {"property": prop}
        for r in s.itertuples():
            sem = f"{r.sem:.2f}" if r.n > 1 else "–"
            row[str(r.group)] = (f"{r.mean:.2f} ± {sem}\n{r.median:.2f} "
                                 f"({r.min:.2f}–{r.max:.2f})")
        k = o.kruskal[o.kruskal["property"] == prop]
        tested = len(k) and pd.notna(k["H"].iloc[0])
        row["H"] = f"{float(k['H'].iloc[0]):.3f}" if tested else (
            str(k["note"].iloc[0]) if len(k) and "note" in k.columns else "")
        row["p"] = f"{float(k['p'].iloc[0]):.3f}" if tested else ""
        rows.append(row)
    return pd.DataFrame(rows)



