"""A self-contained HTML report (figures embedded) of one analysed study.

The page is rendered from the Jinja2 templates in ``templates/`` with auto-escaping on, so
every value that comes from the user (specimen, group, study name, tissue, sites, metadata) is
escaped by default. This module only prepares plain values (strings and numbers); markup lives
in the templates.
"""

from __future__ import annotations

import base64
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import jinja2
import pandas as pd

from ..core.findings import counts_text, grouped
from ..core.formats import interval_text, significant
from ..datasets.literature import nearest_groups
from ..stats.groups import group_label, group_title
from .figures import SUMMARY_FIGURES, SUMMARY_REGISTRY, specimen_file_stems
from .figures.plots import curve_panels
from .repeated_figures import spaghetti_names
from .tables import LABELS, SHORT, heading, influence_table, table2_rows

if TYPE_CHECKING:  # pragma: no cover
    from ..fitting import FitResult
    from ..pipeline import AnalysisOutput

_ENV = jinja2.Environment(loader=jinja2.PackageLoader("ligfit.output", "templates"),
                          autoescape=True, undefined=jinja2.StrictUndefined,
                          keep_trailing_newline=True, trim_blocks=True, lstrip_blocks=True)


def environment() -> jinja2.Environment:
    """The Jinja2 environment of ligfit's HTML pages (package templates, auto-escaping on)."""
    return _ENV


def png_data_uri(figs: Mapping[str, bytes], name: str) -> str:
    """``data:`` URI of figure ``name``.png, or an empty string when it was not drawn."""
    data = figs.get(f"{name}.png")
    if not data:
        return ""
    return "data:image/png;base64," + base64.b64encode(data).decode("ascii")


#: the format of :func:`table` for significant digits (:func:`~ligfit.core.formats.significant`)
SIG = "sig"


def table(df: pd.DataFrame, fmt: Mapping[str, str] | None = None, cls: str = "") -> dict[str, Any]:
    """A DataFrame as plain strings for the ``table`` macro (floats formatted, NaN as '–')."""
    fmt = fmt or {}
    rows = []
    for _, r in df.iterrows():
        cells = []
        for c in df.columns:
            v = r[c]
            if isinstance(v, float):
                f = fmt.get(c, ".4g")
                cells.append("–" if pd.isna(v) else significant(v) if f == SIG
                              else format(v, f))
            else:
                cells.append(str(v))
        rows.append(cells)
    return {"columns": [str(c) for c in df.columns], "rows": rows, "cls": cls}


def _pmatrix(o: AnalysisOutput) -> dict[str, Any] | None:
    pw = o.pairwise
    if pw.empty:
        return None
    pairs = list(dict.fromkeys(zip(pw["group_a"], pw["group_b"], strict=True)))
    rows = []
    for prop in dict.fromkeys(pw["property"]):
        cells: list[dict[str, Any] | None] = []
        for a, b in pairs:
            m = pw[(pw["property"] == prop) & (pw["group_a"] == a) & (pw["group_b"] == b)]
            if len(m) and pd.notna(m["p"].iloc[0]):
                p = float(m["p"].iloc[0])
                cells.append({"p": f"{p:.3f}", "U": f"{float(m['U'].iloc[0]):g}",
                              "sig": p < 0.05})
            else:
                cells.append(None)
        rows.append({"label": LABELS.get(prop, prop), "cells": cells})
    gcol = o.study.group_column
    return {"pairs": [f"{group_label(str(a), gcol)} vs {group_label(str(b), gcol)}"
                      for a, b in pairs], "rows": rows}


def _ci(ci: Any) -> str:
    """An interval as text; an open end (the data do not bound it) reads 'open'."""
    return interval_text(ci) if ci else "–"


def _params(res: FitResult) -> list[dict[str, Any]]:
    rows = []
    for name, p in res.parameters.items():
        if p.get("fixed"):
            rows.append({"name": name, "value": f"{p['value']:.4g}", "fixed": True,
                         "unit": p["unit"]})
            continue
        rows.append({"name": name, "value": f"{p['value']:.4g}", "fixed": False,
                     "stderr": f"{p['stderr']:.3g}",
                     "ci": f"{_ci(p.get('ci95'))} ({p.get('ci_method', '')}"
                           + (f", {p.get('scale', '')} scale)" if p.get("ci_method")
                              != "profile" else ")"),
                     "white": _ci(p.get("asymptotic_ci95")),
                     "profile": _ci(p.get("profile_ci95")),
                     "boot": _ci(p.get("bootstrap_ci95"))
                             + (f" ({p.get('bootstrap_method').split(' ')[0]})"
                                if p.get("bootstrap_method") else ""),
                     "at_bound": p.get("at_bound") or "", "unit": p["unit"]})
    return rows


def _fit_notes(o: AnalysisOutput) -> dict[str, Any]:
    """Samples and origin of the main fit, per-curve origins, paper-fit warnings, notes."""
    res = o.fit
    origin = str(res.settings.origin)
    origins = None
    if origin != "recorded":
        rows = [{"curve": c["specimen"], "rate (1/s)": c["strain_rate_per_s"], "n": c.get("n"),
                 "R²": c.get("r2"), "origin (mm)": c.get("origin_mm"),
                 "± SE (mm)": c.get("origin_stderr_mm")} for c in res.curves]
        origins = table(pd.DataFrame(rows), {"R²": ".4f", "origin (mm)": ".3f",
                                             "± SE (mm)": ".3f", "rate (1/s)": "g"})
    paper = list(o.fit_paper.warnings) if o.fit_paper is not None else []
    return {"samples": str(res.settings.samples or ""), "origin": origin,
            "origins": origins, "paper_warnings": paper,
            "identifiability": str((res.identifiability or {}).get("statement", "")),
            "notes": [n for n in getattr(o, "fit_notes", ()) if n]}


def _combinations(res: FitResult) -> list[dict[str, str]]:
    return [{"expression": c["expression"], "value": f"{c['value']:.4g}",
             "stderr": f"{c['stderr']:.3g}", "relative": f"{c['relative_stderr'] * 100:.2g}"}
            for c in (res.combinations or [])]


def _literature(o: AnalysisOutput) -> dict[str, Any] | None:
    if o.literature is None:
        return None
    rows = []
    for g in o.study.groups:
        try:
            near = nearest_groups(o.literature, float(g), "FATC", 2,
                                  exclude_study="Marieswaran")
        except ValueError:
            continue
        for r in near.to_dict("records"):
            rows.append({"this group": group_label(g, o.study.group_column), "study": r["study"],
                         "rate (1/s)": r["strain_rate_per_s"], "sample": r["sample_type"],
                         "age group": r["age_group"], "age (years)": r.get("age_years"),
                         "orientation": r.get("orientation"), "sex": r.get("sex"), "n": r["n"],
                         "failure force (N)": r["failure_force_N"],
                         "stiffness (N/mm)": r["stiffness_N_per_mm"]})
    df = pd.DataFrame(rows)
    # the columns that tell the rows apart; a column no row fills is left out
    df = df[[c for c in df.columns if df[c].astype(str).str.strip().replace(
        {"nan": "", "None": ""}).ne("").any()]]
    # cell by cell: fillna with text on a float column is deprecated in pandas 3 (an error
    # in 4), and on object columns pandas 2.2 warns that it downcasts (a small table)
    shown = df.map(lambda v: "–" if v is None or (isinstance(v, float) and v != v) else v)
    return {"table": table(shown, {"failure force (N)": ".0f", "stiffness (N/mm)": ".0f"})}


PROPERTY_TABLE_COLUMNS = ["specimen", "strain_rate_per_s", "rupture_site", "failure_force_N",
                          "failure_elongation_mm", "stiffness_N_per_mm", "energy_to_failure_Nmm",
                          "failure_stress_MPa", "failure_strain", "youngs_modulus_MPa",
                          "strain_energy_density_mJ_per_mm3", "linear_start_mm",
                          "linear_end_mm", "linear_method"]


def _properties_table(o: AnalysisOutput) -> dict[str, Any]:
    ptab = o.properties[[c for c in PROPERTY_TABLE_COLUMNS if c in o.properties.columns]].copy()
    region = [f"{significant(a, 3)}–{significant(b, 3)}" for a, b in
              zip(ptab.pop("linear_start_mm"), ptab.pop("linear_end_mm"), strict=True)]
    ptab.insert(len(ptab.columns) - 1, "linear region (mm)", region)
    ptab["strain_rate_per_s"] = ptab["strain_rate_per_s"].map(lambda v: f"{v:g}")
    if "exclude_reason" in o.properties.columns and o.properties["excluded"].astype(bool).any():
        ptab.insert(1, "excluded", o.properties["exclude_reason"].fillna("").astype(str))
    ptab = ptab.rename(columns=SHORT)
    # significant digits, not fixed decimals: a sub-newton force is not "0.0"
    return table(ptab, {"ε_f": SIG, "F_f (N)": SIG, "ΔL_f (mm)": SIG, "k (N/mm)": SIG,
                        "W (N·mm)": SIG, "σ_f (MPa)": SIG, "E (MPa)": SIG,
                        "u (mJ/mm³)": SIG})


def _table2(o: AnalysisOutput) -> dict[str, Any]:
    rows = table2_rows(o.summary, o.kruskal)
    groups = list(dict.fromkeys(str(g) for g in o.summary["group"]))
    heads = [group_label(g, o.study.group_column) for g in groups]
    return {"columns": ["property", *heads, "Kruskal–Wallis H", "p"], "cls": "cell",
            "rows": [[LABELS.get(r["property"], r["property"]),
                      *("\n".join(r["cells"][g]) for g in groups), r["H"], r["p"]]
                     for r in rows]}


def _specimen_panels(o: AnalysisOutput, figures: Mapping[str, bytes]) -> list[dict[str, Any]]:
    """QA figures as small multiples: one block per group (group order), sheet order within."""
    st = o.study
    stems = specimen_file_stems([s.id for s in st.specimens])
    out = []
    for g in st.groups:
        panels = []
        for sp in st.specimens:
            if sp.group != g:
                continue
            panels.append({"id": sp.id, "excluded": sp.excluded, "reason": sp.exclude_reason,
                           "src": png_data_uri(figures, f"specimens/{stems[sp.id]}"),
                           "href": f"figures/specimens/{stems[sp.id]}.png"})
        if any(p["src"] for p in panels):
            out.append({"label": group_label(g, st.group_column), "panels": panels})
    return out


def context(o: AnalysisOutput, figures: Mapping[str, bytes], files: Iterable[str | Path],
            prepared: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """The values the report template shows (plain strings and numbers, not markup);
    ``prepared``: :func:`figure_free_context` of ``o``, when already computed."""
    base = figure_free_context(o) if prepared is None else prepared
    return {**base, **_figure_context(o, figures, files)}


def _figure_context(o: AnalysisOutput, figures: Mapping[str, bytes],
                    files: Iterable[str | Path]) -> dict[str, Any]:
    """The values of :func:`context` that need the figures and the file list."""
    return {
        "specimen_groups": _specimen_panels(o, figures),
        "figs": {k: png_data_uri(figures, k) for k in (*SUMMARY_FIGURES, "validation")},
        "alt": {f.name: f.alt for f in SUMMARY_REGISTRY},
        "files": [str(f) for f in files if not str(f).startswith("figures")],
        "repeated_figs": [png_data_uri(figures, k) for k in spaghetti_names(o)
                          if f"{k}.png" in figures],
    }


def report_checks(o: AnalysisOutput) -> list[str]:
    """Every finding of the run as one line each (``"C3, C4: message — fix"``), problems
    first: what the Checks box folds under "every finding" and ``--verbose`` prints.

    One source: :attr:`AnalysisOutput.findings` holds the analysis's warnings and the fit's
    R² < 0 note of each curve, the same :func:`~ligfit.output.figures.specimen_notes` the
    QA figures list, so that the box never says "No warnings" beside a figure that carries
    one."""
    return [f.line() for f in o.findings]


#: the curves figure's caption, one sentence per panel it has
CURVE_CAPTIONS = {
    "loading": "Ramps: force against elongation from the load-bearing zero; ▼ failure point "
               "(failure tests only).",
    "relaxation": "Relaxation: force over its peak against time since the peak (log axis), "
                  "the two-term Prony fit dashed.",
    "loops": "Load–unload and cyclic: force against recorded elongation, each cycle's "
             "hysteresis (loading minus unloading energy) shaded.",
}


def curves_caption(panels: Sequence[str]) -> str:
    """The caption of the curves figure for its ``panels`` (:func:`curve_panels`)."""
    return " ".join(CURVE_CAPTIONS[p] for p in panels or ["loading"])


#: kinds the Checks box leaves to its "Excluded specimens" list (one place for each)
EXCLUSION_KINDS = ("excluded", "could-not-analyse", "could-not-read")


def checks_box(o: AnalysisOutput) -> dict[str, Any]:
    """The Checks box: one line per kind of finding (:func:`~ligfit.core.findings.grouped`),
    problems shown, notes and info folded; each line with the findings it merges."""
    order = [sp.id for sp in o.study.specimens]
    groups = [g for g in grouped(o.findings, order) if g.kind not in EXCLUSION_KINDS]

    def rows(sev: Sequence[str]) -> list[dict[str, Any]]:
        return [{"text": g.text, "kind": g.kind, "severity": g.severity,
                 "each": [f.line() for f in g.findings] if len(g.findings) > 1 else []}
                for g in groups if g.severity in sev]

    return {"problems": rows(("problem",)), "notes": rows(("note", "info")),
            "counts": counts_text(groups), "n_findings": len(o.findings),
            "every": report_checks(o)}


def _repeated(o: AnalysisOutput) -> dict[str, Any] | None:
    """The report's repeated-measures section: ramps.csv, Friedman, Wilcoxon, mixed model."""
    ramps = getattr(o, "ramps", None)
    if (ramps is None or not len(ramps)) and getattr(o, "friedman", None) is None:
        return None
    # every key the template reads is present (a study with subjects but no ramps records
    # has no ramps table: None, not missing)
    out: dict[str, Any] = {"notes": list(getattr(o, "repeated_notes", ())), "ramps": None,
                           "friedman": None, "wilcoxon": None, "mixed": None}
    if ramps is not None and len(ramps):
        cols = [c for c in ("specimen", "ramp", "strain_rate_per_s", "rate_level", "final",
                            "peak_force_N", "peak_strain", "stiffness_N_per_mm",
                            "youngs_modulus_MPa", "energy_Nmm") if c in ramps.columns]
        out["ramps"] = table(ramps[cols], {"strain_rate_per_s": ".3g", "peak_strain": ".4f"})
    if o.friedman is not None:
        out["friedman"] = table(o.friedman[["table", "property", "chi2", "df", "p", "method",
                                            "kendall_w", "n", "k"]],
                                {"chi2": ".3f", "p": ".3f", "kendall_w": ".3f"})
    if o.wilcoxon is not None:
        out["wilcoxon"] = table(o.wilcoxon[["table", "property", "rate_a", "rate_b", "W", "n",
                                            "p", "method", "correction"]],
                                {"W": ".1f", "p": ".3f"})
    if o.mixed_model is not None:
        out["mixed"] = table(o.mixed_model[["table", "property", "rate_exponent", "ci95_low",
                                            "ci95_high", "n_specimens", "n_observations"]],
                             {"rate_exponent": ".4f", "ci95_low": ".4f", "ci95_high": ".4f"})
    return out


def figure_free_context(o: AnalysisOutput) -> dict[str, Any]:
    """The values of :func:`context` that need neither the figures nor the file list: an
    analysis computes them while its figures are still being drawn (and compiles the
    template once, too)."""
    _ENV.get_template("report.html.j2")
    st = o.study
    res = o.fit
    sites = None
    if len(o.sites):
        t = o.site_tests
        st_tab = o.sites.reset_index()
        st_tab = st_tab.rename(columns={st_tab.columns[0]: heading(str(st_tab.columns[0]))})
        sites = {"table": table(st_tab),
                 "ffh_p": f"{t.get('fisher_freeman_halton_p', float('nan')):.3f}",
                 "chi2": f"{t.get('chi2', float('nan')):.3f}",
                 "chi2_df": f"{t.get('chi2_df', 0):g}",
                 "chi2_p": f"{t.get('chi2_p', float('nan')):.3f}"}
    loro = None
    if len(o.loro):
        lt = o.loro[["held_out_group", "n_curves", "r2", "rmse_N", "nrmse", "train_r2"]]
        loro = table(lt, {"r2": ".3f", "rmse_N": SIG, "nrmse": ".3f", "train_r2": ".3f"})
        loro["columns"] = [heading(c) for c in loro["columns"]]
    comparison = None
    if len(o.comparison):
        comparison = table(o.comparison, {"aic": ".1f", "bic": ".1f", "r2": ".3f",
                                          "rmse_N": SIG, "held_out_nrmse_mean": ".3f",
                                          "held_out_rmse_N_mean": SIG})
        comparison["columns"] = [heading(c) for c in comparison["columns"]]
    kept = st.included()
    counts = {g: sum(1 for s in kept.specimens if s.group == g) for g in kept.groups}
    methods = o.properties["linear_method"].value_counts().to_dict()
    return {
        "title": st.name or Path(st.source).stem,
        "n_specimens": len(st), "tissue": st.tissue or "not stated",
        "group_column": st.group_column, "synthetic": st.synthetic,
        "groups": [{"label": group_label(g, st.group_column), "n": n}
                   for g, n in counts.items()],
        "group_title": group_title(st.group_column),
        "checks": checks_box(o),
        "excluded": [{"id": s.id, "group": group_label(s.group, st.group_column),
                      "reason": s.exclude_reason} for s in st.excluded_specimens],
        "linear_methods": ", ".join(f"{k} ({v})" for k, v in methods.items()),
        "curves_caption": curves_caption(curve_panels(kept)),
        "properties": _properties_table(o), "table2": _table2(o),
        "mwu_method": "; ".join(dict.fromkeys(o.pairwise["method"].dropna().astype(str))),
        "correction": str(o.pairwise["correction"].iloc[0]) if len(o.pairwise) else "",
        "pmatrix": _pmatrix(o), "sites": sites,
        "model": res.model.name, "r2": f"{res.goodness['r2']:.3f}",
        "rmse": significant(res.goodness['rmse_N'], 3), "nrmse": f"{res.goodness['nrmse']:.3f}",
        "max_strain": f"{res.settings.max_strain:.0%}",
        "rate_definition": res.settings.rate_definition,
        "params": _params(res), "warnings": list(res.warnings), "fitinfo": _fit_notes(o),
        "combinations": _combinations(res),
        "prediction_rates": ", ".join(f"{r:g}" for r in o.prediction_rates),
        "loro": loro, "comparison": comparison, "literature": _literature(o),
        "influence": _influence(o),
        "validation": _validation(o), "repeated": _repeated(o),
        "band": f"{o.band:.0%}" if o.band is not None else None,
    }


def _influence(o: AnalysisOutput) -> dict[str, Any] | None:
    """The influence table of the report (the columns of ``influence.csv`` a reader needs:
    change in standard errors, the others' R² with and without, the robust weight) and the
    robust fit's summary; None without an influence."""
    res = o.fit
    if not res.influence:
        return None
    df = influence_table(res)
    cols = ["specimen", *[c for c in df.columns if c.startswith("delta_") and c.endswith("_se")
                          and c != "delta_r2_rest"],
            "r2_rest", "r2_rest_without", "influential", "robust_weight", "flagged"]
    df = df[[c for c in cols if c in df.columns]]
    t = table(df, {**{c: "+.2f" for c in df.columns if c.startswith("delta_")},
                   "r2_rest": ".3f", "r2_rest_without": ".3f", "robust_weight": ".2f"})
    t["columns"] = [c.replace("delta_", "Δ ").replace("_se", " (SE)") if c.startswith("delta_")
                    else {"r2_rest": "R² of the others", "r2_rest_without":
                          "R² of the others without it", "robust_weight": "robust weight",
                          "flagged": "plausibility checks"}.get(c, c) for c in t["columns"]]
    rb = res.robust
    robust = None
    if rb:
        ls = rb.get("least_squares") or {}
        full = rb.get("goodness_full_weight") or {}
        robust = {"down": ", ".join(f"{k} (weight {v:.2f})"
                                    for k, v in (rb.get("down_weighted") or {}).items()),
                  "r2_full": _fmt(full.get("r2"), ".3f"),
                  "r2_ls": _fmt((ls.get("goodness") or {}).get("r2"), ".3f"),
                  "ls_params": ", ".join(f"{k} = {_fmt(p.get('value'), '.4g')}"
                                         for k, p in (ls.get("parameters") or {}).items())}
    return {"table": t, "robust": robust,
            "n_influential": sum(1 for r in res.influence if r.get("influential"))}


def _fmt(v: Any, f: str) -> str:
    return "–" if v is None or not pd.notna(v) else format(float(v), f)


def _validation(o: AnalysisOutput) -> dict[str, Any] | None:
    v = o.validation
    if v is None:
        return None
    cols = ["strain_rate_per_s", "n_curves", "nrmse_mean", "nrmse_max", "r2_mean",
            "bias_fraction", "extrapolated"]
    if "rates_per_s" in v.per_rate.columns:  # the nominal rates merged into a distinct rate
        cols.insert(1, "rates_per_s")
    return {"source": o.study.validation, "verdict": v.verdict, "n": len(v.table),
            "per_rate": table(v.per_rate[cols], {"nrmse_mean": ".3f", "nrmse_max": ".3f",
                                                 "r2_mean": ".3f", "bias_fraction": "+.1%"})}


def render_report(o: AnalysisOutput, figures: Mapping[str, bytes],
                  files: Iterable[str | Path], prepared: Mapping[str, Any] | None = None
                  ) -> str:
    """The HTML text of the report.

    Parameters
    ----------
    o : AnalysisOutput
        What was computed.
    figures : mapping
        Figure file name (``stem.png``) -> bytes, as from
        :func:`ligfit.output.figures.analysis_figures`; PNGs are embedded.
    files : iterable of str or Path
        The output set's file names (relative), listed with links.
    prepared : mapping, optional
        :func:`figure_free_context` of ``o``, when already computed.
    """
    return _ENV.get_template("report.html.j2").render(**context(o, figures, files, prepared))
