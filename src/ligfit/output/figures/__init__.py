"""Figures and their layout, one module per job:

- :mod:`.style`: pyplot with the Agg backend, plain text, colours, fixed margins in inches,
  group tick labels, plain log axes, the SYNTHETIC mark;
- :mod:`.render`: a figure to PNG, SVG and PDF bytes (no date: identical runs, identical
  files);
- :mod:`.plots`: the plot functions of the summary figures and of a validation (each takes
  ``ax=None`` and returns the axes);
- :mod:`.specimen`: the QA figure of each specimen;
- :mod:`.summary`: the summary figures of an ``analyze`` output set (one draw function each)
  and the figures of a ``stats`` output set;
- :mod:`.registry`: :data:`SUMMARY_REGISTRY` (one :class:`SummaryFigure` per summary
  figure: file order, the helper's schedule, the report's image) and the scheduling of all
  figures between this process and the helper (:func:`analysis_figures`).

matplotlib is imported lazily (see :func:`pyplot`) and always with the non-interactive Agg
backend.  Every name is importable from ``ligfit.output.figures`` as before the split.
"""

from __future__ import annotations

from .plots import (
    _quiet_predict,
    fit_name,
    plot_correlation,
    plot_curves,
    plot_fit,
    plot_literature,
    plot_predictions,
    plot_property,
    plot_residuals,
    plot_rupture_sites,
    plot_validation,
    spread_column,
)
from .registry import (
    _HELPER_ORDER,
    SUMMARY_FIGURES,
    SUMMARY_REGISTRY,
    FigureTasks,
    SummaryFigure,
    _drawn_with,
    _matplotlib_changes,
    analysis_figures,
    collect_figures,
    figure_tasks,
    summary_figure,
)
from .render import PNG_COMPRESS_LEVEL, output_text_settings, png_bytes, save
from .specimen import (
    QA_LEGEND_PT,
    QA_LEGEND_Y,
    QA_TASK_SPECIMENS,
    QA_WARNING_PT,
    QA_WRAP_CHARS,
    _cleared_for_next,
    _failure_tested,
    _protocol_words,
    model_along_specimen,
    plot_specimen,
    qa_legend_height_pt,
    specimen_figures,
    specimen_file_stem,
    specimen_file_stems,
    specimen_notes,
)
from .style import (
    COLORS,
    ROTATE_GROUPS,
    TICK_LABEL_CHARS,
    Y_LABEL_SPACE_IN,
    _ax,
    fixed_margins,
    group_label,
    group_tick_labels,
    mark_synthetic,
    plain_log_x,
    plain_text,
    pyplot,
    sequential_colors,
    set_group_ticks,
    tick_label,
    tick_label_lines,
    ytick_label_width_in,
)
from .summary import (
    LITERATURE_PROPERTIES,
    _context,
    _draw_curves,
    _draw_fit,
    _draw_fit_diagnostics,
    _draw_literature,
    _draw_properties,
    _draw_rupture_sites,
    stats_figures,
)

#: Every name of the module before the split (code, tests and monkeypatches use them).
__all__ = [
    'COLORS', 'FigureTasks', 'LITERATURE_PROPERTIES', 'PNG_COMPRESS_LEVEL', 'QA_LEGEND_PT',
    'QA_LEGEND_Y', 'QA_TASK_SPECIMENS', 'QA_WARNING_PT', 'QA_WRAP_CHARS', 'ROTATE_GROUPS',
    'SUMMARY_FIGURES', 'SUMMARY_REGISTRY', 'SummaryFigure', 'TICK_LABEL_CHARS',
    'Y_LABEL_SPACE_IN', '_HELPER_ORDER', '_ax', '_cleared_for_next', '_context',
    '_draw_curves', '_draw_fit', '_draw_fit_diagnostics', '_draw_literature',
    '_draw_properties', '_draw_rupture_sites', '_drawn_with', '_failure_tested',
    '_matplotlib_changes', '_protocol_words', '_quiet_predict', 'analysis_figures',
    'collect_figures', 'figure_tasks', 'fit_name', 'fixed_margins', 'group_label',
    'group_tick_labels', 'mark_synthetic', 'model_along_specimen', 'output_text_settings',
    'plain_log_x', 'plain_text', 'plot_correlation', 'plot_curves', 'plot_fit',
    'plot_literature', 'plot_predictions', 'plot_property', 'plot_residuals',
    'plot_rupture_sites', 'plot_specimen', 'plot_validation', 'png_bytes', 'pyplot',
    'qa_legend_height_pt', 'save', 'sequential_colors', 'set_group_ticks',
    'specimen_figures', 'specimen_file_stem', 'specimen_file_stems', 'specimen_notes',
    'spread_column', 'stats_figures', 'summary_figure', 'tick_label', 'tick_label_lines',
    'ytick_label_width_in'
]
