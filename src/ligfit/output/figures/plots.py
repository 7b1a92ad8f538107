"""The plot functions of the summary figures (properties, rupture sites, curves, fit,
predictions, residuals, correlation, literature) and of a validation.

Every plot function takes ``ax=None`` and returns the axes.
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import numpy as np
import pandas as pd

from ...core.constants import DEFAULT_MAX_STRAIN
from ...io.segments import record_protocol
from ...models.loading import ConstantCrosshead
from ...predict.forecast import predict
from ...predict.prediction import prediction_table
from ...properties.protocols import hold_prony, specimen_cycles
from ...stats.groups import group_labels, group_order, group_title
from ..tables import LABELS
from .style import (
    COLORS,
    _ax,
    group_label,
    group_tick_labels,
    plain_log_x,
    plain_text,
    pyplot,
    sequential_colors,
    set_group_ticks,
    tick_label,
)

if TYPE_CHECKING:  # pragma: no cover
    from matplotlib.axes import Axes

    from ...fitting import FitResult


def _points_and_means(ax: Axes, data: Sequence[np.ndarray]) -> None:
    """Every specimen as a jittered point and every group's mean ± SEM (a diamond beside the
    box), each one artist for all groups: drawing is per artist, and 3 groups x 8
    properties as separate artists cost twice the time."""
    rng = np.random.default_rng(0)
    jitter = [rng.uniform(-0.12, 0.12, len(d)) for d in data]  # same draws as one per group
    px = np.concatenate([i + j for i, j in enumerate(jitter)]) if data else np.array([])
    py = np.concatenate(data) if data else np.array([])
    pc = [c for d, c in zip(data, COLORS * 4, strict=False) for _ in range(len(d))]
    if len(py):
        ax.scatter(px, py, s=18, c=pc, zorder=3, edgecolor="white", linewidth=0.5)
    have = [i for i, d in enumerate(data) if len(d)]
    if have:
        means = [data[i].mean() for i in have]
        sems = [data[i].std(ddof=1) / np.sqrt(len(data[i])) if len(data[i]) > 1 else 0.0
                for i in have]
        ax.errorbar(np.asarray(have) + 0.32, means, yerr=sems, fmt="D", color="black", ms=4,
                    capsize=3, lw=1, linestyle="none")


def _significance_brackets(ax: Axes, pairwise: pd.DataFrame, prop: str,
                           groups: Sequence[str], data: Sequence[np.ndarray],
                           alpha_level: float) -> None:
    """A bracket with stars and p above each two groups whose pairwise test of ``prop`` has
    p < ``alpha_level`` (``*`` < 0.05, ``**`` < 0.01, ``***`` < 0.001), stacked, the y axis
    raised to hold them."""
    sub = pairwise[(pairwise["property"] == prop) & (pairwise["p"] < alpha_level)]
    allv = np.concatenate([d for d in data if len(d)]) if any(len(d) for d in data) else \
        np.array([0.0, 1.0])
    top, span = allv.max(), np.ptp(allv) or 1.0
    level = 0
    for r in sub.itertuples():
        i, j = groups.index(str(r.group_a)), groups.index(str(r.group_b))
        y = top + span * (0.08 + 0.11 * level)
        ax.plot([i, i, j, j], [y - span * 0.02, y, y, y - span * 0.02], color="black", lw=0.9)
        stars = "***" if r.p < 0.001 else "**" if r.p < 0.01 else "*"
        ax.text((i + j) / 2, y, f"{stars} p={r.p:.3f}", ha="center", va="bottom",
                fontsize=7)
        level += 1
    ax.set_ylim(top=top + span * (0.15 + 0.11 * level))


@plain_text
def plot_property(properties: pd.DataFrame, prop: str, group_by: str,
                  pairwise: pd.DataFrame | None = None, groups: Sequence[str] | None = None,
                  ax: Axes | None = None, alpha_level: float = 0.05) -> Axes:
    """Box plot per group with every specimen as a point and brackets for p < ``alpha_level``."""
    ax = _ax(ax)
    lab = group_labels(properties[group_by])
    groups = list(groups) if groups else group_order(lab.tolist())
    data = [pd.to_numeric(properties.loc[lab == g, prop], errors="coerce").dropna().to_numpy()
            for g in groups]
    pos = np.arange(len(groups))
    bp = ax.boxplot(data, positions=pos, widths=0.55, patch_artist=True, showfliers=False,
                    medianprops={"color": "black"})
    for patch, c in zip(bp["boxes"], COLORS, strict=False):
        patch.set_facecolor(c)
        patch.set_alpha(0.25)
    _points_and_means(ax, data)
    set_group_ticks(ax, pos, group_tick_labels(groups, group_by))
    ax.set_xlabel(group_title(group_by), fontsize=8)
    ax.set_ylabel(LABELS.get(prop, prop))
    ax.spines[["top", "right"]].set_visible(False)
    if pairwise is not None and len(pairwise):
        _significance_brackets(ax, pairwise, prop, groups, data, alpha_level)
    ax.set_title("box: median & quartiles; ◆ mean ± SEM", fontsize=7, loc="left", color="0.35")
    return ax


@plain_text
def plot_rupture_sites(table: pd.DataFrame, group_by: str = "strain_rate_per_s",
                       ax: Axes | None = None) -> Axes:
    """Stacked bars of rupture-site counts per group (cf. Marieswaran 2021 Fig 5)."""
    ax = _ax(ax)
    names = {"FI": "femoral insertion", "MS": "midsection", "TI": "tibial insertion"}
    bottom = np.zeros(len(table))
    x = np.arange(len(table))
    for k, site in enumerate(table.columns):
        v = table[site].to_numpy(float)
        ax.bar(x, v, bottom=bottom, color=COLORS[k % len(COLORS)], width=0.6,
               label=tick_label(f"{site} ({names[site]})" if site in names else str(site),
                                28))
        for xi, b, vi in zip(x, bottom, v, strict=True):
            if vi:
                ax.text(float(xi), b + vi / 2, f"{int(vi)}", ha="center", va="center",
                        color="white", fontsize=9, fontweight="bold")
        bottom += v
    set_group_ticks(ax, x, group_tick_labels([str(g) for g in table.index], group_by))
    ax.set_ylabel("Specimens")
    ax.legend(fontsize=7, frameon=False, loc="upper left", bbox_to_anchor=(1.0, 1.0))
    ax.spines[["top", "right"]].set_visible(False)
    return ax


#: the panels of the curves figure: protocol family -> the protocols it draws
CURVE_PANELS: dict[str, tuple[str, ...]] = {
    "loading": ("failure", "subfailure", "ramps", "creep"),
    "relaxation": ("relaxation",),
    "loops": ("load-unload", "cyclic"),
}


#: the title of each panel when the curves figure has several
CURVE_PANEL_TITLES = {"loading": "Ramps: force against elongation",
                      "relaxation": "Relaxation: normalised force against time",
                      "loops": "Load–unload and cyclic: loops"}


def curve_panels(study: Any) -> list[str]:
    """The panels of :func:`plot_curves` the study's records need, in
    :data:`CURVE_PANELS` order."""
    names = {record_protocol(sp).name for sp in study.specimens}
    return [p for p, members in CURVE_PANELS.items() if names & set(members)]


def _group_legend(ax: Axes, study: Any, groups: Sequence[str], extra: Sequence[Any] = ()
                  ) -> None:
    """One legend entry per group drawn in ``ax``, then the ``extra`` keys, inside it (a
    long group name shortened: the tables keep it)."""
    from matplotlib.lines import Line2D

    keys = [Line2D([], [], color=COLORS[study.groups.index(g) % len(COLORS)], lw=1.2,
                   label=tick_label(group_label(g, study.group_column), 24)) for g in groups]
    if keys or extra:
        ax.legend(handles=[*keys, *extra], frameon=False, fontsize=8, loc="best")


@plain_text
def plot_curves(study: Any, analyses: Sequence[Any], ax: Axes | None = None,
                panel: str = "loading") -> Axes:
    """The records of one protocol family, coloured by group (:data:`CURVE_PANELS`):

    - ``loading``: force against elongation from the load-bearing zero; ▼ the failure point
      of a failure test only (a sub-failure ramp or creep has none);
    - ``relaxation``: force over its peak against time since the peak on a log axis, with
      the two-term Prony series fitted to the hold (dashed);
    - ``loops``: force against recorded elongation, each cycle's hysteresis (the area between
      loading and unloading) shaded.
    """
    ax = _ax(ax, (5.2, 3.6))
    members = CURVE_PANELS[panel]
    drawn: list[str] = []
    for sp, a in zip(study.specimens, analyses, strict=True):
        rp = record_protocol(sp)
        if rp.name not in members:
            continue
        c = COLORS[study.groups.index(sp.group) % len(COLORS)]
        if sp.group not in drawn:
            drawn.append(sp.group)
        if panel == "relaxation":
            _draw_relaxation(ax, sp, c)
        elif panel == "loops":
            _draw_loops(ax, sp, a, c)
        else:
            x = np.asarray(sp.curve.elongation_mm) - a.zero_offset_mm
            stop = min(len(x), a.failure_index + max(3, (a.failure_index - a.zero_index) // 20))
            step = max(1, (stop - a.zero_index) // 600)  # plotting needs no more points
            sl = slice(a.zero_index, stop, step)
            ax.plot(x[sl], sp.curve.force_N[sl], color=c, lw=0.8, alpha=0.8)
            if rp.failure_test:  # no "failure" where the protocol has none
                ax.plot(a.failure_elongation_mm, a.failure_force_N, "v", color=c, ms=4)
    extra: list[Any] = []
    if panel == "relaxation":
        ax.set_xscale("log")
        plain_log_x(ax)
        ax.set_xlabel("Time since the peak force (s)")
        ax.set_ylabel("Force / peak force (–)")
        from matplotlib.lines import Line2D

        extra = [Line2D([], [], color="k", ls="--", lw=0.9, label="Prony fit (2 terms)")]
    elif panel == "loops":
        ax.set_xlabel("Recorded elongation (mm)")
        ax.set_ylabel("Force (N)")
        from matplotlib.patches import Patch

        extra = [Patch(color="0.5", alpha=0.25, label="hysteresis")]
    else:
        ax.set_xlabel("Elongation from load-bearing zero (mm)")
        ax.set_ylabel("Force (N)")
    _group_legend(ax, study, drawn, extra)
    ax.spines[["top", "right"]].set_visible(False)
    return ax


def _draw_relaxation(ax: Axes, sp: Any, color: str) -> None:
    """One relaxation record: F/F_peak over log time since the peak, its Prony fit dashed."""
    hold = hold_prony(sp.curve.time_s, sp.curve.force_N, sp.curve.elongation_mm)
    if hold is None:
        return
    t, y, fit = hold
    keep = t > 0  # a log axis
    ax.plot(t[keep], y[keep], color=color, lw=0.9, alpha=0.8)
    ax.plot(t[keep], fit[keep], "--", color="k", lw=0.8, alpha=0.8)


def _draw_loops(ax: Axes, sp: Any, a: Any, color: str) -> None:
    """One load–unload or cyclic record: force against recorded elongation, each cycle's
    loop (loading up to its top, unloading back) filled: its area is the hysteresis."""
    x, F, e = specimen_cycles(sp)
    step = max(1, len(x) // 1500)
    ax.plot(x[::step], F[::step], color=color, lw=0.8, alpha=0.9)
    for lo, hi in zip(e["start"], e["end"], strict=True):
        seg = slice(int(lo), int(hi) + 1, step)
        ax.fill(x[seg], F[seg], color=color, alpha=0.18, lw=0)


def _quiet_predict(result: FitResult, *args: Any, **kwargs: Any) -> Any:
    """A prediction for a figure: its extrapolation warnings are in the report's notes."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return predict(result, *args, **kwargs)


def fit_name(result: FitResult) -> str:
    """Which fit a panel shows: the paper-mode fit (the rate-average curves, fit_paper_mode.json)
    or the specimen fit (every specimen's own curve, fit.json)."""
    return ("paper-mode fit (rate averages)" if result.settings.mode == "paper"
            else "specimen fit")


@plain_text
def plot_fit(average: pd.DataFrame, result: FitResult, study: Any = None,
             ax: Axes | None = None) -> Axes:
    """Average experimental curve ± SD per rate with the fitted model (cf. Fig 6)."""
    ax = _ax(ax, (5.2, 3.8))
    A = result.settings.reference_area_mm2
    L = result.settings.reference_length_mm
    # one average per (group, rate) cell: a treatment tested at several rates is never pooled
    keys = ["group", "strain_rate_per_s"] if "strain_rate_per_s" in average.columns \
        else ["group"]
    cells = list(average.groupby(keys, sort=False))
    for k, (key, d) in enumerate(cells):
        g = key[0] if isinstance(key, tuple) else key
        rate = key[1] if isinstance(key, tuple) and len(key) > 1 else None
        c = COLORS[k % len(COLORS)]
        # the mean of all the rate's curves only: where a curve has ended the "mean" of the
        # rest jumps, which reads as a feature of the data
        d = d[(d["n_specimens"] > 0) & (d["n_specimens"] == d["n_specimens"].max())]
        x = d["elongation_mm"].to_numpy()
        m, s = d["mean_force_N"].to_numpy(), d["sd_force_N"].to_numpy()
        # a legend inside the axes: a long group name is shortened (the tables keep it)
        gl = tick_label(group_label(str(g), study.group_column if study is not None else
                                    "strain_rate_per_s"), 24)
        if rate is not None and str(g) != f"{rate:g}":
            gl = f"{gl} @ {rate:g} s⁻¹"
        if not (len(x) > 1 and x.max() > 0):
            # the cell's shortest curve spans no elongation (a curve in m labelled mm, say,
            # which the checks name): no mean to draw, nor a model over it; said in the legend
            ax.plot([], [], " ", label=f"{gl}: curves share no elongation range (see checks)")
            continue
        ax.fill_between(x, m - s, m + s, color=c, alpha=0.18, lw=0)
        ax.plot(x, m, color=c, lw=1.6, label=f"{gl} mean ± SD")
        v = None
        if study is not None:
            v = float(np.mean([sp.crosshead_mm_per_s for sp in study.specimens if sp.group == g
                               and (rate is None or sp.strain_rate_per_s == rate)]))
        proto = ConstantCrosshead(float(rate if rate is not None else g) if v is None else None,
                                  max_strain=x.max() / L,
                                  crosshead_mm_per_s=v)
        sim = _quiet_predict(result, protocol=proto, area_mm2=A, length_mm=L)
        ax.plot(sim.elongation_mm, sim.force_N, "--", color=c, lw=1.4,
                label=f"{gl} {result.model.name}")
    ax.set_xlabel("Elongation (mm)")
    ax.set_ylabel("Force (N)")
    # two columns hold labels of up to 32 characters in a 4.6 in axes; longer ones need one
    longest = max((len(t) for t in ax.get_legend_handles_labels()[1]), default=0)
    ax.legend(frameon=False, fontsize=7, ncol=2 if longest <= 32 else 1)
    ax.set_title(f"{fit_name(result)}: model at A = {A:.3g} mm², L0 = {L:.3g} mm, constant "
                 "crosshead speed", fontsize=7, loc="left", color="0.35")
    ax.spines[["top", "right"]].set_visible(False)
    return ax


@plain_text
def plot_predictions(result: FitResult, rates: Sequence[float],
                     max_strain: float | None = DEFAULT_MAX_STRAIN,
                     ax: Axes | None = None, band: float | None = None,
                     table: pd.DataFrame | None = None) -> Axes:
    """Predicted force-elongation at the given nominal rates (constant crosshead speed):
    the rows of ``table`` (``predictions.csv``; default
    :func:`ligfit.predict.prediction.prediction_table` to ``max_strain``), solid within the data
    and dashed where a row is ``extrapolated`` (a rate outside the fitted ones, or strain
    beyond that measured); with ``band`` (a population fit) the band holding that fraction
    of specimens, shaded."""
    ax = _ax(ax, (5.2, 3.8))
    if table is None:
        table, _ = prediction_table(result, rates, max_strain, band=band if
                                    result.population else None)
    tested = result.settings.fitted_rates_per_s
    allr = sorted(set(table["strain_rate_per_s"].astype(float)))
    colors = sequential_colors(len(allr))
    for k, r in enumerate(allr):
        d = table[table["strain_rate_per_s"] == r]
        x, F = d["elongation_mm"].to_numpy(), d["force_N"].to_numpy()
        ext = d["extrapolated"].to_numpy(bool)
        new = r not in tested
        color = colors[k]
        kind = " (tested)"
        if new:  # an extrapolated curve says so where it is drawn, not only in the log
            kind = " (extrapolation)" if ext.all() else " (predicted)"
        lw = 2 if new else 1.2
        inside = np.flatnonzero(~ext)
        label: str | None = f"{r:g} s⁻¹{kind}"
        if inside.size:  # rows within the data: solid (they come first along the ramp)
            j = int(inside[-1]) + 1
            ax.plot(x[:j], F[:j], "-", lw=lw, color=color, label=label, gid=f"solid {r:g}")
            label = None
            x, F, ext = x[j - 1:], F[j - 1:], np.concatenate([[True], ext[j:]])
        if ext.size > 1 or (ext.size and not inside.size):
            ax.plot(x, F, "--", lw=lw, color=color, label=label, gid=f"extrapolated {r:g}")
        if band is not None and result.population and "force_low_N" in d.columns:
            ax.fill_between(d["elongation_mm"], d["force_low_N"], d["force_high_N"],
                            color=color, alpha=0.15, lw=0,
                            label=f"{band:.0%} of specimens" if k == 0 else None)
    if table["extrapolated"].any():
        ax.plot([], [], "--", color="0.4", lw=1.2, label="dashed: extrapolation")
    ax.set_xlabel("Elongation (mm)")
    ax.set_ylabel("Force (N)")
    ax.legend(frameon=False, fontsize=7)
    A, L = result.settings.reference_area_mm2, result.settings.reference_length_mm
    # three significant digits: an area of 0.0755 mm² is not "0.1 mm²"
    ax.set_title(f"{fit_name(result)}: {result.model.name}, A = {A:.3g} mm², L0 = {L:.3g} mm",
                 fontsize=7, loc="left", color="0.35")
    ax.spines[["top", "right"]].set_visible(False)
    return ax


@plain_text
def plot_residuals(result: FitResult, ax: Axes | None = None,
                   group_by: str = "strain_rate_per_s") -> Axes:
    """Model minus measured force along each fitted curve (legend: groups of ``group_by``)."""
    ax = _ax(ax, (5.2, 3.4))
    groups = list(dict.fromkeys(c.group for c in result.data))
    for c in result.data:
        pred = c.area_mm2 * result.model.stress_along_MPa(c.time_s, c.log_strain,
                                                          c.log_strain_rate_per_s)
        ax.plot(c.elongation_mm, pred - c.force_N, lw=0.7,
                color=COLORS[groups.index(c.group) % len(COLORS)], alpha=0.8)
    for g in groups:
        ax.plot([], [], color=COLORS[groups.index(g) % len(COLORS)],
                label=group_label(g, group_by))
    ax.axhline(0, color="black", lw=0.6)
    ax.set_xlabel("Elongation (mm)")
    ax.set_ylabel("Model − measured force (N)")
    ax.legend(frameon=False, fontsize=7)
    ax.spines[["top", "right"]].set_visible(False)
    return ax


@plain_text
def plot_correlation(result: FitResult, ax: Axes | None = None) -> Axes:
    """Parameter correlation matrix as a heat map with values."""
    ax = _ax(ax, (3.8, 3.2))
    names = list(result.correlation)
    m = np.array([[result.correlation[a][b] for b in names] for a in names])
    im = ax.imshow(m, vmin=-1, vmax=1, cmap="RdBu_r")
    ax.set_xticks(range(len(names)), names, rotation=45, ha="right", fontsize=8)
    ax.set_yticks(range(len(names)), names, fontsize=8)
    for i in range(len(names)):
        for j in range(len(names)):
            ax.text(j, i, f"{m[i, j]:+.2f}", ha="center", va="center", fontsize=7,
                    color="white" if abs(m[i, j]) > 0.6 else "black")
    ax.figure.colorbar(im, ax=ax, shrink=0.8)
    ax.set_title("parameter correlation", fontsize=8)
    return ax


@plain_text
def plot_literature(literature: pd.DataFrame, prop: str, summary: pd.DataFrame | None = None,
                    group_by: str = "strain_rate_per_s", study_label: str = "this study",
                    ax: Axes | None = None, legend: bool = True) -> Axes:
    """Published group means ± spread against strain rate (log axis), this study overlaid."""
    ax = _ax(ax, (4.6, 3.4))
    spread_col = spread_column(prop, literature.columns)
    markers = {"FATC": "o", "isolated ACL": "s", "bone plug": "^"}
    ages = {"young": "#3a9d5d", "middle": "#e07a1f", "old": "#b03a48", "mixed": "#6c757d"}
    d = literature[pd.to_numeric(literature.get(prop), errors="coerce").notna()]
    for (stype, age), grp in d.groupby(["sample_type", "age_group"], dropna=False, sort=True):
        y = grp[prop].astype(float).to_numpy()
        e = (pd.to_numeric(grp[spread_col], errors="coerce").fillna(0.0).to_numpy()
             if spread_col else np.zeros(len(y)))
        ax.errorbar(grp["strain_rate_per_s"].astype(float), y, yerr=e,
                    fmt=markers.get(str(stype), "P"), color=ages.get(str(age), "#7a5195"), ms=5,
                    capsize=2, lw=0.8, alpha=0.85, label=f"{stype}, {age}")
    if summary is not None and len(summary):
        s = summary[summary["property"] == prop]
        try:
            x = s["group"].astype(float).to_numpy()
            ax.errorbar(x, s["mean"], yerr=s["sem"], fmt="*", color="black", ms=11, capsize=3,
                        label=f"{study_label} (mean ± SEM)", zorder=5)
        except ValueError:
            pass
    plain_log_x(ax)
    ax.set_xlabel("Strain rate (s⁻¹)")
    ax.set_ylabel(LABELS.get(prop, prop))
    if legend:
        ax.legend(frameon=False, fontsize=6, loc="upper left", bbox_to_anchor=(1.0, 1.0))
        ax.set_title("literature spreads mix SD and SEM as published", fontsize=7, loc="left",
                     color="0.35")
    ax.spines[["top", "right"]].set_visible(False)
    return ax


def spread_column(prop: str, columns: Sequence[str]) -> str | None:
    """Literature spread column of a property: failure_force_N -> failure_force_spread_N."""
    for cut in range(1, 4):
        parts = prop.rsplit("_", cut)
        cand = f"{parts[0]}_spread_{'_'.join(parts[1:])}"
        if cand in columns:
            return cand
    return f"{prop}_spread" if f"{prop}_spread" in columns else None


@plain_text
def plot_validation(validation: Any, model_name: str = "", ax: Axes | None = None) -> Any:
    """Independent specimens: measured mean ± SD per rate and the predicted curve (Fig. 6d);
    whole histories (relaxation records) as measured and predicted force against time, in a
    second panel.  Returns the axes (one panel) or the figure (two panels)."""
    avg, pred = validation.average, validation.predicted
    hist = getattr(validation, "history", pd.DataFrame())
    panels = int(len(avg) > 0) + int(len(hist) > 0)
    if ax is None and panels == 2:
        fig, axes = pyplot().subplots(1, 2, figsize=(10.5, 3.8), constrained_layout=True)
        ax, ax_h = axes
    else:
        ax = _ax(ax, (5.2, 3.8))
        ax_h = ax if len(hist) and not len(avg) else None
    for k, (g, d) in enumerate(avg.groupby("group", sort=False)):
        c = COLORS[k % len(COLORS)]
        # the mean of all the rate's curves only: where a curve has ended the "mean" of the
        # rest jumps, which reads as a feature of the data
        d = d[(d["n_specimens"] > 0) & (d["n_specimens"] == d["n_specimens"].max())]
        x = d["elongation_mm"].to_numpy()
        m, s = d["mean_force_N"].to_numpy(), np.nan_to_num(d["sd_force_N"].to_numpy())
        ax.fill_between(x, m - s, m + s, color=c, alpha=0.18, lw=0)
        ax.plot(x, m, color=c, lw=1.6, label=f"{g} s⁻¹ measured mean ± SD (n = "
                f"{int(d['n_specimens'].max())})")
        p = pred[pred["group"] == g]
        ax.plot(p["elongation_mm"], p["force_N"], "--", color=c, lw=1.5,
                label=f"{g} s⁻¹ predicted")
    if len(avg):
        ax.set_xlabel("Elongation (mm)")
        ax.set_ylabel("Force (N)")
        ax.legend(frameon=False, fontsize=7)
        ax.spines[["top", "right"]].set_visible(False)
    if ax_h is not None:
        for k, (sid, d) in enumerate(hist.groupby("specimen", sort=False)):
            c = COLORS[k % len(COLORS)]
            t = np.maximum(d["time_s"].to_numpy(), 1e-3)
            ax_h.plot(t, d["force_N"], color=c, lw=1.2, label=f"{sid} measured")
            ax_h.plot(t, d["predicted_force_N"], "--", color="black", lw=0.9,
                      label="predicted" if k == 0 else None)
        plain_log_x(ax_h)
        ax_h.set_xlabel("Time (s, log scale)")
        ax_h.set_ylabel("Force (N)")
        ax_h.legend(frameon=False, fontsize=7)
        ax_h.spines[["top", "right"]].set_visible(False)
    independent = not any("not independent" in w for w in getattr(validation, "warnings", []))
    what = "independent specimens" if independent else "the fitted specimens (NOT independent)"
    ax.set_title(f"validation on {what} — {model_name}".rstrip(" —"),
                 fontsize=8, loc="left", color="0.35")
    return ax.figure if panels == 2 else ax
