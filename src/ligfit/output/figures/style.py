"""The look shared by every figure: pyplot with the Agg backend, plain text, colours, fixed
margins in inches, group tick labels, plain log axes and the SYNTHETIC mark.

matplotlib is imported lazily (see :func:`pyplot`) and always with the non-interactive Agg
backend.
"""

from __future__ import annotations

import functools
import textwrap
import warnings
from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING, Any, TypeVar, cast

from ...core.neutral import PLAIN_FIGURE_TEXT, terminal_text
from ...stats.groups import group_label as stats_group_label

if TYPE_CHECKING:  # pragma: no cover
    from matplotlib.axes import Axes


#: Longest group label drawn in full on an axis (longer ones end in '…').
TICK_LABEL_CHARS = 18

COLORS = ["#1b6ca8", "#e07a1f", "#3a9d5d", "#b03a48", "#7a5195", "#6c757d"]


_F = TypeVar("_F", bound=Callable[..., Any])

_plain_depth = 0  # calls of plain_text functions under way (matplotlib draws in one thread)


def plain_text(fn: _F) -> _F:
    """``fn`` drawing every text as written: mathtext and LaTeX off
    (:data:`ligfit.core.neutral.PLAIN_FIGURE_TEXT`), so that a label ``$\\bar{$`` from a sheet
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


def keep_inside(fig: Any, min_pt: float = 5.5) -> None:
    """Every legend and title of ``fig`` inside the figure's width: a title too wide is
    shortened (ending in "…"), a legend too wide drawn in a smaller font (not below
    ``min_pt``).  Call it after :func:`fixed_margins`; it measures the texts once (no
    drawing).  A long group name or a long model name then never runs off the edge."""
    r = fig.canvas.get_renderer()
    pad = 0.01 * fig.bbox.width  # text widths differ slightly with the output's hinting
    x0, x1 = fig.bbox.x0 + pad, fig.bbox.x1 - pad

    def excess(artist: Any) -> float:
        e = artist.get_window_extent(r)
        return max(0.0, x0 - e.x0) + max(0.0, e.x1 - x1)

    for ax in fig.axes:
        titles: list[Any] = [getattr(ax, n) for n in ("title", "_left_title", "_right_title")
                             if hasattr(ax, n)]
        for title in titles:
            text = title.get_text()
            while text and excess(title) > 0.5:
                width = title.get_window_extent(r).width
                keep = int(len(text) * max(0.5, 1 - excess(title) / max(width, 1.0))) - 1
                text = text[:max(1, keep)].rstrip(" ·,;:") + "…"
                title.set_text(text)
                if keep <= 1:
                    break
        legend = ax.get_legend()
        for _ in range(4):
            if legend is None or excess(legend) <= 0.5:
                break
            e = legend.get_window_extent(r)
            pt = legend.get_texts()[0].get_fontsize() if legend.get_texts() else min_pt
            size = max(min_pt, pt * (x1 - max(e.x0, x0)) / max(e.width, 1.0))
            for t in legend.get_texts():
                t.set_fontsize(size)
            if size <= min_pt:
                break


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
    control characters shown escaped (``\\x1b``, :func:`ligfit.core.neutral.terminal_text`)."""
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


def mark_synthetic(fig: Any, corner: str = "top") -> None:
    """Write SYNTHETIC in the top (or ``corner="bottom"``) right corner of a figure of
    generated (not measured) data."""
    y, va = (0.995, "top") if corner == "top" else (0.005, "bottom")
    fig.text(0.995, y, "SYNTHETIC", ha="right", va=va, fontsize=8, color="#b03a48",
             fontweight="bold", gid="synthetic")
