"""Figures and their layout.

Every plot function takes ``ax=None`` and returns the axes; matplotlib is imported lazily
(see :func:`pyplot`) and always with the non-interactive Agg backend. :func:`analysis_figures`
and :func:`stats_figures` lay the plots out into the figures of an output set.
"""

from __future__ import annotations

import functools
import io
import re
import sys
import textwrap
import warnings
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING, Any, TypeVar, cast

import numpy as np
import pandas as pd

from ..constants import DEFAULT_FIGURE_FORMATS, DEFAULT_MAX_STRAIN
from ..errors import LigfitError
from ..neutral import PLAIN_FIGURE_TEXT, terminal_text
from ..parallel import Helper, shareable
from ..prediction import prediction_table
from ..properties import PROPERTY_COLUMNS, analysis_notes
from ..segments import record_protocol
from ..simulate import ConstantCrosshead
from ..stats import group_label as stats_group_label
from ..stats import group_labels, group_order, group_title
from .tables import LABELS

if TYPE_CHECKING:  # pragma: no cover
    from matplotlib.axes import Axes

    from ..fitting import FitResult
    from ..io.study import Study
    from ..pipeline import AnalysisOutput, StatsOutput

#: Longest group label drawn in full on an axis (longer ones end in '…').
TICK_LABEL_CHARS = 18
COLORS = ["#1b6ca8", "#e07a1f", "#3a9d5d", "#b03a48", "#7a5195", "#6c757d"]


_F = TypeVar("_F", bound=Callable[..., Any])
_plain_depth = 0  # calls of plain_text functions under way (matplotlib draws in one thread)


def plain_text(fn: _F) -> _F:
    """``fn`` drawing every text as written: mathtext and LaTeX off
    (:data:`ligfit.neutral.PLAIN_FIGURE_TEXT`), so that a label ``$\\bar{$`` from a sheet
    is shown, not parsed (and a parse error cannot stop a run after its work); a control
    character no font has a glyph for is drawn as nothing, without a warning."""

    @functools.wraps(fn)
    def drawn_plain(*args: Any, **kwargs: Any) -> Any:
        global _plain_depth
        if _plain_depth:  # inside another: already plain
            return fn(*args, **kwargs)
        import matplotlib

        rc: Any = matplotlib.rcParams  # two keys set and put back: a whole rc_context
        old = {k: rc[k] for k in PLAIN_FIGURE_TEXT}  # copies every setting (1 ms a call)
        _plain_depth += 1
        try:
            rc.update(PLAIN_FIGURE_TEXT)
            with warnings.catch_warnings():
                warnings.filterwarnings("ignore", r"Glyph \d+ \(.*\) missing from font",
                                        UserWarning)
                return fn(*args, **kwargs)
        finally:
            rc.update(old)
            _plain_depth -= 1

    return cast(_F, drawn_plain)


def pyplot() -> Any:
    """``matplotlib.pyplot`` with the non-interactive Agg backend.

    Imported here, not at module level, so that ``ligfit --help`` and the computing commands
    start without loading matplotlib.
    """
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    return plt



def ytick_label_width_in(ax: Any) -> float:
    """Width (in) of an axes' widest y tick label, estimated from the formatted labels
    without drawing: 0.64 em per character (DejaVu Sans digits are 0.636 em wide)."""
    import matplotlib

    lo, hi = sorted(ax.get_ylim())
    locs = [v for v in ax.yaxis.get_major_locator()() if lo <= v <= hi]
    labels = ax.yaxis.get_major_formatter().format_ticks(locs) if locs else []
    # the size from the axis' first tick (one tick, made as the draw would make it):
    # get_majorticklabels() would update every tick, 4 % of all drawing time
    ticks = ax.yaxis.majorTicks
    size = ticks[0].label1.get_fontsize() if ticks else \
        matplotlib.font_manager.FontProperties(size=matplotlib.rcParams["ytick.labelsize"]
                                               ).get_size_in_points()
    return 0.64 * size / 72.0 * max((len(t) for t in labels), default=0)


#: Space (in) left of the tick labels for the ticks, the y label and their pads.
Y_LABEL_SPACE_IN = 0.4


def fixed_margins(fig: Any, *, left: float, right: float, bottom: float, top: float,
                  wspace: float = 0.0, hspace: float = 0.0) -> None:
    """Lay out a figure's grid of axes with margins and gaps given in inches.

    A fixed layout for the figures of an output set: constrained layout measures every text
    twice before drawing and took 44 % of their drawing time.  Gaps are between neighbouring
    axes.  Call it after plotting: ``left`` and ``wspace`` grow to fit the widest y tick
    labels (:func:`ytick_label_width_in`), so that five-digit forces or long parameter
    names never push the y label off the figure or into the next panel.
    """
    W, H = fig.get_size_inches()
    gs = fig.axes[0].get_subplotspec().get_gridspec()
    nrows, ncols = gs.get_geometry()
    need: dict[int, float] = {}
    for ax in fig.axes:
        spec = ax.get_subplotspec()
        if spec is None or ax.yaxis.get_ticks_position() == "right":
            continue  # a colorbar: its labels are on the right, inside the gap
        outer = spec.get_topmost_subplotspec()
        if outer.get_gridspec() is not gs:
            continue
        col = outer.colspan.start
        need[col] = max(need.get(col, 0.0), ytick_label_width_in(ax) + Y_LABEL_SPACE_IN)
    left = max(left, need.get(0, 0.0))
    wspace = max([wspace] + [need[c] + 0.15 for c in need if c > 0])
    aw = (W - left - right - (ncols - 1) * wspace) / ncols  # mean axes width (in)
    ah = (H - bottom - top - (nrows - 1) * hspace) / nrows
    fig.subplots_adjust(left=left / W, right=1 - right / W, bottom=bottom / H, top=1 - top / H,
                        wspace=wspace / aw, hspace=hspace / ah)


def sequential_colors(n: int) -> list[tuple[float, float, float, float]]:
    """``n`` colours from dark blue to green (viridis 0–0.6), each at least 3:1 against white.

    The light yellow end of viridis is left out: a line in it cannot be seen on white paper.
    """
    import matplotlib

    cmap = matplotlib.colormaps["viridis"]
    return [cmap(0.6 * k / max(1, n - 1)) for k in range(n)]


def _ax(ax: Axes | None, size: tuple[float, float] = (4.2, 3.4)) -> Axes:
    if ax is not None:
        return ax
    plt = pyplot()
    _, ax = plt.subplots(figsize=size, constrained_layout=True)
    return ax


def group_label(g: str, group_by: str) -> str:
    """A group's value with the grouping column's unit (see :func:`ligfit.stats.group_label`),
    control characters shown escaped (``\\x1b``, :func:`ligfit.neutral.terminal_text`)."""
    return terminal_text(stats_group_label(g, group_by))


def tick_label(text: str, width: int = TICK_LABEL_CHARS) -> str:
    """``text`` shortened to ``width`` characters (with '…') so that a long label cannot
    squeeze the axes away; tables and the report keep the full label."""
    return text if len(text) <= width else text[: width - 1] + "…"


#: More groups than this on a per-group axis: labels are rotated, not wrapped.
ROTATE_GROUPS = 6


def group_tick_labels(groups: Sequence[str], group_by: str) -> list[str]:
    """Group labels for the x axis of a per-group plot about 2.9 in wide: each shortened
    (:func:`tick_label`) and wrapped to the width of its slot, so that neighbours never
    overlap (three groups: 11 characters a line); more than :data:`ROTATE_GROUPS` groups get
    one-line labels of at most 12 characters, drawn at 45° (:func:`set_group_ticks`)."""
    if len(groups) > ROTATE_GROUPS:
        return [tick_label(group_label(str(g), group_by), 12) for g in groups]
    width = max(5, 34 // max(1, len(groups)))
    return [textwrap.fill(tick_label(group_label(str(g), group_by)), width) for g in groups]


def set_group_ticks(ax: Any, pos: Any, labels: Sequence[str]) -> None:
    """Put :func:`group_tick_labels` on an axis (rotated when there are many)."""
    if len(labels) > ROTATE_GROUPS:
        ax.set_xticks(pos, labels, rotation=45, ha="right", rotation_mode="anchor")
    else:
        ax.set_xticks(pos, labels)


def tick_label_lines(labels: Sequence[str]) -> float:
    """Height of the tallest of ``labels`` in text lines (for the figure's fixed margins);
    a rotated label counts its diagonal extent."""
    if len(labels) > ROTATE_GROUPS:
        longest = max((len(t) for t in labels), default=1)
        return 1 + 0.71 * 0.64 * longest * 10 / 12  # 45°: 0.64 em a character, 1.2 em a line
    return max((lab.count("\n") + 1 for lab in labels), default=1)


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
    # every specimen as a point and every group's mean ± SEM: one artist each for all groups
    # (drawing is per artist: 3 groups x 8 properties as separate artists cost 2x the time)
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
    set_group_ticks(ax, pos, group_tick_labels(groups, group_by))
    ax.set_xlabel(group_title(group_by), fontsize=8)
    ax.set_ylabel(LABELS.get(prop, prop))
    ax.spines[["top", "right"]].set_visible(False)
    if pairwise is not None and len(pairwise):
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


@plain_text
def plot_curves(study: Any, analyses: Sequence[Any], ax: Axes | None = None) -> Axes:
    """Every loading curve from its load-bearing zero, coloured by group, failure marked."""
    ax = _ax(ax, (5.2, 3.6))
    groups = study.groups
    for sp, a in zip(study.specimens, analyses, strict=True):
        c = COLORS[groups.index(sp.group) % len(COLORS)]
        x = np.asarray(sp.curve.elongation_mm) - a.zero_offset_mm
        stop = min(len(x), a.failure_index + max(3, (a.failure_index - a.zero_index) // 20))
        step = max(1, (stop - a.zero_index) // 600)  # plotting needs no more points
        sl = slice(a.zero_index, stop, step)
        ax.plot(x[sl], sp.curve.force_N[sl], color=c, lw=0.8, alpha=0.8)
        ax.plot(a.failure_elongation_mm, a.failure_force_N, "v", color=c, ms=4)
    for g in groups:
        ax.plot([], [], color=COLORS[groups.index(g) % len(COLORS)],
                label=tick_label(group_label(g, study.group_column), 40))
    ax.set_xlabel("Elongation from load-bearing zero (mm)")
    ax.set_ylabel("Force (N)")
    ax.legend(frameon=False, fontsize=8)
    ax.spines[["top", "right"]].set_visible(False)
    return ax


def _quiet_predict(result: FitResult, *args: Any, **kwargs: Any) -> Any:
    """A prediction for a figure: its extrapolation warnings are in the report's notes."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return result.predict(*args, **kwargs)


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
    :func:`ligfit.prediction.prediction_table` to ``max_strain``), solid within the data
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


def plain_log_x(ax: Any) -> None:
    """A log x axis labelled in plain decimals (0.01, 0.1, 1: strain rates as papers write
    them), minor ticks at 2 and 5 per decade, unlabelled.

    Matplotlib's default labels (10⁻², 10⁻¹) are mathtext, whose parser takes 0.15 s to
    build in each process that first draws one; plain labels cost nothing extra.  Minor
    ticks at 2 and 5 only: enough to read a rate, and a third of the tick artists of the
    default 2..9 (ticks are most of a small figure's drawing time).
    """
    from matplotlib.ticker import LogLocator, NullFormatter, StrMethodFormatter

    ax.set_xscale("log")
    ax.xaxis.set_major_formatter(StrMethodFormatter("{x:g}"))
    ax.xaxis.set_minor_locator(LogLocator(subs=(2.0, 5.0)))
    ax.xaxis.set_minor_formatter(NullFormatter())


def spread_column(prop: str, columns: Sequence[str]) -> str | None:
    """Literature spread column of a property: failure_force_N -> failure_force_spread_N."""
    for cut in range(1, 4):
        parts = prop.rsplit("_", cut)
        cand = f"{parts[0]}_spread_{'_'.join(parts[1:])}"
        if cand in columns:
            return cand
    return f"{prop}_spread" if f"{prop}_spread" in columns else None


def output_text_settings() -> dict[Any, Any]:  # rcParams keys: a Literal type to mypy
    """Text settings of the figures ligfit writes: glyphs drawn without hinting (``text.hinting``
    ``no_hinting``), unless the caller has set ``text.hinting`` themselves.

    matplotlib 3.11 lays out and renders text glyph by glyph; FreeType's hinting of each
    glyph was a third of the text time and 10 % of all drawing time of an output set
    (at 90-110 dpi the unhinted glyphs look the same to the eye).
    """
    import matplotlib

    if matplotlib.rcParams["text.hinting"] != matplotlib.rcParamsOrig["text.hinting"]:
        return {}
    return {"text.hinting": "no_hinting"}


#: zlib level of the PNG figures: 3 writes them in 60 % of the time of zlib's default (6),
#: and no larger, on the demo's figures (flat colours and thin lines compress alike).
PNG_COMPRESS_LEVEL = 3


def png_bytes(fig: Any, dpi: float) -> bytes:
    """A figure as PNG bytes, drawn with ``savefig`` (the caller's savefig settings apply).

    Written as RGB when every pixel is opaque (a quarter less to compress than matplotlib's
    RGBA, and a smaller file), else as RGBA; at :data:`PNG_COMPRESS_LEVEL`; the same pixels
    and resolution (pHYs) as ``savefig(format="png")``, no date.
    """
    import matplotlib
    from PIL import Image, PngImagePlugin

    raw = io.BytesIO()
    fig.savefig(raw, format="rgba", dpi=dpi)
    data = raw.getvalue()
    renderer = getattr(fig.canvas, "renderer", None)
    w, h = (int(renderer.width), int(renderer.height)) if renderer is not None else (0, 0)
    if w * h * 4 != len(data):  # not the Agg canvas that drew it: matplotlib's own PNG
        buf = io.BytesIO()
        fig.savefig(buf, format="png", dpi=dpi)
        return buf.getvalue()
    img = Image.frombuffer("RGBA", (w, h), data, "raw", "RGBA", 0, 1)
    if np.frombuffer(data, np.uint8)[3::4].min() == 255:
        img = img.convert("RGB")
    info = PngImagePlugin.PngInfo()
    info.add_text("Software", f"Matplotlib version{matplotlib.__version__}, "
                  "https://matplotlib.org/")
    buf = io.BytesIO()
    img.save(buf, format="png", pnginfo=info, dpi=(dpi, dpi),
             compress_level=PNG_COMPRESS_LEVEL)
    return buf.getvalue()


@plain_text
def save(ax_or_fig: Any, stem: str,
         formats: Sequence[str] = DEFAULT_FIGURE_FORMATS) -> dict[str, bytes]:
    """Render a figure to bytes in each of ``formats`` (closing it).

    The figure is laid out once, by the first format drawn; the other formats reuse that
    layout (the layout engine is switched off after the first draw), so a figure asked for
    in PNG, SVG and PDF is not laid out three times.  The bytes depend only on the figure:
    SVG ids come from a fixed ``svg.hashsalt`` and no file carries a date, so identical runs
    give identical files.
    """
    plt = pyplot()
    fig = ax_or_fig.figure if hasattr(ax_or_fig, "figure") and not hasattr(ax_or_fig, "savefig") \
        else ax_or_fig
    import matplotlib  # already loaded by pyplot()

    out = {}
    meta: dict[str, Any] = {"svg": {"Date": None},
                            "pdf": {"CreationDate": None, "ModDate": None}}
    # SVG text stays text: editable in Inkscape/Illustrator, and much faster to write
    with matplotlib.rc_context({"svg.fonttype": "none", "svg.hashsalt": "ligfit",
                                "pdf.fonttype": 42, **output_text_settings()}):
        for k, ext in enumerate(formats):
            if k == 1:
                fig.set_layout_engine("none")  # keep the layout the first draw computed
            if ext == "png":
                out[f"{stem}.png"] = png_bytes(fig, 110)
                continue
            buf = io.BytesIO()
            fig.savefig(buf, format=ext, dpi=110, metadata=meta[ext])
            out[f"{stem}.{ext}"] = buf.getvalue()
    plt.close(fig)
    return out


def specimen_file_stem(sid: str) -> str:
    """A file-name-safe stem for a specimen id (characters other than letters, digits,
    ``.``, ``_`` and ``-`` become ``_``)."""
    stem = re.sub(r"[^A-Za-z0-9._-]", "_", sid).strip(".") or "specimen"
    return stem


def specimen_file_stems(ids: Sequence[str]) -> dict[str, str]:
    """Unique file stems for specimen ids, in order (a clash gets ``-2``, ``-3`` …)."""
    out: dict[str, str] = {}
    used: set[str] = set()
    for sid in ids:
        base = specimen_file_stem(sid)
        stem, k = base, 1
        while stem.lower() in used:
            k += 1
            stem = f"{base}-{k}"
        used.add(stem.lower())
        out[sid] = stem
    return out


def model_along_specimen(result: FitResult | None, sid: str, zero_offset_mm: float
                         ) -> tuple[np.ndarray, np.ndarray] | None:
    """The fitted model's force along a specimen's fitted curve, on the recorded axis.

    Returns ``(elongation_mm, force_N)`` or None when the specimen was not in the fit.
    """
    if result is None:
        return None
    for c in getattr(result, "data", []):
        if c.specimen != sid:
            continue
        origin = getattr(c, "origin_mm", None)
        origin = zero_offset_mm if origin is None else float(origin)
        force = c.area_mm2 * result.model.stress_along_MPa(c.time_s, c.log_strain,
                                                            c.log_strain_rate_per_s)
        return np.asarray(c.elongation_mm) + origin, np.asarray(force)
    return None


@plain_text
def plot_specimen(sp: Any, a: Any, result: FitResult | None = None, group_by: str = "",
                  ax: Axes | None = None, max_points: int = 1500) -> Axes:
    """QA figure of one specimen: the curve as recorded and every point the analysis picked.

    Force against the export's own elongation axis, with the load-bearing zero, the linear
    region (shaded, with its fitted line), toe end, yield and failure point marked, the fitted
    model along the curve when ``result`` has the specimen, and the specimen's warnings as
    text under the axes. An excluded specimen is drawn in grey with the reason in the title.

    Parameters
    ----------
    sp : Specimen
    a : CurveAnalysis
        Its analysis (elongations from the load-bearing zero, ``zero_offset_mm`` on the
        recorded axis).
    result : FitResult, optional
    group_by : str
        Grouping column, for the group's label.
    ax : Axes, optional
    max_points : int
        The drawn curve is thinned to about this many samples (markers use the exact ones).

    Returns
    -------
    Axes
        Artists carry ``gid`` ``curve``, ``zero``, ``linear_fit``, ``toe_end``, ``yield``,
        ``failure`` and ``model`` so that tests can read back what was marked.
    """
    glabel = stats_group_label
    ax = _ax(ax, (5.0, 3.6))
    grey = sp.excluded
    main = "0.55" if grey else "#1f2933"
    x = np.asarray(sp.curve.elongation_mm)
    F = np.asarray(sp.curve.force_N)
    step = max(1, len(x) // max_points)
    ax.plot(x[::step], F[::step], color=main, lw=0.9, gid="curve",
            label="recorded curve")
    x0 = a.zero_offset_mm
    ls, le = x0 + a.linear_start_mm, x0 + a.linear_end_mm
    ax.axvspan(ls, le, color="0.85" if grey else "#cfe3f3", lw=0, zorder=0,
               label=f"linear region {a.linear_start_mm:.3g}–{a.linear_end_mm:.3g} mm "
                     "from zero")  # values from the zero, drawn on the recorded axis
    k, c = a.stiffness_N_per_mm, a.linear_intercept_N
    if np.isfinite(c):
        span = le - ls
        xl = np.array([max(x0, ls - 0.3 * span), le + 0.3 * span])
        ax.plot(xl, k * (xl - x0) + c, "--", color="0.4" if grey else "#1b6ca8", lw=1.1,
                gid="linear_fit", label=f"k = {k:.4g} N/mm (R² {a.linear_r2:.3f})")
    ax.axvline(x0, color="0.5" if grey else "#3a9d5d", lw=0.9, ls=":", gid="zero",
               label=f"load-bearing zero at {x0:.3g} mm (recorded)")
    xl_, Fl_ = x[: a.failure_index + 1], F[: a.failure_index + 1]

    def on_curve(xq: float) -> float:  # force of the loading curve at a recorded elongation
        if len(xl_) > 1 and np.all(np.diff(xl_) >= 0):
            return float(np.interp(xq, xl_, Fl_))
        return float(Fl_[int(np.argmin(np.abs(xl_ - xq)))])

    ax.plot([x0], [on_curve(x0)], "o", color="0.5" if grey else "#3a9d5d", ms=5)
    ax.plot([x0 + a.toe_end_mm], [on_curve(x0 + a.toe_end_mm)], "s",
            color="0.5" if grey else "#7a5195", ms=5, gid="toe_end",
            label=f"toe end {a.toe_end_mm:.3g} mm from zero")
    off = float(getattr(a, "yield_offset_mm", 0.0) or 0.0)
    if off > 0 and np.isfinite(c):  # the offset-yield line: the linear fit shifted by off
        xo = np.array([x0 + a.linear_start_mm + off,
                       x0 + max(a.yield_elongation_mm, a.linear_end_mm) + 0.1 * (le - ls)])
        ax.plot(xo, k * (xo - x0 - off) + c, ":", color="0.4" if grey else "#e07a1f", lw=1.0,
                gid="offset_line", label=f"linear fit shifted by {off:.3g} mm "
                f"({a.yield_method})")
    ax.plot([x0 + a.yield_elongation_mm], [a.yield_force_N], "D",
            color="0.5" if grey else "#e07a1f", ms=5, gid="yield",
            label=f"yield {a.yield_force_N:.4g} N, {a.yield_elongation_mm:.3g} mm from zero"
            + (" (offset)" if off > 0 else "")
            if a.yield_elongation_mm < a.failure_elongation_mm
            else "no yield before failure")
    ax.plot([x0 + a.failure_elongation_mm], [a.failure_force_N], "X",
            color="0.3" if grey else "#b03a48", ms=9, gid="failure", zorder=5,
            label=(f"failure {a.failure_force_N:.4g} N, {a.failure_elongation_mm:.3g} mm "
                   "from zero" if _failure_tested(sp) else
                   f"peak {a.failure_force_N:.4g} N, {a.failure_elongation_mm:.3g} mm from "
                   "zero (no failure tested)"))
    mod = model_along_specimen(result, sp.id, x0)
    if mod is not None:
        top = float(np.nanmax(F)) if F.size else 0.0
        # a model far above this specimen's curve (a global fit it does not follow) would
        # squash the recorded curve, which is what the figure is for: the axis stays on the
        # data and the legend says the model leaves it
        off = top > 0 and float(np.nanmax(mod[1], initial=0.0)) > 1.25 * top
        label = f"fitted {result.model.name}" if result else "model"
        ax.plot(mod[0], mod[1], color="0.6" if grey else "#e07a1f", lw=1.3, alpha=0.9,
                gid="model", label=label + (" (above the axis)" if off else ""))
        if off:
            ax.set_ylim(min(0.0, float(np.nanmin(F))) - 0.05 * top, 1.15 * top)
    ax.set_xlabel("Elongation as recorded (mm)")
    ax.set_ylabel("Force (N)")
    # at most 6 intervals per axis: enough to read a QA curve, and 12 % less drawing time
    # than matplotlib's default (up to 10 on this width) over a study's QA figures
    from matplotlib.ticker import MaxNLocator

    for axis in (ax.xaxis, ax.yaxis):
        axis.set_major_locator(MaxNLocator(nbins=6, steps=[1, 2, 2.5, 5, 10]))
    ax.spines[["top", "right"]].set_visible(False)
    # the legend below the axes (inside, it covered the curve), in a size the report's
    # small multiples still show legibly; the warnings below the legend
    leg = ax.legend(frameon=False, fontsize=QA_LEGEND_PT, loc="upper left",
                    bbox_to_anchor=(-0.02, QA_LEGEND_Y), ncol=2, columnspacing=1.0,
                    handlelength=1.6, borderaxespad=0.0)

    gl = glabel(sp.group, group_by) if group_by else str(sp.group)
    title = f"{sp.id} · {gl}"
    rp = _protocol_words(sp)
    if rp:
        title += f" · {rp}"
    if grey:
        title += f" · EXCLUDED: {sp.exclude_reason}"
    ax.set_title(terminal_text(textwrap.shorten(title, 90)), fontsize=9, loc="left",
                 color="0.35" if grey else "black")
    notes = specimen_notes(sp, a, result)
    text = "\n".join(textwrap.fill(f"⚠ {w}", QA_WRAP_CHARS) for w in notes) if notes \
        else "no warnings"
    ax.annotate(text, xy=(0.0, QA_LEGEND_Y), xycoords="axes fraction",
                xytext=(0.0, -qa_legend_height_pt(len(leg.legend_handles)) - 4.0),
                textcoords="offset points", ha="left", va="top", fontsize=QA_WARNING_PT,
                color="#b03a48" if notes and not grey else "0.35", gid="warnings")
    return ax


#: QA figure: legend and warning font sizes (pt; the report shows the figure at about 0.8×)
QA_LEGEND_PT = 7.5
QA_WARNING_PT = 7.5
#: warning lines under a QA figure wrap at this many characters (its axes' width at 7.5 pt)
QA_WRAP_CHARS = 88
#: top of the QA legend below the axes (axes fraction: below the tick labels and x label)
QA_LEGEND_Y = -0.16


def qa_legend_height_pt(entries: int) -> float:
    """Height (pt) of the QA figure's two-column legend of ``entries`` entries."""
    rows = -(-entries // 2)
    return rows * QA_LEGEND_PT * 1.55


def _failure_tested(sp: Any) -> bool:
    """The record's protocol is a failure test (its QA figure marks a failure point)."""
    try:
        return record_protocol(sp).failure_test
    except (LigfitError, AttributeError):
        return True


def _protocol_words(sp: Any) -> str:
    """'protocol subfailure (detected)' for a QA figure's title ('' when not judged)."""
    try:
        rp = record_protocol(sp)
    except (LigfitError, AttributeError):
        return ""
    return f"protocol {rp.name} ({'sheet' if rp.source == 'sheet' else 'detected'})"


def specimen_notes(sp: Any, a: Any, result: FitResult | None = None) -> list[str]:
    """The warnings a specimen's QA figure lists: its analysis's, its curve's import notes,
    the values set by hand, and each of its curves that the fit in ``result`` fits worse
    than the curve's mean force (R² < 0: the fit report's note, which the figure of that
    curve must not contradict with "no warnings")."""
    notes = analysis_notes(sp, a)
    if result is None:
        return notes
    for c in result.curves:
        r2 = c.get("r2")
        if c["specimen"] != sp.id or r2 is None or not np.isfinite(r2) or r2 >= 0:
            continue
        ramp = f", ramp {c['ramp']}" if c.get("ramp") is not None else ""
        notes.append(f"fit: R² {r2:.3f} < 0 on this curve (rate {c['strain_rate_per_s']:g} "
                     f"1/s{ramp}): the {result.model.name} model fits it worse than its "
                     "mean force")
    return notes


def mark_synthetic(fig: Any, corner: str = "top") -> None:
    """Write SYNTHETIC in the top (or ``corner="bottom"``) right corner of a figure of
    generated (not measured) data."""
    y, va = (0.995, "top") if corner == "top" else (0.005, "bottom")
    fig.text(0.995, y, "SYNTHETIC", ha="right", va=va, fontsize=8, color="#b03a48",
             fontweight="bold", gid="synthetic")


@plain_text
def specimen_figures(study: Any, analyses: Sequence[Any], result: FitResult | None = None,
                     stems: Mapping[str, str] | None = None, reuse: bool = True
                     ) -> dict[str, bytes]:
    """One QA figure per specimen: ``specimens/<stem>.png`` -> PNG bytes, in sheet order.

    ``stems``: specimen id -> file stem, when ``study`` holds part of a study's specimens
    (default: :func:`specimen_file_stems` of the ids of ``study``).  With ``reuse`` each
    specimen after the first is drawn into the figure of the one before, cleared
    (:func:`_cleared_for_next`): its axes, ticks and text measurements are kept, a quarter
    less time per figure than a new one, and the same bytes (a test checks it).
    """
    plt = pyplot()
    import matplotlib  # already loaded by pyplot()

    stems = stems or specimen_file_stems([s.id for s in study.specimens])
    out: dict[str, bytes] = {}
    fig: Any = None
    ax: Any = None
    for sp, a in zip(study.specimens, analyses, strict=True):
        notes = specimen_notes(sp, a, result)
        lines = max(1, sum(len(textwrap.wrap(f"⚠ {w}", QA_WRAP_CHARS)) for w in notes))
        # a fixed layout (constrained layout doubles the time): 0.3 in above the axes, the
        # tick labels and axis label, the legend (at most 8 entries in 4 rows) and one
        # line per warning line below
        legend_in = qa_legend_height_pt(8) / 72.0
        bottom_in = 0.55 + legend_in + 0.1 + lines * QA_WARNING_PT * 1.25 / 72.0 + 0.1
        top_in = 0.3
        height = 2.95 + bottom_in + top_in
        if fig is None:
            fig, ax = plt.subplots(figsize=(5.6, height))
        else:
            _cleared_for_next(fig, ax)
            fig.set_size_inches(5.6, height)
        plot_specimen(sp, a, result, study.group_column, ax=ax)
        fixed_margins(fig, left=0.62, right=0.14, bottom=bottom_in, top=top_in)
        if getattr(study, "synthetic", False):
            mark_synthetic(fig)
        with matplotlib.rc_context(output_text_settings()):
            png = png_bytes(fig, 90)
        if not reuse:
            plt.close(fig)
            fig = ax = None
        out[f"specimens/{stems[sp.id]}.png"] = png
    if fig is not None:
        plt.close(fig)
    return out


def _cleared_for_next(fig: Any, ax: Axes) -> None:
    """Remove everything :func:`plot_specimen` and :func:`mark_synthetic` put on a QA
    figure, keeping the axes, so that the next specimen is drawn as into a new figure: its
    data limits forgotten, autoscaling on, the colour cycle at its start."""
    for container in list(ax.containers):  # an errorbar or bar group, as a legend sees it
        container.remove()
    for artist in [*ax.lines, *ax.patches, *ax.texts, *ax.collections, *ax.images,
                   *ax.artists, *fig.texts, *fig.patches, *fig.legends]:
        artist.remove()
    legend = ax.get_legend()
    if legend is not None:
        legend.remove()
    ax.relim()  # no data left: the next plot sets the limits afresh
    ax.ignore_existing_data_limits = True
    ax.set_autoscale_on(True)
    ax.set_prop_cycle(None)


#: Specimens per QA-figure task given to the helper process (about 0.15 s of drawing: the
#: second and third are drawn into the first one's figure, :func:`specimen_figures`).
QA_TASK_SPECIMENS = 3

LITERATURE_PROPERTIES = ("failure_force_N", "stiffness_N_per_mm", "energy_to_failure_Nmm",
                         "failure_stress_MPa", "youngs_modulus_MPa",
                         "strain_energy_density_mJ_per_mm3")


@dataclass(frozen=True)
class SummaryFigure:
    """One summary figure of an ``analyze`` output set: the registry's entry.

    Attributes
    ----------
    name : str
        File stem (``figures/<name>.png``) and the key the report shows it by.
    draw : callable
        ``draw(o, formats)`` -> file name -> bytes (``{}`` when the figure does not apply).
    helper_rank : int
        Order in which the figures are given to the helper process: the longest first, so
        that the two processes end close together (the caller takes tasks back from the end).
    alt : str
        The report's alternative text of the image.
    """

    name: str
    draw: Callable[[AnalysisOutput, Sequence[str]], dict[str, bytes]]
    helper_rank: int
    alt: str


def analysis_figures(o: AnalysisOutput, formats: Sequence[str] = DEFAULT_FIGURE_FORMATS,
                     helper: Helper | None = None) -> dict[str, bytes]:
    """Every figure of an ``analyze`` output set: file name (``stem.png``, ...) -> bytes.

    PNG is always drawn (the report embeds it); ``formats`` adds SVG and/or PDF.  With a
    ``helper`` (:func:`ligfit.parallel.helper`) the figures are shared between it and this
    process: each figure, and each three QA figures, is one task; the helper takes them
    from the longest on, this process takes back the ones not yet begun from the other end.
    Both draw under the caller's matplotlib settings (:func:`_matplotlib_changes`), so the
    bytes are the same either way, and an error is the one a run without the helper raises.
    """
    return collect_figures(figure_tasks(o, formats, helper))


def figure_tasks(o: AnalysisOutput, formats: Sequence[str] = DEFAULT_FIGURE_FORMATS,
                 helper: Helper | None = None) -> FigureTasks:
    """The figures of :func:`analysis_figures`, given to ``helper`` at once (the caller
    can do other work, the tables, while it draws); :func:`collect_figures` returns them."""
    formats = ("png", *[f for f in formats if f != "png"])
    # a study too large to copy (parallel.shareable) keeps its summary figures, which need
    # the whole output, here; the QA tasks carry their own few specimens and fitted curves
    # only, so the helper draws those for a study of any size
    qa_helper = helper if helper is not None else Helper()
    helper = helper if helper is not None and shareable(o.study) else Helper()
    rc = _matplotlib_changes()  # drawn under the caller's settings in either process
    tasks = {name: helper.submit(_drawn_with, rc, summary_figure, o, name, formats)
             for name in _HELPER_ORDER}
    sp, an = o.study.specimens, o.analyses
    stems = specimen_file_stems([s.id for s in sp])
    qa = []
    for i in range(0, len(sp), QA_TASK_SPECIMENS):  # each task: its specimens only
        part = replace(o.study, specimens=sp[i: i + QA_TASK_SPECIMENS])
        ids = {s.id for s in part.specimens}
        fit = None if o.fit is None else replace(  # what the task draws and notes
            o.fit, data=[c for c in o.fit.data if c.specimen in ids],
            curves=[c for c in o.fit.curves if c.get("specimen") in ids])
        qa.append(qa_helper.submit(_drawn_with, rc, specimen_figures, part,
                                   an[i: i + QA_TASK_SPECIMENS], fit, stems))
    return FigureTasks(qa_helper, [*(tasks[n] for n in SUMMARY_FIGURES), *qa])


@dataclass(frozen=True)
class FigureTasks:
    """Figure tasks of :func:`figure_tasks`, in file order, and the helper that has them."""

    helper: Helper
    tasks: list[Any]


def collect_figures(ft: FigureTasks) -> dict[str, bytes]:
    """The figures of :func:`figure_tasks`: file name -> bytes, in file order (a task not
    yet begun by the helper is drawn here)."""
    # gather() collects from the end and raises the first error in this order
    figs: dict[str, bytes] = {}
    for part in ft.helper.gather(ft.tasks):
        figs.update(part)
    return figs


def _matplotlib_changes() -> dict[str, Any]:
    """The caller's matplotlib settings that differ from those its matplotlibrc gave at
    start-up (a style, a changed rcParam in a notebook), the backend aside: the helper
    starts with the same file, so drawing under these gives the same bytes in both.
    None when matplotlib is not loaded (nothing can have changed; and the helper can start
    drawing without waiting for this process to import it)."""
    if "matplotlib" not in sys.modules:
        return {}
    import matplotlib

    skip = ("backend", "backend_fallback", "interactive")
    return {k: v for k, v in matplotlib.rcParams.items()
            if k not in skip and k in matplotlib.rcParamsOrig and matplotlib.rcParamsOrig[k] != v}


def _drawn_with(settings: Mapping[str, Any], fn: Any, *args: Any) -> Any:
    """``fn(*args)`` under the matplotlib ``settings`` of :func:`_matplotlib_changes`."""
    import matplotlib

    with matplotlib.rc_context(dict(settings)):  # type: ignore[arg-type]  # keys checked at run time
        return fn(*args)


def _context(o: AnalysisOutput) -> tuple[Any, str, Study, Callable[..., dict[str, bytes]]]:
    """What every summary figure draws with: pyplot, the grouping column, the included
    specimens and a ``save`` that marks SYNTHETIC data."""
    def save_marked(fig_or_ax: Any, stem: str, fmts: Sequence[str]) -> dict[str, bytes]:
        if o.study.synthetic:
            mark_synthetic(getattr(fig_or_ax, "figure", fig_or_ax))
        return save(fig_or_ax, stem, fmts)

    # excluded specimens appear only in their QA figures
    return pyplot(), o.study.group_column, o.included, save_marked


# fixed layouts (see fixed_margins): inches for tick labels, axis labels and titles

def _draw_properties(o: AnalysisOutput, formats: Sequence[str]) -> dict[str, bytes]:
    plt, gcol, kept, save_marked = _context(o)
    kept_props = o.properties[~o.properties["excluded"].astype(bool)]
    extra = 0.17 * (tick_label_lines(group_tick_labels(kept.groups, gcol)) - 1)  # in
    fig, axes = plt.subplots(2, 4, figsize=(15, 7 + 2 * extra))
    for ax, prop in zip(axes.flat, PROPERTY_COLUMNS, strict=True):
        plot_property(kept_props, prop, gcol, o.pairwise, kept.groups, ax=ax)
    fixed_margins(fig, left=0.75, right=0.1, bottom=0.6 + extra, top=0.3, wspace=0.8,
                  hspace=0.9 + extra)
    return save_marked(fig, "properties", formats)


def _draw_rupture_sites(o: AnalysisOutput, formats: Sequence[str]) -> dict[str, bytes]:
    if not len(o.sites):
        return {}
    plt, gcol, kept, save_marked = _context(o)
    # groups in the order of every other figure (the table's order is its own)
    order = {str(g): k for k, g in enumerate(kept.groups)}
    sites = o.sites.iloc[sorted(range(len(o.sites)),
                                key=lambda i: order.get(str(o.sites.index[i]), len(order)))]
    extra = 0.17 * (tick_label_lines(group_tick_labels(
        [str(g) for g in sites.index], gcol)) - 1)
    fig, ax = plt.subplots(figsize=(5.4, 3.4 + extra))
    plot_rupture_sites(sites, gcol, ax=ax)
    fixed_margins(fig, left=0.6, right=1.95, bottom=0.45 + extra, top=0.2)
    return save_marked(fig, "rupture_sites", formats)


def _draw_curves(o: AnalysisOutput, formats: Sequence[str]) -> dict[str, bytes]:
    plt, _, kept, save_marked = _context(o)
    fig, ax = plt.subplots(figsize=(5.2, 3.6))
    plot_curves(kept, o.included_analyses, ax=ax)
    fixed_margins(fig, left=0.7, right=0.15, bottom=0.5, top=0.2)
    return save_marked(fig, "curves", formats)


def _draw_fit(o: AnalysisOutput, formats: Sequence[str]) -> dict[str, bytes]:
    plt, _, kept, save_marked = _context(o)
    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    plot_fit(o.average, o.fit_paper or o.fit, kept, ax=axes[0])
    plot_predictions(o.fit, o.prediction_rates, o.fit.settings.max_strain, ax=axes[1],
                     band=o.band, table=o.predictions)
    fixed_margins(fig, left=0.7, right=0.15, bottom=0.5, top=0.3, wspace=0.8)
    return save_marked(fig, "fit", formats)


def _draw_fit_diagnostics(o: AnalysisOutput, formats: Sequence[str]) -> dict[str, bytes]:
    plt, gcol, _, save_marked = _context(o)
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.8), width_ratios=[1.5, 1])
    plot_residuals(o.fit, ax=axes[0], group_by=gcol)
    plot_correlation(o.fit, ax=axes[1])
    fixed_margins(fig, left=0.7, right=0.1, bottom=0.75, top=0.3, wspace=1.1)
    return save_marked(fig, "fit_diagnostics", formats)


def _draw_literature(o: AnalysisOutput, formats: Sequence[str]) -> dict[str, bytes]:
    if o.literature is None:
        return {}
    plt, gcol, _, save_marked = _context(o)
    fig, axes = plt.subplots(2, 3, figsize=(14, 7.5))
    for ax, prop in zip(axes.flat, LITERATURE_PROPERTIES, strict=True):
        plot_literature(o.literature, prop, o.summary, gcol,
                        "this study (SYNTHETIC)" if o.study.synthetic else
                        "this study", ax=ax, legend=False)
    handles: dict[str, Any] = {}
    for ax in axes.flat:
        for h, lab in zip(*ax.get_legend_handles_labels(), strict=True):
            handles.setdefault(lab, h)
    fig.legend(handles.values(), handles.keys(), loc="lower center", ncol=5,
               frameon=False, fontsize=8)
    rows = -(-len(handles) // 5)  # a user's literature table may have many groups
    fixed_margins(fig, left=0.75, right=0.15, bottom=0.65 + 0.2 * rows, top=0.35,
                  wspace=0.85, hspace=0.6)
    fig.suptitle("Published human ACL groups (mean ± spread; spreads mix SD and SEM as "
                 "published) and this study (mean ± SEM)", fontsize=9)
    return save_marked(fig, "literature", formats)


#: The summary figures of an ``analyze`` output set, in the order of its files: the one
#: registry that the file names, the helper's schedule and the report's images follow.
SUMMARY_REGISTRY: tuple[SummaryFigure, ...] = (
    SummaryFigure("properties", _draw_properties, 0, "properties by rate"),
    SummaryFigure("rupture_sites", _draw_rupture_sites, 5, "rupture sites per rate"),
    SummaryFigure("curves", _draw_curves, 4, "loading curves"),
    SummaryFigure("fit", _draw_fit, 2, "average curves with model and predictions"),
    SummaryFigure("fit_diagnostics", _draw_fit_diagnostics, 3,
                  "residuals and parameter correlation"),
    SummaryFigure("literature", _draw_literature, 1, "comparison with published ACL data"),
)
#: Their names, in file order.
SUMMARY_FIGURES = tuple(f.name for f in SUMMARY_REGISTRY)
#: Their names in the order given to the helper process (:attr:`SummaryFigure.helper_rank`).
_HELPER_ORDER = tuple(f.name for f in sorted(SUMMARY_REGISTRY, key=lambda f: f.helper_rank))


@plain_text
def summary_figure(o: AnalysisOutput, name: str, formats: Sequence[str]) -> dict[str, bytes]:
    """One summary figure of :data:`SUMMARY_REGISTRY` in ``formats``: file name -> bytes
    (none for ``rupture_sites`` without sites or ``literature`` without a literature table).
    """
    for f in SUMMARY_REGISTRY:
        if f.name == name:
            return f.draw(o, formats)
    raise ValueError(f"unknown summary figure '{name}'; one of {', '.join(SUMMARY_FIGURES)}")


@plain_text
def stats_figures(s: StatsOutput,
                  formats: Sequence[str] = DEFAULT_FIGURE_FORMATS) -> dict[str, bytes]:
    """The figures of a ``stats`` output set: one per property, and the rupture sites, in each
    of ``formats``."""
    figs: dict[str, bytes] = {}

    def marked(ax: Any) -> Any:
        if s.synthetic:
            mark_synthetic(ax.figure)
        return ax

    for prop in dict.fromkeys(s.summary["property"]):
        figs.update(save(marked(plot_property(s.table, prop, s.group_by, s.pairwise,
                                              list(s.groups))), prop, formats))
    if s.sites is not None:
        figs.update(save(marked(plot_rupture_sites(s.sites, s.group_by)), "rupture_sites",
                         formats))
    return figs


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
