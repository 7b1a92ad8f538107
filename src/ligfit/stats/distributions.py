"""The few distribution functions ligfit needs, from :mod:`scipy.special`.

Why not :mod:`scipy.stats`: importing it costs 0.33 s on the development machine (it loads
every distribution, the QMC engines and more), a tenth of ``ligfit demo``, and every
analysis pays it twice (main and helper process).  Each function here calls the same
:mod:`scipy.special` routine that the :mod:`scipy.stats` method of the same name calls
(scipy 1.17), so the values are the same to the last bit; ``tests/test_distributions.py``
checks them against :mod:`scipy.stats` itself.

The Latin hypercube of the multi-start fits is here too (McKay, Beckman & Conover 1979,
Technometrics 21:239), drawn with the same random stream as
``scipy.stats.qmc.LatinHypercube(d, seed=seed).random(n)``.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from scipy import special


def t_ppf(q: Any, df: Any) -> Any:
    """Quantile of Student's t with ``df`` degrees of freedom (``scipy.stats.t.ppf``)."""
    return special.stdtrit(df, q)


def chi2_ppf(q: Any, df: Any) -> Any:
    """Quantile of χ² with ``df`` degrees of freedom (``scipy.stats.chi2.ppf``)."""
    return 2 * special.gammaincinv(np.asarray(df, float) / 2, q)


def chi2_sf(x: Any, df: Any) -> Any:
    """Upper tail P(χ² ≥ x) with ``df`` degrees of freedom (``scipy.stats.chi2.sf``)."""
    return special.chdtrc(df, x)


def norm_sf(x: Any) -> Any:
    """Upper tail of the standard normal, P(Z ≥ x) (``scipy.stats.norm.sf``)."""
    return special.ndtr(-np.asarray(x, float))


def rank_average(x: Any) -> np.ndarray:
    """Ranks 1…n of ``x``, ties given the mean of the ranks they span
    (``scipy.stats.rankdata(x, method="average")``)."""
    a = np.asarray(x, float).ravel()
    order = np.argsort(a, kind="mergesort")
    s = a[order]
    # start of each run of equal values, and the run's mean rank (1-based)
    starts = np.flatnonzero(np.r_[True, s[1:] != s[:-1]])
    ends = np.r_[starts[1:], len(s)]
    mean_rank = (starts + ends + 1) / 2.0
    ranks = np.empty(len(a))
    ranks[order] = np.repeat(mean_rank, ends - starts)
    return ranks


def latin_hypercube(n: int, d: int, seed: int | None) -> np.ndarray:
    """``n`` points of a random Latin hypercube in [0, 1)^d.

    Each column holds one point in each of the ``n`` equal strata, in random order and at a
    random place in its stratum: u = (π(i) − U)/n with π a random permutation of 1…n and U
    uniform on [0, 1).  Same draws, in the same order, as scipy's ``LatinHypercube``
    (scrambled, no optimisation), so the same ``seed`` gives the same points.
    """
    rng = np.random.default_rng(seed)
    u = rng.uniform(size=(n, d))
    perms = np.tile(np.arange(1, n + 1), (d, 1))
    for i in range(d):  # d ≤ a dozen parameters: not a hot loop
        rng.shuffle(perms[i, :])
    return (perms.T - u) / n
