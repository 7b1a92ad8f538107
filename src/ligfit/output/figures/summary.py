"""The summary figures of an ``analyze`` output set (one draw function each, laid out with
fixed margins) and the figures of a ``stats`` output set."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING, Any

from ...core.constants import DEFAULT_FIGURE_FORMATS
from ...properties.curve_analysis import PROPERTY_COLUMNS
from .plots import (
    CURVE_PANEL_TITLES,
    curve_panels,
    plot_correlation,
    plot_curves,
    plot_fit,
    plot_literature,
    plot_predictions,
    plot_property,
    plot_residuals,
    plot_rupture_sites,
)
from .render import save
from .style import (
    fixed_margins,
    group_tick_labels,
    keep_inside,
    mark_synthetic,
    plain_text,
    pyplot,
    tick_label_lines,
)

if TYPE_CHECKING:  # pragma: no cover
    from ...io.study import Study
    from ...pipeline import AnalysisOutput
    from ...stats.step import StatsOutput


#: The properties of the literature figure, one panel each.
LITERATURE_PROPERTIES = ("failure_force_N", "stiffness_N_per_mm", "energy_to_failure_Nmm",
                         "failure_stress_MPa", "youngs_modulus_MPa",
                         "strain_energy_density_mJ_per_mm3")


def _context(o: AnalysisOutput) -> tuple[Any, str, Study, Callable[..., dict[str, bytes]]]:
    """What every summary figure draws with: pyplot, the grouping column, the included
    specimens and a ``save`` that marks SYNTHETIC data."""
    def save_marked(fig_or_ax: Any, stem: str, fmts: Sequence[str]) -> dict[str, bytes]:
        fig = getattr(fig_or_ax, "figure", fig_or_ax)
        keep_inside(fig)  # legends and titles never clipped (a long group name)
        if o.study.synthetic:
            mark_synthetic(fig)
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
    # one panel per protocol family the study holds: relaxation over log time, loops with
    # their hysteresis, the ramps as force-elongation (a failure study: one panel as before)
    panels = curve_panels(kept) or ["loading"]
    fig, axes = plt.subplots(1, len(panels), figsize=(5.2 * len(panels), 3.6), squeeze=False)
    for ax, panel in zip(axes[0], panels, strict=True):
        plot_curves(kept, o.included_analyses, ax=ax, panel=panel)
        if len(panels) > 1:
            ax.set_title(CURVE_PANEL_TITLES[panel], fontsize=9, loc="left")
    fixed_margins(fig, left=0.7, right=0.15, bottom=0.5, top=0.35 if len(panels) > 1 else 0.2,
                  wspace=0.8)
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
