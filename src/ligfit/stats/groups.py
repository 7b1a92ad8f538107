"""Group statistics as biomechanics papers report them, with SPSS's conventions
(ligfit/docs/statistics.md).

- Descriptives: n, mean, SEM = SD(n − 1)/√n, median, min, max.
- Kruskal-Wallis H with tie correction, p from χ²(k − 1); effect size ε² = H/(n − 1).
- Pairwise Mann-Whitney U, two-sided.  ``exact``: SPSS "Exact Sig. [2*(1-tailed Sig.)]",
  2·P(U ≤ floor(U_obs)) under the null distribution of U for untied samples (no tie
  correction).  ``asymptotic``: SPSS "Asymp. Sig.", normal approximation with tie
  correction and no continuity correction.  Effect size: rank-biserial r = 1 − 2U/(n₁n₂),
  signed so that r > 0 when group_b tends to be larger.
- Dunn's post-hoc test (scikit-posthocs), rupture-site contingency table with the
  Fisher-Freeman-Halton exact test (and χ²).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from functools import lru_cache
from itertools import combinations
from typing import Any

import numpy as np
import pandas as pd

from ..core.errors import LigfitError
from .distributions import chi2_sf, norm_sf, rank_average

NON_PROPERTY = {"specimen", "strain_rate_per_s", "rupture_site", "length_mm", "area_mm2",
                "crosshead_mm_per_s", "linear_start_mm", "linear_end_mm", "linear_r2",
                "toe_end_mm", "yield_elongation_mm", "yield_force_N", "area_mm2_inferred",
                "resting_length_mm_inferred", "group", "excluded"}
#: relative distance under which two numeric group values are suspiciously close
CLOSE_GROUPS = 0.15
#: units of grouping columns whose name does not end in a unit
_UNIT_SUFFIXES = (("_per_s", "s⁻¹"), ("_mm_per_s", "mm/s"), ("_mm2", "mm²"), ("_mm", "mm"),
                  ("_N", "N"), ("_MPa", "MPa"), ("_s", "s"), ("_deg", "°"), ("_C", "°C"),
                  ("_y", "y"), ("_kg", "kg"))


def group_order(values: Sequence[object]) -> list[str]:
    """Distinct labels, numerically sorted when all are numbers, else first-seen order."""
    labels = list(dict.fromkeys(str(v) for v in values))
    try:
        return sorted(labels, key=float)
    except ValueError:
        return labels


def group_unit(group_by: str) -> str:
    """Unit of a grouping column from its name (``strain_rate_per_s`` -> ``s⁻¹``), else ""."""
    for suffix, unit in sorted(_UNIT_SUFFIXES, key=lambda t: -len(t[0])):
        if group_by.endswith(suffix) and len(group_by) > len(suffix):
            return unit
    return ""


def group_label(group: object, group_by: str) -> str:
    """How a group is printed: its value with the grouping column's unit (``0.003 s⁻¹``).

    A column without a unit in its name prints the bare value (``incubated``); say the
    column's name beside it (:func:`group_title`).  An empty group (an excluded specimen's
    blank cell) prints ``no group``.
    """
    if not str(group).strip():  # an excluded specimen may leave its group empty
        return "no group"
    unit = group_unit(group_by)
    return f"{group} {unit}" if unit else str(group)


def group_title(group_by: str) -> str:
    """The grouping column's name for headings and axis labels (``strain rate``).

    The unit goes with each value (:func:`group_label`).
    """
    return {"strain_rate_per_s": "strain rate", "crosshead_mm_per_s": "crosshead speed"}.get(
        group_by, group_by)


def group_sanity(values: Sequence[object], group_by: str) -> list[str]:
    """Warnings about the groups a column forms: groups of one, numeric values close together.

    Parameters
    ----------
    values : sequence
        The grouping column, one value per specimen (included specimens only).
    group_by : str
        Its name, used in the messages.

    Returns
    -------
    list of str
        One sentence per problem; empty when the groups look deliberate.
    """
    labels = [str(v) for v in group_labels(pd.Series(list(values), dtype=object))]
    counts = pd.Series(labels).value_counts()
    out = []
    ones = [g for g in group_order(labels) if counts.get(g, 0) == 1]
    if ones:
        out.append(f"{len(ones)} group(s) of {group_by} with one specimen "
                   f"({', '.join(group_label(g, group_by) for g in ones)}): no pairwise "
                   "test with them (n = 1: no test), and no Kruskal–Wallis test unless two "
                   "groups have two or more")
    try:
        nums = sorted({float(g) for g in counts.index})
    except ValueError:
        return out
    for a, b in zip(nums, nums[1:], strict=False):
        if abs(b - a) <= CLOSE_GROUPS * max(abs(a), abs(b)):
            out.append(f"groups {group_label(f'{a:g}', group_by)} and "
                       f"{group_label(f'{b:g}', group_by)} of {group_by} are within "
                       f"{CLOSE_GROUPS:.0%} of each other: did you mean one group? (fix the "
                       "value in the sheet or add a group column)")
    return out


def group_labels(series: pd.Series) -> pd.Series:
    def fmt(v: object) -> str:
        if isinstance(v, float) and v.is_integer():
            return f"{v:g}"
        return f"{v:g}" if isinstance(v, float) else str(v)
    return series.map(fmt)


def property_columns(df: pd.DataFrame, group_by: str) -> list[str]:
    """Numeric columns of a per-specimen table other than identifiers and geometry."""
    cols = []
    for c in df.columns:
        if c == group_by or c in NON_PROPERTY:
            continue
        if pd.api.types.is_numeric_dtype(df[c]) and df[c].notna().any():
            cols.append(c)
    return cols


def describe(values: Sequence[float]) -> dict[str, float]:
    """n, mean, SEM (n − 1), median, min, max of the finite values."""
    x = np.asarray(values, float)
    x = x[np.isfinite(x)]
    n = len(x)
    sem = float(np.std(x, ddof=1) / math.sqrt(n)) if n > 1 else float("nan")
    return {"n": n, "mean": float(x.mean()) if n else float("nan"), "sem": sem,
            "median": float(np.median(x)) if n else float("nan"),
            "min": float(x.min()) if n else float("nan"),
            "max": float(x.max()) if n else float("nan")}


#: the exact Mann-Whitney p is computed when min(n₁, n₂)·n₁·n₂ is at most this (its cost in
#: integer additions; 100 + 100 specimens: ~0.1 s, memory ~ n₁·n₂ floats); above it the
#: asymptotic p is used and ``pairwise.csv`` says so (SPSS limits its exact tests by time)
EXACT_MAX_COST = 1_000_000


def exact_is_cheap(n1: int, n2: int) -> bool:
    """Whether the exact Mann-Whitney distribution of n₁ + n₂ untied values is cheap
    (:data:`EXACT_MAX_COST`)."""
    return min(n1, n2) * n1 * n2 <= EXACT_MAX_COST


def _u_counts(n1: int, n2: int) -> np.ndarray:
    """Number of arrangements giving each U = 0..n1·n2 for untied samples (exact integers).

    The coefficients of the Gaussian binomial [n1+n2 choose n1]_q =
    Π_{i=1..m} (1 − q^(n+i)) / (1 − q^i), m = min(n1, n2), n = max(n1, n2): each factor's
    numerator is a shifted subtraction, its denominator a running sum with stride i (one
    cumulative sum over a reshaped array).  Time ~ m·n1·n2 integer additions, memory one
    array of n1·n2 + 1 integers.
    """
    m, n = min(n1, n2), max(n1, n2)
    size = m * n + 1
    c = np.zeros(size, dtype=object)
    c[0] = 1
    for i in range(1, m + 1):
        s = n + i
        if s < size:
            c[s:] = c[s:] - c[:-s].copy()
        padded = np.zeros(-(-size // i) * i, dtype=object)
        padded[:size] = c
        c = np.cumsum(padded.reshape(-1, i), axis=0).reshape(-1)[:size]
    return c


@lru_cache(maxsize=64)
def _u_cdf(n1: int, n2: int) -> np.ndarray:
    """P(U ≤ k), k = 0..n1·n2, each the correctly rounded quotient of exact integers."""
    counts = _u_counts(n1, n2)
    cum = np.cumsum(counts)
    total = cum[-1]
    return np.array([int(x) / total for x in cum], dtype=float)


def mwu_exact_p(u: float, n1: int, n2: int) -> float:
    """SPSS exact two-sided p: 2·P(U ≤ floor(u)) for untied samples, capped at 1."""
    k = int(math.floor(u + 1e-9))
    p = 2 * float(_u_cdf(n1, n2)[k])
    return float(min(1.0, p))


def kruskal_wallis(samples: Sequence[np.ndarray]) -> tuple[float, float]:
    """Kruskal-Wallis H with the tie correction, and its p from χ²(k − 1).

    H = [12 / (N(N + 1)) Σ R_i²/n_i − 3(N + 1)] / [1 − Σ(t³ − t)/(N³ − N)], R_i the rank sum
    of group i, t the sizes of the runs of tied values (Kruskal & Wallis 1952, JASA 47:583;
    SPSS's algorithm).  Equal to ``scipy.stats.kruskal`` (tests); written here so that an
    analysis does not import :mod:`scipy.stats` (:mod:`ligfit.stats.distributions`).  Needs two or
    more groups and not all values equal.
    """
    n = [len(x) for x in samples]
    N = sum(n)
    if len(n) < 2 or min(n) < 1:
        raise LigfitError(f"Kruskal-Wallis needs two or more groups, each with a value; found "
                          f"group sizes {n}")
    pooled = np.concatenate([np.asarray(x, float) for x in samples])
    if np.all(pooled == pooled[0]):
        raise LigfitError("Kruskal-Wallis needs values that are not all equal (no ranks to "
                          "compare)")
    ranks = rank_average(pooled)
    _, t = np.unique(pooled, return_counts=True)
    t = t.astype(float)
    ties = 1 - np.sum(t**3 - t) / (N**3 - N)
    bounds = np.cumsum([0, *n])
    ssbn = sum(np.sum(ranks[bounds[i]:bounds[i + 1]]) ** 2 / n[i] for i in range(len(n)))
    h = 12.0 / (N * (N + 1)) * ssbn - 3 * (N + 1)
    h /= ties
    return float(h), float(chi2_sf(h, len(n) - 1))


def chi2_independence(table: np.ndarray) -> tuple[float, float, int]:
    """Pearson's χ² test of independence of an r × c table of counts, no continuity
    correction: (χ², p, degrees of freedom).  Equal to ``scipy.stats.chi2_contingency(...,
    correction=False)`` (tests)."""
    o = np.asarray(table, float)
    if o.ndim != 2 or min(o.shape) < 2 or (o.sum(axis=1) == 0).any() or \
            (o.sum(axis=0) == 0).any():
        raise LigfitError(f"a χ² test of independence needs a table of at least 2 × 2 counts "
                          f"with no empty row or column; found shape {o.shape}")
    expected = np.outer(o.sum(axis=1), o.sum(axis=0)) / o.sum()
    stat = float(((o - expected) ** 2 / expected).sum())
    dof = (o.shape[0] - 1) * (o.shape[1] - 1)
    return stat, float(chi2_sf(stat, dof)), dof


def mann_whitney(a: Sequence[float], b: Sequence[float], method: str = "exact"
                 ) -> dict[str, Any]:
    """Two-sided Mann-Whitney U test with SPSS's conventions.

    Returns U (the smaller of U_a, U_b), z (tie-corrected), p, rank-biserial r and
    ``method``, the p actually computed: ``exact`` is used only where it is cheap
    (:func:`exact_is_cheap`), else ``asymptotic``.
    """
    x = np.asarray(a, float)
    y = np.asarray(b, float)
    x, y = x[np.isfinite(x)], y[np.isfinite(y)]
    n1, n2 = len(x), len(y)
    if n1 == 0 or n2 == 0:
        raise LigfitError("Mann-Whitney needs at least one value per group")
    ranks = rank_average(np.concatenate([x, y]))
    u1 = float(ranks[:n1].sum() - n1 * (n1 + 1) / 2)
    u2 = n1 * n2 - u1
    u = min(u1, u2)
    N = n1 + n2
    _, t = np.unique(np.concatenate([x, y]), return_counts=True)
    tie = float(((t**3 - t).sum()) / (N * (N - 1))) if N > 1 else 0.0
    var = n1 * n2 / 12.0 * ((N + 1) - tie)
    z = (u - n1 * n2 / 2.0) / math.sqrt(var) if var > 0 else 0.0
    if method == "exact" and exact_is_cheap(n1, n2):
        p = mwu_exact_p(u, n1, n2)
    elif method in ("exact", "asymptotic"):
        method = "asymptotic"
        p = float(2 * norm_sf(abs(z)))
    else:
        raise LigfitError(f"Mann-Whitney method must be 'exact' or 'asymptotic'; found "
                          f"'{method}'")
    return {"U": u, "z": z, "p": p, "r_rank_biserial": 1.0 - 2.0 * u1 / (n1 * n2),
            "n_a": n1, "n_b": n2, "method": method}


MWU_LABELS = {"exact": "exact (SPSS Exact Sig. [2*(1-tailed Sig.)], untied, floor(U))",
              "asymptotic": "asymptotic (SPSS Asymp. Sig., tie-corrected, no continuity)"}
#: appended to the method of a pairwise test asked exact but too large for it
EXACT_SKIPPED = (f"; exact not computed: groups too large (min(n1,n2)*n1*n2 > "
                 f"{EXACT_MAX_COST:g})")


def adjust(p: Sequence[float], correction: str) -> np.ndarray:
    """Bonferroni or Holm adjustment of a family of p values (``none`` returns them)."""
    pv = np.asarray(p, float)
    m = len(pv)
    if correction == "none" or m == 0:
        return pv
    if correction == "bonferroni":
        return np.minimum(1.0, pv * m)
    if correction == "holm":
        order = np.argsort(pv)
        adj = np.empty(m)
        running = 0.0
        for rank, i in enumerate(order):
            running = max(running, (m - rank) * pv[i])
            adj[i] = min(1.0, running)
        return adj
    raise LigfitError(f"correction must be none, bonferroni or holm; found '{correction}'")


#: The columns of the pairwise table (``pairwise.csv``), in order.
PAIRWISE_COLUMNS = ["property", "group_a", "group_b", "U", "p", "method", "z", "p_unadjusted",
                    "correction", "r_rank_biserial", "note"]


def _groups_and_properties(df: pd.DataFrame, group_by: str,
                           properties: Sequence[str] | None, order: Sequence[str] | None
                           ) -> tuple[pd.Series, list[str], list[str]]:
    """The group label of each row, the groups (``order``, else :func:`group_order`) and the
    properties to compare (default: every numeric property column); refuses a missing
    column, a single group and a table without properties."""
    if group_by not in df.columns:
        raise LigfitError(f"group-by column '{group_by}' is not in the table (columns: "
                          f"{', '.join(df.columns)}); name an existing column")
    labels = group_labels(df[group_by])
    groups = list(order) if order else group_order(labels.tolist())
    if len(groups) < 2:
        raise LigfitError(f"column '{group_by}' has only one group; statistics need two or more")
    props = list(properties) if properties else property_columns(df, group_by)
    if not props:
        raise LigfitError("the table has no numeric property columns to compare")
    return labels, groups, props


def _kruskal_row(prop: str, groups: Sequence[str], samples: Sequence[np.ndarray]
                 ) -> dict[str, Any]:
    """The Kruskal–Wallis row of one property (``kruskal_wallis.csv``).

    Every group with data is kept (as SPSS), but the test needs two groups of at least two
    values; otherwise H and p are NaN and the note says why.  ε² = H / (n − 1).
    """
    single = [g for g, x in zip(groups, samples, strict=True) if len(x) == 1]
    usable = [x for x in samples if len(x)]
    n_total = sum(len(x) for x in usable)
    note = (f"includes group(s) {', '.join(single)} with n = 1" if single else "")
    if sum(len(x) >= 2 for x in usable) < 2:
        usable = [x for x in usable if len(x) >= 2]
    if len(usable) >= 2 and len(np.unique(np.concatenate(usable))) > 1:
        H, p = kruskal_wallis(usable)
        return {"property": prop, "H": float(H), "df": len(usable) - 1, "p": float(p),
                "epsilon_squared": float(H) / (n_total - 1), "n": n_total, "note": note}
    why = ("n = 1: no test" if single and len(usable) < 2 else
           "fewer than two groups with data" if len(usable) < 2 else
           "all values equal: no test")
    return {"property": prop, "H": float("nan"), "df": max(len(usable) - 1, 0),
            "p": float("nan"), "epsilon_squared": float("nan"), "n": n_total, "note": why}


def _pairwise_rows(prop: str, groups: Sequence[str], samples: Sequence[Any],
                   mwu: str, correction: str) -> list[dict[str, Any]]:
    """The pairwise Mann–Whitney rows of one property (``pairwise.csv``; ``samples``: the
    values of each group, arrays in the units of the property): the tests of every
    two groups of at least two values, p adjusted over them (``correction``), then a row
    "n = 1: no test" for each pair with a group of one value."""
    label = MWU_LABELS[mwu] if mwu in MWU_LABELS else mwu
    pairs = [(ga, xa, gb, xb) for (ga, xa), (gb, xb) in
             combinations(zip(groups, samples, strict=True), 2) if len(xa) and len(xb)]
    tests = [(ga, gb, mann_whitney(xa, xb, mwu)) for ga, xa, gb, xb in pairs
             if len(xa) >= 2 and len(xb) >= 2]
    adj = adjust([t["p"] for _, _, t in tests], correction)
    rows = []
    for (ga, gb, t), pa in zip(tests, adj, strict=True):
        skipped = mwu == "exact" and t["method"] != "exact"
        rows.append({"property": prop, "group_a": ga, "group_b": gb, "U": t["U"],
                     "p": float(pa), "method": MWU_LABELS[t["method"]]
                     + (EXACT_SKIPPED if skipped else ""), "z": t["z"],
                     "p_unadjusted": t["p"], "correction": correction,
                     "r_rank_biserial": t["r_rank_biserial"],
                     "note": (f"exact p not computed: n = {t['n_a']} + {t['n_b']} is above "
                              "the exact test's size limit; asymptotic p"
                              if skipped else "")})
    for ga, xa, gb, xb in pairs:
        if len(xa) < 2 or len(xb) < 2:
            rows.append({"property": prop, "group_a": ga, "group_b": gb, "U": float("nan"),
                         "p": float("nan"), "method": label, "z": float("nan"),
                         "p_unadjusted": float("nan"), "correction": correction,
                         "r_rank_biserial": float("nan"), "note": "n = 1: no test"})
    return rows


def group_statistics(df: pd.DataFrame, group_by: str, properties: Sequence[str] | None = None,
                     mwu: str = "exact", correction: str = "none",
                     order: Sequence[str] | None = None
                     ) -> tuple[pd.DataFrame, pd.DataFrame, pd.DataFrame]:
    """The three statistics tables of ligfit/docs/file-formats.md for a per-specimen table.

    Returns
    -------
    group_summary, kruskal_wallis, pairwise : DataFrame
        Columns as ligfit/docs/file-formats.md (plus effect sizes and the z of each pairwise test).
    """
    labels, groups, props = _groups_and_properties(df, group_by, properties, order)
    summary, kw, pw = [], [], []
    for prop in props:
        vals = pd.to_numeric(df[prop], errors="coerce")
        samples = [vals[labels == g].dropna().to_numpy(float) for g in groups]
        for g, x in zip(groups, samples, strict=True):
            summary.append({"property": prop, "group": g, **describe(x)})
        kw.append(_kruskal_row(prop, groups, samples))
        pw.extend(_pairwise_rows(prop, groups, samples, mwu, correction))
    return pd.DataFrame(summary), pd.DataFrame(kw), pd.DataFrame(pw, columns=PAIRWISE_COLUMNS)


def dunn(df: pd.DataFrame, group_by: str, prop: str, correction: str = "none") -> pd.DataFrame:
    """Dunn's post-hoc p values (scikit-posthocs), tie-corrected; matrix by group."""
    import scikit_posthocs as sp

    labels = group_labels(df[group_by])
    d = pd.DataFrame({"v": pd.to_numeric(df[prop], errors="coerce"), "g": labels}).dropna()
    adjust_map = {"none": None, "bonferroni": "bonferroni", "holm": "holm"}
    m = sp.posthoc_dunn(d, val_col="v", group_col="g", p_adjust=adjust_map[correction])
    order = [g for g in group_order(labels.tolist()) if g in m.index]
    return m.loc[order, order]


def _ffh_exact(table: np.ndarray) -> float:
    """Fisher-Freeman-Halton exact p: sum of P(tables) ≤ P(observed), fixed margins."""
    from scipy.special import gammaln

    rows = table.sum(axis=1)
    cols = table.sum(axis=0)
    n = int(table.sum())
    const = gammaln(rows + 1).sum() + gammaln(cols + 1).sum() - gammaln(n + 1)

    def logp(t: np.ndarray) -> float:
        return float(const - gammaln(t + 1).sum())

    p_obs = logp(table)
    total = 0.0
    r, c = table.shape
    count = 0

    def rec(i: int, colrem: np.ndarray, cells: list[np.ndarray]) -> None:
        nonlocal total, count
        if i == r - 1:
            t = np.array(cells + [colrem])
            lp = logp(t)
            count += 1
            if lp <= p_obs + 1e-7:
                total += math.exp(lp)
            return
        need = rows[i]

        def fill(j: int, left: int, row: list[int]) -> None:
            if j == c - 1:
                if left <= colrem[j]:
                    rec(i + 1, colrem - np.array(row + [left]), cells + [np.array(row + [left])])
                return
            for v in range(min(left, colrem[j]) + 1):
                fill(j + 1, left - v, row + [v])

        fill(0, int(need), [])

    rec(0, cols.astype(int), [])
    return min(1.0, total)


def rupture_sites(df: pd.DataFrame, group_by: str, site_column: str = "rupture_site"
                  ) -> tuple[pd.DataFrame, dict[str, float]]:
    """Counts of rupture sites by group, with Fisher-Freeman-Halton exact and χ² tests."""
    if site_column not in df.columns:
        raise LigfitError(f"column '{site_column}' is not in the table; add rupture sites")
    if group_by == site_column:
        raise LigfitError(f"rupture sites cannot be counted by '{site_column}' itself; group by "
                          "another column")
    d = df[[group_by, site_column]].copy()
    d[group_by] = group_labels(d[group_by])
    d = d[d[site_column].astype(str).str.strip() != ""]
    tab = pd.crosstab(d[group_by], d[site_column])
    tab = tab.loc[[g for g in group_order(tab.index.tolist())]]
    t = tab.to_numpy()
    tests: dict[str, float] = {"n": float(t.sum())}
    if t.shape[0] >= 2 and t.shape[1] >= 2:
        chi2, p, dof = chi2_independence(t)
        tests.update({"chi2": float(chi2), "chi2_df": float(dof), "chi2_p": float(p)})
        tests["fisher_freeman_halton_p"] = _ffh_exact(t) if t.sum() <= 60 else float("nan")
    return tab, tests
