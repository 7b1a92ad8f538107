"""Figures of the repeated-measures analysis (:mod:`ligfit.stats.repeated`): spaghetti plots."""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import numpy as np
import pandas as pd

from .figures.render import save
from .figures.style import _ax, mark_synthetic, plain_log_x

if TYPE_CHECKING:  # pragma: no cover
    from matplotlib.axes import Axes

    from ..pipeline import AnalysisOutput


def _level_value(v: str) -> float:
    try:
        return float(v)
    except ValueError:
        return float("nan")


def plot_spaghetti(table: pd.DataFrame, prop: str, level: str = "rate_level",
                   subject: str = "specimen", ax: Axes | None = None,
                   levels: Sequence[str] | None = None) -> Axes:
    """Each specimen's ``prop`` across the rate levels as a line, with the median per level.

    Parameters
    ----------
    table : DataFrame
        Long table, one row per specimen × level (e.g. the sub-failure rows of ramps.csv).
    prop : str
        The property column (its unit is in its name).
    level, subject : str
        Columns of the level and of the specimen.
    ax : matplotlib Axes, optional
        Drawn into; a new figure when None.
    levels : sequence of str, optional
        Level order (default: numeric order where the labels are numbers).

    Returns
    -------
    matplotlib Axes
    """
    ax = _ax(ax)
    d = table[[subject, level, prop]].copy()
    d[level] = d[level].astype(str)
    d[prop] = pd.to_numeric(d[prop], errors="coerce")
    order = list(levels) if levels is not None else sorted(
        dict.fromkeys(d[level]), key=lambda v: (np.isnan(_level_value(v)), _level_value(v), v))
    numeric = all(np.isfinite(_level_value(v)) and _level_value(v) > 0 for v in order)
    pos = {g: (_level_value(g) if numeric else float(i)) for i, g in enumerate(order)}
    wide = d.groupby([subject, level], sort=False)[prop].mean().unstack(level).reindex(
        columns=order)
    xs = np.array([pos[g] for g in order])
    for _, row in wide.iterrows():
        ax.plot(xs, row.to_numpy(float), "-o", color="0.6", lw=0.9, ms=3, alpha=0.8,
                gid="specimen_line")
    med = wide.median(axis=0, skipna=True).to_numpy(float)
    ax.plot(xs, med, "-s", color="#b03a48", lw=2.2, ms=6, gid="median", zorder=5,
            label=f"median (n = {len(wide)} specimens)")
    if numeric:
        ax.set_xscale("log")
        plain_log_x(ax)
        ax.set_xticks(xs)
        ax.set_xticklabels(order)
        ax.set_xlabel("strain rate (1/s)")
    else:
        ax.set_xticks(xs)
        ax.set_xticklabels(order)
        ax.set_xlabel(level)
    ax.set_ylabel(prop)
    ax.legend(fontsize=7, frameon=False)
    return ax


def repeated_figures(o: AnalysisOutput, formats: Sequence[str]) -> dict[str, bytes]:
    """Spaghetti figures ``repeated_<property>`` of an analysis with repeated measures."""
    if o.friedman is None:
        return {}
    out: dict[str, bytes] = {}
    for src, level, subj in (("ramps.csv", "rate_level", "specimen"),
                             ("properties.csv", o.study.group_column, "subject")):
        rows = o.friedman[o.friedman["table"] == src]
        if rows.empty:
            continue
        if src == "ramps.csv" and o.ramps is not None:
            t = o.ramps[o.ramps["rate_level"].astype(str).ne("") & ~o.ramps["excluded"]
                        .astype(bool)]
        else:
            t = o.properties[~o.properties["excluded"].astype(bool)]
        for prop in rows["property"]:
            ax = plot_spaghetti(t, str(prop), level, subj)
            if o.study.synthetic:
                mark_synthetic(ax.figure)
            stem = f"repeated_{prop}" if src == "ramps.csv" else f"repeated_subject_{prop}"
            out.update(save(ax, stem, formats))
    return out


def spaghetti_names(o: Any) -> list[str]:
    """Stems of the figures :func:`repeated_figures` draws, in order (for the report)."""
    if getattr(o, "friedman", None) is None:
        return []
    return [(f"repeated_{p}" if t == "ramps.csv" else f"repeated_subject_{p}")
            for p, t in zip(o.friedman["property"], o.friedman["table"], strict=True)]
