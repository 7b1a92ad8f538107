"""The related-samples tests of a repeated-measures design, SPSS conventions
(ligfit/docs/statistics.md; :mod:`ligfit.stats.repeated` applies them to a study).

- :func:`wilcoxon_signed_rank` with its exact null distribution
  (:func:`signed_rank_exact_p`, for n ≤ :data:`EXACT_WILCOXON_MAX_N` without ties);
- :func:`friedman` (tie-corrected χ², Kendall's W, the exact permutation p:
  :func:`friedman_exact_p`, :func:`friedman_null_table`);
- :func:`mixed_model`, the random-intercept model log y = a + b log rate + u + e (REML).
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Sequence
from functools import lru_cache
from itertools import permutations
from typing import Any

import numpy as np

from ..core.errors import LigfitError
from .distributions import chi2_sf, norm_sf, rank_average

#: Exact signed-rank p up to this many non-zero differences (without ties), as SPSS.
EXACT_WILCOXON_MAX_N = 50
#: Exact Friedman p while the table of rank sums has at most this many cells.
EXACT_FRIEDMAN_CELLS = 250_000


@lru_cache(maxsize=64)
def _signed_rank_counts(n: int) -> np.ndarray:
    """Number of subsets of {1..n} with each sum 0..n(n+1)/2 (null distribution of T⁺)."""
    c = np.zeros(n * (n + 1) // 2 + 1)
    c[0] = 1.0
    for i in range(1, n + 1):
        c[i:] = c[i:] + c[:-i].copy()
    return c


def signed_rank_exact_p(t: float, n: int) -> float:
    """Two-sided exact p of the signed-rank statistic for n untied non-zero differences:
    2·P(T ≤ min(t, n(n+1)/2 − t)), capped at 1."""
    c = _signed_rank_counts(n)
    tmin = min(t, n * (n + 1) / 2 - t)
    return float(min(1.0, 2.0 * c[: int(math.floor(tmin + 1e-9)) + 1].sum() / 2.0**n))


def wilcoxon_signed_rank(a: Sequence[float], b: Sequence[float],
                         method: str = "auto") -> dict[str, Any]:
    """Two-sided Wilcoxon signed-rank test of paired values, SPSS conventions (module doc).

    Parameters
    ----------
    a, b : sequence of float
        Paired values (pairs with a NaN are dropped).
    method : {"auto", "exact", "asymptotic"}
        ``auto``: exact for n ≤ :data:`EXACT_WILCOXON_MAX_N` without ties, else asymptotic.
        ``exact`` with ties or zeros is refused (the exact distribution is for untied data).

    Returns
    -------
    dict
        ``W`` (sum of positive ranks of b − a), ``n`` (non-zero differences), ``z``, ``p``,
        ``method`` (``exact`` or ``asymptotic``), ``median_difference``.
    """
    x, y = np.asarray(a, float), np.asarray(b, float)
    ok = np.isfinite(x) & np.isfinite(y)
    d = y[ok] - x[ok]
    med = float(np.median(d)) if d.size else float("nan")
    d = d[d != 0]
    n = int(d.size)
    if n == 0:
        return {"W": float("nan"), "n": 0, "z": float("nan"), "p": float("nan"),
                "method": "", "median_difference": med}
    r = rank_average(np.abs(d))
    w = float(r[d > 0].sum())
    _, t = np.unique(np.abs(d), return_counts=True)
    ties = bool((t > 1).any())
    var = n * (n + 1) * (2 * n + 1) / 24.0 - float((t**3 - t).sum()) / 48.0
    z = (w - n * (n + 1) / 4.0) / math.sqrt(var) if var > 0 else 0.0
    zeros = int(ok.sum()) - n
    if method not in {"auto", "exact", "asymptotic"}:
        raise LigfitError(f"Wilcoxon method must be auto, exact or asymptotic; found '{method}'")
    if method == "exact" and (ties or zeros):
        raise LigfitError("the exact signed-rank p is for untied, non-zero differences; "
                          "use method='asymptotic' (or 'auto')")
    exact = method == "exact" or (method == "auto" and n <= EXACT_WILCOXON_MAX_N and not ties)
    p = signed_rank_exact_p(w, n) if exact else float(min(1.0, 2 * norm_sf(abs(z))))
    return {"W": w, "n": n, "z": z, "p": p, "method": "exact" if exact else "asymptotic",
            "median_difference": med}


def _friedman_stat(rank_sums: np.ndarray, n: int, k: int, sum_r2: float) -> Any:
    den = sum_r2 - n * k * (k + 1) ** 2 / 4.0
    num = (k - 1) * ((rank_sums - n * (k + 1) / 2.0) ** 2).sum(axis=-1)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(den > 1e-12, num / den, np.nan)


def _friedman_distribution(ranks: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
    """Null distribution of Friedman's χ² given each specimen's (mid)ranks: the χ² values
    and their probabilities (None when the table of rank sums would be too large)."""
    r0 = np.asarray(ranks, float)
    scale = 1 if np.all(r0 == np.rint(r0)) else 2  # mid-ranks are halves: doubled to integers
    rr = np.rint(scale * r0).astype(np.int64)
    n, k = rr.shape
    if k < 2 or n < 1:
        return None
    dims = k - 1
    size = int(rr.max(axis=1).sum()) + 1
    if size**dims > EXACT_FRIEDMAN_CELLS or n > 100:
        return None
    dist = np.zeros((size,) * dims)
    dist[(0,) * dims] = 1.0
    for row in rr:
        perms = np.array(sorted(set(permutations(row.tolist()))), np.int64)[:, :dims]
        new = np.zeros_like(dist)
        for pmt in perms:  # at most k! shifts per specimen
            src = tuple(slice(0, size - s) for s in pmt)
            dst = tuple(slice(s, size) for s in pmt)
            new[dst] += dist[src]
        dist = new / len(perms)
    total = int(rr.sum())
    sum_r2 = float((np.asarray(ranks, float) ** 2).sum())
    grid = np.stack(np.meshgrid(*[np.arange(size)] * dims, indexing="ij"), axis=-1)
    sums = np.concatenate([grid, total - grid.sum(axis=-1, keepdims=True)], axis=-1) / scale
    stat = _friedman_stat(sums, n, k, sum_r2)
    keep = dist > 0
    return stat[keep], dist[keep]


def friedman_exact_p(ranks: np.ndarray) -> float | None:
    """Exact permutation p of Friedman's χ² (None when the enumeration would be too large).

    ``ranks`` is n × k, each row the (mid)ranks of one specimen.  Every distinct
    permutation of each row is equally likely under the null; the joint distribution of
    the rank sums of the first k − 1 levels is built block by block (a convolution over a
    table of rank sums, doubled to integers), and p = P(χ² ≥ χ²_obs).
    """
    r = np.asarray(ranks, float)
    n, k = r.shape
    obs = float(_friedman_stat(r.sum(axis=0), n, k, float((r**2).sum())))
    tol = 1e-9 * max(1.0, abs(obs))
    if np.array_equal(np.sort(r, axis=1), np.tile(np.arange(1.0, k + 1), (n, 1))):
        table = friedman_null_table(n, k)  # untied: one table per (n, k), cached
        if table is None:
            return None
        vals, upper = table
        i = int(np.searchsorted(vals, obs - tol, side="left"))
        return float(upper[i]) if i < len(upper) else 0.0
    d = _friedman_distribution(r)
    if d is None:
        return None
    stat, prob = d
    return float(min(1.0, prob[stat >= obs - tol].sum()))


@lru_cache(maxsize=32)
def friedman_null_table(n: int, k: int) -> tuple[np.ndarray, np.ndarray] | None:
    """For untied data: the distinct χ² values of n specimens × k levels, ascending, and
    P(χ² ≥ value) for each (None when too large to enumerate)."""
    d = _friedman_distribution(np.tile(np.arange(1.0, k + 1), (n, 1)))
    if d is None:
        return None
    stat, prob = d
    vals, inv = np.unique(np.round(stat, 9), return_inverse=True)
    pv = np.bincount(inv.ravel(), weights=prob.ravel())
    upper = np.cumsum(pv[::-1])[::-1]
    return vals, np.minimum(upper, 1.0)


def friedman(values: np.ndarray, exact: bool = True) -> dict[str, Any]:
    """Friedman test and Kendall's W of an n × k table (specimens × levels, no NaN).

    Returns ``chi2``, ``df``, ``p`` (the exact p where enumerated, else asymptotic),
    ``p_exact`` (NaN when not enumerated), ``p_asymptotic``, ``kendall_w``, ``n``, ``k``,
    ``method``.
    """
    v = np.asarray(values, float)
    n, k = v.shape
    ranks = np.vstack([rank_average(row) for row in v]) if n else np.zeros((0, k))
    chi2 = float(_friedman_stat(ranks.sum(axis=0), n, k, float((ranks**2).sum())))
    p_as = float(chi2_sf(chi2, k - 1)) if math.isfinite(chi2) else float("nan")
    p_ex = friedman_exact_p(ranks) if exact and math.isfinite(chi2) else None
    return {"chi2": chi2, "df": k - 1, "p": p_ex if p_ex is not None else p_as,
            "p_exact": float("nan") if p_ex is None else p_ex, "p_asymptotic": p_as,
            "kendall_w": chi2 / (n * (k - 1)) if math.isfinite(chi2) else float("nan"),
            "n": n, "k": k, "method": "exact" if p_ex is not None else "asymptotic"}


def mixed_model(log_y: np.ndarray, log_rate: np.ndarray, groups: Sequence[str]
                ) -> dict[str, Any]:
    """Random-intercept linear mixed model log y = a + b log rate + u_specimen + e (REML).

    Returns ``rate_exponent`` (b), ``stderr``, ``ci95_low``, ``ci95_high`` (Wald, normal),
    ``intercept``, ``between_sd_log`` (SD of u), ``residual_sd_log``, ``note`` (statsmodels'
    warnings, e.g. a between-specimen variance on its boundary of 0).
    """
    import statsmodels.api as sm  # lazy: an import of ~1 s

    y = np.asarray(log_y, float)
    X = sm.add_constant(np.asarray(log_rate, float), has_constant="add")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        res = sm.MixedLM(y, X, groups=np.asarray(groups, dtype=object)).fit(reml=True)
    b = float(res.fe_params[1])
    se = float(res.bse_fe[1])
    ci = np.asarray(res.conf_int(alpha=0.05))[1]
    notes = sorted({str(w.message).split("\n")[0] for w in caught})
    return {"rate_exponent": b, "stderr": se, "ci95_low": float(ci[0]),
            "ci95_high": float(ci[1]), "intercept": float(res.fe_params[0]),
            "between_sd_log": float(np.sqrt(max(float(np.asarray(res.cov_re)[0, 0]), 0.0))),
            "residual_sd_log": float(np.sqrt(res.scale)),
            "note": "; ".join(notes)}


__all__ = ["EXACT_FRIEDMAN_CELLS", "EXACT_WILCOXON_MAX_N", "friedman", "friedman_exact_p",
           "friedman_null_table", "mixed_model", "signed_rank_exact_p", "wilcoxon_signed_rank"]
