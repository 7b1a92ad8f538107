"""The QA figure of each specimen (``figures/specimens/<stem>.png``): its curve as recorded,
every point the analysis picked, the fitted model along it, and its warnings."""

from __future__ import annotations

import re
import textwrap
from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

from ...core.errors import LigfitError
from ...core.neutral import terminal_text
from ...io.segments import record_protocol
from ...properties.protocols import hold_prony
from ...properties.strain import STRAIN_DIFFERENCE
from ...properties.table import analysis_notes
from ...report.curve_notes import fit_curve_notes
from ...stats.groups import group_label as stats_group_label
from .render import output_text_settings, png_bytes
from .style import (
    _ax,
    fixed_margins,
    keep_inside,
    mark_synthetic,
    plain_log_x,
    plain_text,
    pyplot,
)

if TYPE_CHECKING:  # pragma: no cover
    from matplotlib.axes import Axes

    from ...fitting import FitResult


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


def _draw_linear_region(ax: Axes, a: Any, grey: bool) -> None:
    """The linear region (shaded), its fitted line and the load-bearing zero of a QA figure.

    Parameters
    ----------
    ax : Axes
    a : CurveAnalysis
        Elongations (mm) from the load-bearing zero, drawn on the recorded axis
        (``zero_offset_mm`` added).
    grey : bool
        The specimen is excluded: drawn in grey.
    """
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


def _draw_picked_points(ax: Axes, sp: Any, a: Any, x: np.ndarray, F: np.ndarray,
                        grey: bool) -> None:
    """The points the analysis picked, on a QA figure: load-bearing zero and toe end on the
    loading curve, the offset-yield line (when the yield is an offset yield), yield and
    failure (or peak, when the protocol tests no failure).

    Parameters
    ----------
    ax : Axes
    sp : Specimen
    a : CurveAnalysis
    x, F : numpy.ndarray
        The recorded elongation (mm) and force (N).
    grey : bool
        The specimen is excluded: drawn in grey.
    """
    x0 = a.zero_offset_mm
    ls, le = x0 + a.linear_start_mm, x0 + a.linear_end_mm
    k, c = a.stiffness_N_per_mm, a.linear_intercept_N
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
            else "no yield before " + ("failure" if _failure_tested(sp) else "the peak"))
    ax.plot([x0 + a.failure_elongation_mm], [a.failure_force_N], "X",
            color="0.3" if grey else "#b03a48", ms=9, gid="failure", zorder=5,
            label=(f"failure {a.failure_force_N:.4g} N, {a.failure_elongation_mm:.3g} mm "
                   "from zero" if _failure_tested(sp) else
                   f"peak {a.failure_force_N:.4g} N, {a.failure_elongation_mm:.3g} mm "
                   "(no failure tested)"))


def _draw_model(ax: Axes, sp: Any, a: Any, F: np.ndarray, result: FitResult | None,
                grey: bool) -> None:
    """The fitted model along a specimen's curve on its QA figure (nothing when the fit in
    ``result`` does not have the specimen).

    A model far above the curve (a global fit it does not follow) would squash the recorded
    curve, which is what the figure is for: the axis then stays on the data (up to 1.15 x
    the peak force, N) and the legend says the model leaves it.
    """
    mod = model_along_specimen(result, sp.id, a.zero_offset_mm)
    if mod is None:
        return
    top = float(np.nanmax(F)) if F.size else 0.0
    off = top > 0 and float(np.nanmax(mod[1], initial=0.0)) > 1.25 * top
    label = f"fitted {result.model.name}" if result else "model"
    ax.plot(mod[0], mod[1], color="0.6" if grey else "#e07a1f", lw=1.3, alpha=0.9,
            gid="model", label=label + (" (above the axis)" if off else ""))
    if off:
        ax.set_ylim(min(0.0, float(np.nanmin(F))) - 0.05 * top, 1.15 * top)


def _draw_local_strain(ax: Axes, sp: Any, a: Any, F: np.ndarray, grey: bool,
                       step: int) -> None:
    """The local strain (extensometer, video) beside the crosshead, as the elongation it
    implies (local strain × L0 from the load-bearing zero), dashed: drawn when the material
    properties came from it and the two strains differ at failure by more than 5 % or the
    local channel ends before failure."""
    loc = getattr(sp.curve, "local_strain", None)
    if loc is None or getattr(a, "strain_source", "") != "local":
        return
    ratio = float(getattr(a, "local_failure_ratio", float("nan")))
    if ratio == ratio and abs(ratio - 1.0) <= STRAIN_DIFFERENCE:
        return
    xl = a.zero_offset_mm + np.asarray(loc, float) * sp.length_mm
    name = sp.curve.local_strain_column or "local strain"
    ax.plot(xl[::step], F[::step], color="0.6" if grey else "#2a7ab0", lw=0.9, ls="--",
            gid="local_strain", label=f"local strain × L0 ({name})")


def _qa_axes_and_legend(ax: Axes) -> Any:
    """Axis labels, at most 6 tick intervals per axis, and the legend below the axes of a
    QA figure; returns the legend.

    Six intervals are enough to read a QA curve and cost 12 % less drawing time than
    matplotlib's default (up to 10 on this width) over a study's QA figures.  The legend is
    below the axes (inside, it covered the curve), in a size the report's small multiples
    still show legibly; the warnings go below it (:func:`_annotate_warnings`).
    """
    ax.set_xlabel("Elongation as recorded (mm)")
    ax.set_ylabel("Force (N)")
    from matplotlib.ticker import MaxNLocator

    for axis in (ax.xaxis, ax.yaxis):
        axis.set_major_locator(MaxNLocator(nbins=6, steps=[1, 2, 2.5, 5, 10]))
    ax.spines[["top", "right"]].set_visible(False)
    return ax.legend(frameon=False, fontsize=QA_LEGEND_PT, loc="upper left",
                     bbox_to_anchor=(-0.02, QA_LEGEND_Y), ncol=2, columnspacing=1.0,
                     handlelength=1.6, borderaxespad=0.0)


def _qa_title(sp: Any, group_by: str) -> str:
    """A QA figure's title: id · group (with its unit) · protocol · EXCLUDED: reason,
    shortened to 90 characters, control characters shown escaped."""
    gl = stats_group_label(sp.group, group_by) if group_by else str(sp.group)
    title = f"{sp.id} · {gl}"
    rp = _protocol_words(sp)
    if rp:
        title += f" · {rp}"
    if sp.excluded:
        title += f" · EXCLUDED: {sp.exclude_reason}"
    return terminal_text(textwrap.shorten(title, 90))


def _annotate_warnings(ax: Axes, legend: Any, notes: Sequence[str], grey: bool) -> None:
    """The specimen's warnings (or "no warnings") as text below the legend of a QA figure,
    wrapped at :data:`QA_WRAP_CHARS` characters."""
    text = "\n".join(textwrap.fill(f"⚠ {w}", QA_WRAP_CHARS) for w in notes) if notes \
        else "no warnings"
    ax.annotate(text, xy=(0.0, QA_LEGEND_Y), xycoords="axes fraction",
                xytext=(0.0, -qa_legend_height_pt(len(legend.legend_handles)) - 4.0),
                textcoords="offset points", ha="left", va="top", fontsize=QA_WARNING_PT,
                color="#b03a48" if notes and not grey else "0.35", gid="warnings")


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
    ax = _ax(ax, (5.0, 3.6))
    grey = sp.excluded
    x = np.asarray(sp.curve.elongation_mm)
    F = np.asarray(sp.curve.force_N)
    step = max(1, len(x) // max_points)
    ax.plot(x[::step], F[::step], color="0.55" if grey else "#1f2933", lw=0.9, gid="curve",
            label="recorded curve")
    _draw_local_strain(ax, sp, a, F, grey, step)
    _draw_linear_region(ax, a, grey)
    _draw_picked_points(ax, sp, a, x, F, grey)
    _draw_model(ax, sp, a, F, result, grey)
    leg = _qa_axes_and_legend(ax)
    _draw_relaxation_inset(ax, sp, grey)
    ax.set_title(_qa_title(sp, group_by), fontsize=9, loc="left",
                 color="0.35" if grey else "black")
    _annotate_warnings(ax, leg, specimen_notes(sp, a, result), grey)
    return ax


def _draw_relaxation_inset(ax: Axes, sp: Any, grey: bool) -> None:
    """A relaxation record's hold, inset in the empty upper left of its QA figure: force
    over its peak against log time since the peak, with the two-term Prony fit dashed (the
    force–elongation axes show the hold as one vertical line)."""
    try:
        if record_protocol(sp).name != "relaxation":
            return
    except (LigfitError, AttributeError):
        return
    hold = hold_prony(sp.curve.time_s, sp.curve.force_N, sp.curve.elongation_mm)
    if hold is None:
        return
    t, y, fit = hold
    keep = t > 0
    ins = ax.inset_axes((0.08, 0.52, 0.4, 0.4))
    ins.set_gid("relaxation_inset")
    ins.plot(t[keep], y[keep], color="0.55" if grey else "#1f2933", lw=0.9)
    ins.plot(t[keep], fit[keep], "--", color="0.4" if grey else "#e07a1f", lw=0.9,
             gid="prony_fit")
    plain_log_x(ins)
    from matplotlib.ticker import LogLocator, MaxNLocator

    ins.xaxis.set_major_locator(LogLocator(numticks=4))
    ins.yaxis.set_major_locator(MaxNLocator(nbins=3))
    ins.patch.set_alpha(0.85)
    ins.tick_params(labelsize=6, length=2, pad=1)
    ins.set_title("hold: F/F_peak, Prony fit dashed", fontsize=6.5, loc="left", pad=2)
    ins.set_xlabel("time since the peak (s)", fontsize=6, labelpad=1)
    ins.spines[["top", "right"]].set_visible(False)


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
    """'protocol relaxation (detected: held 1800 s, force -77 %)' for a QA figure's title,
    with the deciding evidence in brief ('' when not judged)."""
    try:
        rp = record_protocol(sp)
    except (LigfitError, AttributeError):
        return ""
    if rp.source == "sheet":
        return f"protocol {rp.name} (sheet)"
    proto = getattr(sp.curve, "protocol", None)
    brief = getattr(proto, "brief", "") if proto is not None else ""
    doubt = ", ambiguous" if proto is not None and proto.ambiguous else ""
    return f"protocol {rp.name} (detected{': ' + brief if brief else ''}{doubt})"


def specimen_notes(sp: Any, a: Any, result: FitResult | None = None) -> list[str]:
    """The warnings a specimen's QA figure lists: its analysis's, its curve's import notes,
    the values set by hand, and each of its curves that the fit in ``result`` fits worse
    than the curve's mean force (R² < 0: the fit report's note, which the figure of that
    curve must not contradict with "no warnings")."""
    return analysis_notes(sp, a) + fit_curve_notes(sp.id, result)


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
            keep_inside(fig)  # a long group name, protocol or model name: never clipped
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
    for child in list(ax.child_axes):  # a relaxation record's inset
        child.remove()
    ax.relim()  # no data left: the next plot sets the limits afresh
    ax.ignore_existing_data_limits = True
    ax.set_autoscale_on(True)
    ax.set_prop_cycle(None)


#: Specimens per QA-figure task given to the helper process (about 0.15 s of drawing: the
#: second and third are drawn into the first one's figure, :func:`specimen_figures`).
QA_TASK_SPECIMENS = 3
