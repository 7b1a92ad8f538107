"""A self-contained HTML report (figures embedded) of one analysed study."""

from __future__ import annotations

import base64
import html
from pathlib import Path
from typing import TYPE_CHECKING, Any

import pandas as pd

from .plots import LABELS

if TYPE_CHECKING:  # pragma: no cover
    from .pipeline import AnalysisOutput

CSS = """
body{font-family:-apple-system,Segoe UI,Helvetica,Arial,sans-serif;margin:0;color:#1f2933;
background:#f6f7f9;line-height:1.45}
header{background:#12355b;color:#fff;padding:22px 36px}
header h1{margin:0 0 4px;font-size:24px}header p{margin:2px 0;opacity:.9}
main{max-width:1180px;margin:0 auto;padding:10px 28px 40px}
section{background:#fff;border-radius:10px;box-shadow:0 1px 3px rgba(0,0,0,.08);
margin:18px 0;padding:16px 22px}
h2{font-size:19px;margin:4px 0 10px;color:#12355b}h3{font-size:15px;margin:14px 0 6px}
table{border-collapse:collapse;font-size:12.5px;margin:6px 0 10px}
th,td{border-bottom:1px solid #e4e7eb;padding:4px 8px;text-align:right;white-space:nowrap}
th{background:#f0f3f7;text-align:center}td:first-child,th:first-child{text-align:left}
td.cell{white-space:pre-line}
.banner{background:#fff4e5;border-left:5px solid #e07a1f;padding:10px 16px;margin:16px 0;
border-radius:6px;font-weight:600}
.warn{background:#fdecea;border-left:5px solid #b03a48;padding:8px 14px;border-radius:6px}
.ok{background:#eaf6ee;border-left:5px solid #3a9d5d;padding:8px 14px;border-radius:6px}
.kpis{display:flex;gap:14px;flex-wrap:wrap}.kpi{background:#f0f3f7;border-radius:8px;
padding:10px 16px;min-width:150px}.kpi b{display:block;font-size:20px;color:#12355b}
img{max-width:100%;height:auto;display:block;margin:8px 0}
.sig{font-weight:700;color:#b03a48}.small{font-size:12px;color:#52606d}
a{color:#1b6ca8}.scroll{overflow-x:auto;max-width:100%}
"""


def _img(figs: dict[str, bytes], name: str, alt: str) -> str:
    data = figs.get(f"{name}.png")
    if not data:
        return ""
    b64 = base64.b64encode(data).decode("ascii")
    return f'<img alt="{html.escape(alt)}" src="data:image/png;base64,{b64}">'


def _table(df: pd.DataFrame, fmt: dict[str, str] | None = None, cls: str = "") -> str:
    fmt = fmt or {}
    head = "".join(f"<th>{html.escape(str(c))}</th>" for c in df.columns)
    body = []
    for _, r in df.iterrows():
        cells = []
        for c in df.columns:
            v = r[c]
            if isinstance(v, float):
                s = format(v, fmt.get(c, ".4g")) if pd.notna(v) else "–"
            else:
                s = html.escape(str(v))
            cells.append(f'<td class="{cls}">{s}</td>')
        body.append("<tr>" + "".join(cells) + "</tr>")
    return (f'<div class="scroll"><table><thead><tr>{head}</tr></thead>'
            f"<tbody>{''.join(body)}</tbody></table></div>")


SHORT = {"specimen": "specimen", "strain_rate_per_s": "rate (1/s)", "rupture_site": "site",
         "failure_force_N": "F_f (N)", "failure_elongation_mm": "ΔL_f (mm)",
         "stiffness_N_per_mm": "k (N/mm)", "energy_to_failure_Nmm": "W (N·mm)",
         "failure_stress_MPa": "σ_f (MPa)", "failure_strain": "ε_f",
         "youngs_modulus_MPa": "E (MPa)", "strain_energy_density_mJ_per_mm3": "u (mJ/mm³)",
         "linear_method": "linear-region method"}


def _pmatrix(o: AnalysisOutput) -> str:
    pw = o.pairwise
    if pw.empty:
        return ""
    pairs = list(dict.fromkeys(zip(pw["group_a"], pw["group_b"], strict=True)))
    head = "".join(f"<th>{a} vs {b}</th>" for a, b in pairs)
    rows = []
    for prop in dict.fromkeys(pw["property"]):
        cells = []
        for a, b in pairs:
            m = pw[(pw["property"] == prop) & (pw["group_a"] == a) & (pw["group_b"] == b)]
            if len(m):
                p = float(m["p"].iloc[0])
                u = float(m["U"].iloc[0])
                cls = ' class="sig"' if p < 0.05 else ""
                cells.append(f"<td{cls}>{p:.3f} <span class='small'>(U={u:g})</span></td>")
            else:
                cells.append("<td>–</td>")
        rows.append(f"<tr><td>{LABELS.get(prop, prop)}</td>{''.join(cells)}</tr>")
    return f"<table><thead><tr><th>property</th>{head}</tr></thead><tbody>{''.join(rows)}" \
           "</tbody></table>"


def _params(res: Any) -> str:
    rows = []
    for name, p in res.parameters.items():
        if p.get("fixed"):
            rows.append(f"<tr><td>{name}</td><td>{p['value']:.4g}</td><td colspan=3>fixed</td>"
                        f"<td>{p['unit']}</td></tr>")
            continue
        ci = p.get("ci95") or [float("nan")] * 2
        boot = p.get("bootstrap_ci95")
        bs = f"[{boot[0]:.4g}, {boot[1]:.4g}]" if boot else "–"
        rows.append(f"<tr><td>{name}</td><td>{p['value']:.4g}</td><td>{p['stderr']:.3g}</td>"
                    f"<td>[{ci[0]:.4g}, {ci[1]:.4g}]</td><td>{bs}</td><td>{p['unit']}</td></tr>")
    return ("<table><thead><tr><th>parameter</th><th>value</th><th>std. error</th>"
            "<th>95 % CI (asymptotic, log scale if positive)</th><th>95 % CI (bootstrap)</th>"
            "<th>unit</th></tr></thead>"
            f"<tbody>{''.join(rows)}</tbody></table>")


def _identifiability(res: Any) -> str:
    if not res.warnings:
        return '<p class="ok">All parameters are separately determined (no correlation above ' \
               '0.95, Jacobian well conditioned).</p>'
    items = "".join(f"<li>{html.escape(w)}</li>" for w in res.warnings)
    combos = ""
    if res.combinations:
        combos = "<p>What the data do determine:</p><ul>" + "".join(
            f"<li><b>{html.escape(c['expression'])}</b> = {c['value']:.4g} ± {c['stderr']:.3g}"
            f" ({c['relative_stderr'] * 100:.2g} %)</li>" for c in res.combinations) + "</ul>"
    return f'<div class="warn"><b>Identifiability.</b><ul>{items}</ul>{combos}</div>'


def _specimen_warnings(o: AnalysisOutput) -> str:
    """Plausibility, protocol and geometry warnings, one item per specimen."""
    from .properties import specimen_warnings

    lines = specimen_warnings(o.properties) if "warnings" in o.properties else []
    if not lines:
        return ""
    items = "".join(f"<li>{html.escape(w)}</li>" for w in lines)
    return f'<div class="warn"><b>Check these specimens.</b><ul>{items}</ul></div>'


def render_report(o: AnalysisOutput, files: list[Path]) -> str:
    """The HTML text of the report."""
    st = o.study
    figs = o.figures
    synth = st.synthetic
    title = html.escape(st.name or Path(st.source).stem)
    banner = ('<div class="banner">SYNTHETIC DATA — the demo curves were generated by '
              'ligfit.datasets.demo to match the published per-specimen properties of '
              'Marieswaran et al. (2021); they are not measurements.</div>') if synth else ""
    fits = o.fit
    groups = st.groups
    kpis = "".join(
        f'<div class="kpi">{html.escape(str(g))} s⁻¹<b>{(st.specimens and sum(1 for s in st.specimens if s.group == g))}</b>specimens</div>'  # noqa: E501
        for g in groups)
    pcols = ["specimen", "strain_rate_per_s", "rupture_site", "failure_force_N",
             "failure_elongation_mm", "stiffness_N_per_mm", "energy_to_failure_Nmm",
             "failure_stress_MPa", "failure_strain", "youngs_modulus_MPa",
             "strain_energy_density_mJ_per_mm3", "linear_start_mm", "linear_end_mm",
             "linear_method"]
    ptab = o.properties[[c for c in pcols if c in o.properties.columns]].copy()
    region = [f"{a:.2f}–{b:.2f}" for a, b in zip(ptab.pop("linear_start_mm"),
                                                 ptab.pop("linear_end_mm"), strict=True)]
    ptab.insert(len(ptab.columns) - 1, "linear region (mm)", region)
    ptab["strain_rate_per_s"] = ptab["strain_rate_per_s"].map(lambda v: f"{v:g}")
    ptab = ptab.rename(columns=SHORT)
    from .pipeline import table2

    t2 = table2(o)
    t2["property"] = [LABELS.get(p, p) for p in t2["property"]]
    sites = ""
    if len(o.sites):
        t = o.site_tests
        sites = (_table(o.sites.reset_index()) +
                 f"<p class='small'>Fisher–Freeman–Halton exact p = "
                 f"{t.get('fisher_freeman_halton_p', float('nan')):.3f}; χ² = "
                 f"{t.get('chi2', float('nan')):.3f} (df {t.get('chi2_df', 0):g}), p = "
                 f"{t.get('chi2_p', float('nan')):.3f}</p>" + _img(figs, "rupture_sites",
                                                                  "rupture sites per rate"))
    method = o.pairwise["method"].iloc[0] if len(o.pairwise) else ""
    loro = ""
    if len(o.loro):
        lt = o.loro[["held_out_group", "n_curves", "r2", "rmse_N", "nrmse", "train_r2"]]
        loro = ("<h3>Leave-one-rate-out validation</h3><p>Fit the other rates, predict the "
                "held-out rate's curves (each with its own area, length and measured rate).</p>"
                + _table(lt, {"r2": ".3f", "rmse_N": ".1f", "nrmse": ".3f", "train_r2": ".3f"}))
    comp = ""
    if len(o.comparison):
        comp = ("<h3>Model comparison</h3>" + _table(o.comparison, {
            "aic": ".1f", "bic": ".1f", "r2": ".3f", "rmse_N": ".1f",
            "held_out_nrmse_mean": ".3f", "held_out_rmse_N_mean": ".1f"}) +
                "<p class='small'>AIC/BIC from the curve-weighted residuals of the all-rate "
                "fit; held-out errors from leave-one-rate-out. exponential is rate-independent "
                "by definition.</p>")
    lit = ""
    if o.literature is not None:
        from .datasets.literature import nearest_groups

        rows = []
        for g in groups:
            try:
                near = nearest_groups(o.literature, float(g), "FATC", 2,
                                      exclude_study="Marieswaran")
            except ValueError:
                continue
            for r in near.itertuples():
                rows.append({"this group": f"{g} s⁻¹", "study": r.study,
                             "rate (1/s)": r.strain_rate_per_s, "sample": r.sample_type,
                             "age": r.age_group, "n": r.n, "failure force (N)": r.failure_force_N,
                             "stiffness (N/mm)": r.stiffness_N_per_mm})
        lit = ("<section><h2>Literature context (human ACL)</h2>" +
               _img(figs, "literature", "comparison with published ACL data") +
               "<p class='small'>Published groups from Table 4 of Marieswaran et al. (2021) with "
               "their primary references; spreads mix SD and SEM as published. Marker: sample "
               "type; colour: age group.</p><h3>Nearest published FATC groups by rate</h3>" +
               _table(pd.DataFrame(rows), {"failure force (N)": ".0f",
                                           "stiffness (N/mm)": ".0f"}) + "</section>")
    links = "".join(f'<li><a href="{html.escape(str(f))}">{html.escape(str(f))}</a></li>'
                    for f in files if not str(f).startswith("figures"))
    rates = ", ".join(f"{r:g}" for r in o.prediction_rates)
    analysis = o.properties["linear_method"].value_counts().to_dict()
    body = f"""
<header><h1>{title}</h1>
<p>{len(st)} specimens · tissue {html.escape(st.tissue or 'not stated')} · grouped by
{html.escape(st.group_column)} · ligfit report</p></header>
<main>{banner}
<section><h2>The study</h2><div class="kpis">{kpis}</div>
{_img(figs, "curves", "loading curves")}
<p class="small">Elongation from the load-bearing zero; ▼ failure point. Linear region method:
{html.escape(', '.join(f'{k} ({v})' for k, v in analysis.items()))}.</p></section>
<section><h2>Per-specimen properties</h2>{_specimen_warnings(o)}
{_table(ptab, {"ε_f": ".3f", "F_f (N)": ".1f",
"ΔL_f (mm)": ".2f", "k (N/mm)": ".2f", "W (N·mm)": ".0f", "σ_f (MPa)": ".2f", "E (MPa)": ".2f",
"u (mJ/mm³)": ".2f"})}
<p class="small">Linear region: elongation from the load-bearing zero over which the stiffness
was fitted (SPEC §2 relations: σ = F/A, ε = ΔL/L0, E = k·L0/A, u = W/(A·L0)).</p></section>
<section><h2>Group statistics</h2>
<p>Mean ± SEM (SD with n − 1) and median (min–max) per group; Kruskal–Wallis H with tie
correction (df = k − 1), as in the paper's Table 2.</p>
{_table(t2, cls="cell")}
{_img(figs, "properties", "properties by rate")}
<h3>Pairwise Mann–Whitney U (two-sided)</h3><p class="small">Method: {html.escape(method)};
correction: {html.escape(str(o.pairwise['correction'].iloc[0]) if len(o.pairwise) else '')}.
Red: p &lt; 0.05.</p>{_pmatrix(o)}
<h3>Rupture sites</h3>{sites}</section>
<section><h2>Model: {html.escape(fits.model.name)}</h2>
<div class="kpis"><div class="kpi">R²<b>{fits.goodness['r2']:.3f}</b>all curves</div>
<div class="kpi">RMSE<b>{fits.goodness['rmse_N']:.1f} N</b>NRMSE {fits.goodness['nrmse']:.3f}
</div><div class="kpi">cut-off<b>{fits.settings['max_strain']:.0%}</b>strain</div>
<div class="kpi">rate<b>{html.escape(fits.settings['rate_definition'])}</b>definition</div></div>
<p>One parameter set fitted to every specimen curve at once (each with its own area, length
and rate), up to {fits.settings['max_strain']:.0%} strain, each curve weighted equally.</p>
{_params(fits)}{_identifiability(fits)}
<p class="small">Asymptotic intervals treat samples along a curve as independent and are
therefore optimistic; bootstrap intervals (resampling specimens) are on request
(<code>ligfit fit --bootstrap 200</code>).</p>
{_img(figs, "fit", "average curves with model and predictions")}
<p class="small">Left: average curve ± SD per rate with the model fitted as the paper did
(average curves, study-average area, L0 = 30 mm). Right: predictions at {rates} s⁻¹ under
constant crosshead speed.</p>
{_img(figs, "fit_diagnostics", "residuals and parameter correlation")}
{loro}{comp}</section>
{lit}
<section><h2>Files</h2><ul>{links}</ul>
<p class="small">Figures (PNG and SVG) are in <code>figures/</code>. Statistics conventions:
SPSS (SEM n − 1; KW tie-corrected; Mann–Whitney exact = 2·P(U ≤ floor(U)) untied).</p>
</section></main>"""
    # marks broken images on the body (read by the browser test, harmless for readers)
    check = ("<script>addEventListener('load',()=>{const i=[...document.images];"
             "document.body.dataset.images=i.length;document.body.dataset.brokenImages="
             "i.filter(x=>!(x.complete&&x.naturalWidth>0)).length;});</script>")
    return (f"<!doctype html><html lang='en'><head><meta charset='utf-8'><title>{title} — "
            f"ligfit</title><style>{CSS}</style></head><body>{body}{check}</body></html>\n")
