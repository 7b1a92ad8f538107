"""Group statistics as biomechanics papers report them (SPEC §3): ``groups`` (descriptives,
Kruskal–Wallis, Mann–Whitney U, Dunn, rupture sites), ``related`` (Wilcoxon signed-rank,
Friedman, mixed model), ``repeated`` (repeated measures over the ramps of one specimen),
``distributions`` (the t, χ² and normal quantiles the analysis needs without scipy.stats),
``step`` (the statistics step of a run).
"""

from __future__ import annotations

from .groups import (
    EXACT_MAX_COST,
    adjust,
    chi2_independence,
    dunn,
    group_label,
    group_sanity,
    group_statistics,
    kruskal_wallis,
    mann_whitney,
    mwu_exact_p,
    rupture_sites,
)

__all__ = ["EXACT_MAX_COST", "adjust", "chi2_independence", "dunn", "group_label",
           "group_sanity", "group_statistics", "kruskal_wallis", "mann_whitney", "mwu_exact_p",
           "rupture_sites"]
