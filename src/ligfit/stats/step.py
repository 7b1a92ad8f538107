"""The computation behind ``ligfit stats``: group statistics, Dunn's test and rupture sites
of any per-specimen table (:func:`run_stats` turns a table into a frozen
:class:`StatsOutput`; nothing is written: :mod:`ligfit.output` renders and writes).
"""

from __future__ import annotations

import io
from dataclasses import dataclass
from itertools import combinations
from pathlib import Path

import pandas as pd

from ..core.errors import InputFileError, LigfitError
from ..core.neutral import csv_unprefixed_frame
from ..io import guard
from ..io.study import marked_synthetic, missing_group
from .groups import dunn, group_labels, group_order, group_sanity, group_statistics, rupture_sites
from .repeated import refuse_repeats


@dataclass(frozen=True, kw_only=True)
class StatsOutput:
    """Everything ``stats`` computed for one per-specimen table."""

    table: pd.DataFrame
    group_by: str
    groups: tuple[str, ...]
    summary: pd.DataFrame
    kruskal: pd.DataFrame
    pairwise: pd.DataFrame
    dunn: pd.DataFrame
    sites: pd.DataFrame | None
    #: the table's ``data`` column says SYNTHETIC (ligfit's generated studies): figures marked
    synthetic: bool = False


def read_table(path: str | Path) -> pd.DataFrame:
    """A per-specimen CSV table, with a ligfit error for a missing or unreadable file."""
    raw = guard.read_bytes(path, "per-specimen table", text=True)  # what it is, bounded
    guard.check_columns(raw, path)
    try:
        return csv_unprefixed_frame(pd.read_csv(io.BytesIO(raw)))  # '=x as ligfit writes it
    except (pd.errors.ParserError, pd.errors.EmptyDataError, UnicodeDecodeError) as exc:
        raise InputFileError(path, f"is not a readable CSV ({exc.__class__.__name__})",
                             "give a per-specimen CSV table with a header row") from None


def run_stats(df: pd.DataFrame, group_by: str, *, mwu: str = "exact",
              correction: str = "none", labels: dict[str, str] | None = None,
              source: str | Path | None = None, independent: bool = False) -> StatsOutput:
    """Group statistics, Dunn's test and rupture sites of any per-specimen table.

    Parameters
    ----------
    df : DataFrame
        One row per specimen.
    group_by : str
        The grouping column.
    mwu, correction : str
        As in :func:`run`.
    labels : dict, optional
        Group value -> label used in every output.
    source : path-like, optional
        The table's file, named in errors (:func:`stats_table`).
    independent : bool
        Test rows in which one specimen (``subject``, or a repeated ``specimen``) appears in
        several groups as if independent; without it such a table is refused
        (:class:`ligfit.stats.repeated.RepeatedMeasuresError`).
    """
    df, _ = stats_table(df, group_by, source)
    if not independent:
        refuse_repeats(df, group_by, source)
    if labels:
        df = df.copy()
        df[group_by] = group_labels(df[group_by]).map(lambda g: labels.get(g, g))
    s, kw, pw = group_statistics(df, group_by, mwu=mwu, correction=correction)
    dunn_rows = []
    for prop in dict.fromkeys(s["property"]):
        if not kw.loc[kw["property"] == prop, "H"].notna().any():
            continue  # no Kruskal-Wallis test, no post-hoc test
        m = dunn(df, group_by, prop, correction)
        for ga, gb in combinations(m.index, 2):
            dunn_rows.append({"property": prop, "group_a": ga, "group_b": gb,
                              "p": float(m.loc[ga, gb]), "correction": correction})
    tab = None
    if "rupture_site" in df.columns and group_by != "rupture_site":
        tab, _ = rupture_sites(df, group_by)
        if tab.empty:  # the column is there but no site was recorded
            tab = None
    groups = tuple(group_order(group_labels(df[group_by]).tolist()))
    synthetic = "data" in df.columns and marked_synthetic(df["data"].tolist())
    return StatsOutput(table=df, group_by=group_by, groups=groups, summary=s, kruskal=kw,
                       pairwise=pw, dunn=pd.DataFrame(dunn_rows), sites=tab,
                       synthetic=synthetic)


def stats_table(df: pd.DataFrame, group_by: str, source: str | Path | None = None
                ) -> tuple[pd.DataFrame, list[str]]:
    """The rows of a per-specimen table that statistics use, and warnings about its groups.

    Rows marked ``excluded`` (a properties.csv column) are left out, as ``analyze`` does.

    Parameters
    ----------
    df : DataFrame
        One row per specimen, as :func:`read_table` read it (row 1 of the file is the
        header, so the first specimen is row 2).
    group_by : str
        The grouping column.
    source : path-like, optional
        The table's file, named in errors.

    Raises
    ------
    InputFileError or LigfitError
        When the column is missing, or a row left in the statistics has no group (an empty
        cell would be a nameless group of its own).
    """
    notes = []
    if group_by not in df.columns:
        raise LigfitError(f"group-by column '{group_by}' is not in the table (columns: "
                          f"{', '.join(map(str, df.columns))}); name an existing column")
    ex = pd.Series(False, index=df.index)
    if "excluded" in df.columns:
        ex = df["excluded"].astype(str).str.strip().str.lower().isin({"true", "1", "yes"})
    blank = df[group_by].map(missing_group) & ~ex  # excluded rows are in no statistic
    if blank.any():
        rows = [int(i) + 2 for i in df.index[blank]]
        who = (f"specimen '{df.loc[blank, 'specimen'].iloc[0]}'" if "specimen" in df.columns
               else "a row")
        problem = (f"{who} has an empty {group_by} cell (every row in the statistics needs a "
                   "group" + (f"; {len(rows)} rows have none" if len(rows) > 1 else "") + ")")
        it, them = ("its", "the row") if len(rows) == 1 else ("their", "the rows")
        fix = f"fill in {it} {group_by}, delete {them}, or mark {them} excluded (excluded = True)"
        where = f"row{'s' if len(rows) > 1 else ''} {', '.join(map(str, rows))}, column {group_by}"
        if source is not None:
            raise InputFileError(source, problem, fix, where)
        raise LigfitError(f"{where}: {problem}; {fix}")
    if ex.any():
        ids = (", ".join(df.loc[ex, "specimen"].astype(str)) if "specimen" in df.columns
               else f"{int(ex.sum())} rows")
        notes.append(f"left out {int(ex.sum())} excluded specimen(s): {ids}")
        df = df[~ex].reset_index(drop=True)
    notes += group_sanity(df[group_by].tolist(), group_by)
    return df, notes
