"""The registry of the summary figures (:data:`SUMMARY_REGISTRY`, one
:class:`SummaryFigure` each) and the scheduling of every figure of an ``analyze`` output set
between this process and the worker pool (:func:`figure_tasks`)."""

from __future__ import annotations

import sys
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING, Any

from ...core.constants import DEFAULT_FIGURE_FORMATS
from ...core.parallel import Pool, shareable
from .specimen import QA_TASK_SPECIMENS, specimen_figures, specimen_file_stems
from .style import plain_text
from .summary import (
    _draw_curves,
    _draw_fit,
    _draw_fit_diagnostics,
    _draw_literature,
    _draw_properties,
    _draw_rupture_sites,
)

if TYPE_CHECKING:  # pragma: no cover
    from ...pipeline import AnalysisOutput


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
        Order in which the figures are given to the worker pool: the longest first, so
        that the processes end close together (the caller takes tasks back from the end).
    alt : str
        The report's alternative text of the image.
    """

    name: str
    draw: Callable[[AnalysisOutput, Sequence[str]], dict[str, bytes]]
    helper_rank: int
    alt: str


def analysis_figures(o: AnalysisOutput, formats: Sequence[str] = DEFAULT_FIGURE_FORMATS,
                     pool: Pool | None = None) -> dict[str, bytes]:
    """Every figure of an ``analyze`` output set: file name (``stem.png``, ...) -> bytes.

    PNG is always drawn (the report embeds it); ``formats`` adds SVG and/or PDF.  With a
    ``pool`` (:func:`ligfit.core.parallel.pool`) the figures are shared between its workers
    and this process: each figure, and each three QA figures, is one task; the workers take
    them from the longest on, this process takes back the ones not yet begun from the other
    end.
    Both draw under the caller's matplotlib settings (:func:`_matplotlib_changes`), so the
    bytes are the same either way, and an error is the one a run without workers raises.
    """
    return collect_figures(figure_tasks(o, formats, pool))


def figure_tasks(o: AnalysisOutput, formats: Sequence[str] = DEFAULT_FIGURE_FORMATS,
                 pool: Pool | None = None) -> FigureTasks:
    """The figures of :func:`analysis_figures`, given to ``pool`` at once (the caller
    can do other work, the tables, while it draws); :func:`collect_figures` returns them."""
    formats = ("png", *[f for f in formats if f != "png"])
    # a study too large to copy (parallel.shareable) keeps its summary figures, which need
    # the whole output, here; the QA tasks carry their own few specimens and fitted curves
    # only, so the workers draw those for a study of any size
    qa_pool = pool if pool is not None else Pool()
    whole = pool if pool is not None and shareable(o.study) else Pool()
    rc = _matplotlib_changes()  # drawn under the caller's settings in either process
    tasks = {name: whole.submit(_drawn_with, rc, summary_figure, o, name, formats)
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
        qa.append(qa_pool.submit(_drawn_with, rc, specimen_figures, part,
                                   an[i: i + QA_TASK_SPECIMENS], fit, stems))
    return FigureTasks(qa_pool, [*(tasks[n] for n in SUMMARY_FIGURES), *qa])


@dataclass(frozen=True)
class FigureTasks:
    """Figure tasks of :func:`figure_tasks`, in file order, and the pool that has them."""

    pool: Pool
    tasks: list[Any]


def collect_figures(ft: FigureTasks) -> dict[str, bytes]:
    """The figures of :func:`figure_tasks`: file name -> bytes, in file order (a task not
    yet begun by a worker is drawn here)."""
    # gather() collects from the end and raises the first error in this order
    figs: dict[str, bytes] = {}
    for part in ft.pool.gather(ft.tasks, desc="drawing figures", unit="task"):
        figs.update(part)
    return figs


def _matplotlib_changes() -> dict[str, Any]:
    """The caller's matplotlib settings that differ from those its matplotlibrc gave at
    start-up (a style, a changed rcParam in a notebook), the backend aside: a worker
    starts with the same file, so drawing under these gives the same bytes in both.
    None when matplotlib is not loaded (nothing can have changed; and a worker can start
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


#: The summary figures of an ``analyze`` output set, in the order of its files: the one
#: registry that the file names, the pool's schedule and the report's images follow.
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

#: Their names in the order given to the worker pool (:attr:`SummaryFigure.helper_rank`).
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
