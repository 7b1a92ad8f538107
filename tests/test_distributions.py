"""ligfit's scipy.special-based distribution functions, ranks, Kruskal-Wallis, χ² test of
independence and Latin hypercube equal their scipy.stats counterparts (the reference
library), so that an analysis can skip importing scipy.stats (ligfit.stats.distributions)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import stats as sps

from ligfit.stats import distributions as dist
from ligfit.stats import chi2_independence, kruskal_wallis

Q = np.linspace(0.001, 0.999, 97)


@pytest.mark.parametrize("df", [1, 2, 3.5, 17, 1000])
def test_quantiles_and_tails_equal_scipy_stats_bit_for_bit(df: float) -> None:
    assert np.array_equal(dist.t_ppf(Q, df), sps.t.ppf(Q, df))
    assert np.array_equal(dist.chi2_ppf(Q, df), sps.chi2.ppf(Q, df))
    x = np.linspace(0.0, 40.0, 81)
    assert np.array_equal(dist.chi2_sf(x, df), sps.chi2.sf(x, df))


def test_normal_tail_equals_scipy_and_a_table_value() -> None:
    x = np.linspace(-8.0, 8.0, 161)
    assert np.array_equal(dist.norm_sf(x), sps.norm.sf(x))
    assert dist.norm_sf(1.959963984540054) == pytest.approx(0.025, rel=1e-12)  # z of 97.5 %


def test_t_quantile_matches_the_printed_table() -> None:
    # Student's t, two-sided 95 %: 12.706 (1 df), 2.571 (5 df), 2.228 (10 df); any table
    for df, t in [(1, 12.706), (5, 2.571), (10, 2.228)]:
        assert dist.t_ppf(0.975, df) == pytest.approx(t, abs=5e-4)


def test_average_ranks_equal_scipy_rankdata_with_ties() -> None:
    rng = np.random.default_rng(5)
    for _ in range(300):
        x = rng.integers(0, 6, size=int(rng.integers(1, 40))).astype(float)
        assert np.array_equal(dist.rank_average(x), sps.rankdata(x))
    assert dist.rank_average([3.0, 1.0, 3.0, 2.0]).tolist() == [3.5, 1.0, 3.5, 2.0]  # by hand


def test_kruskal_wallis_equals_scipy_with_and_without_ties() -> None:
    rng = np.random.default_rng(11)
    for k in range(200):
        groups = [rng.normal(size=int(rng.integers(2, 9))) for _ in range(int(rng.integers(2, 5)))]
        if k % 2:
            groups = [np.round(g, 0) for g in groups]  # many ties
        if len(np.unique(np.concatenate(groups))) < 2:
            continue
        H, p = kruskal_wallis(groups)
        ref = sps.kruskal(*groups)
        assert H == pytest.approx(float(ref.statistic), rel=1e-13, abs=1e-13)
        assert p == pytest.approx(float(ref.pvalue), rel=1e-12, abs=1e-15)


def test_chi2_independence_equals_scipy_chi2_contingency() -> None:
    rng = np.random.default_rng(2)
    for _ in range(100):
        t = rng.integers(1, 9, size=(int(rng.integers(2, 5)), int(rng.integers(2, 5))))
        chi2, p, dof = chi2_independence(t)
        ref = sps.chi2_contingency(t, correction=False)
        assert chi2 == pytest.approx(ref[0], rel=1e-13)
        assert p == pytest.approx(ref[1], rel=1e-12, abs=1e-15)
        assert dof == ref[2]


@pytest.mark.parametrize(("n", "d", "seed"), [(2, 4, 0), (5, 3, 12345), (1, 1, 7), (9, 22, 3)])
def test_latin_hypercube_equals_scipy_qmc_with_the_same_seed(n: int, d: int, seed: int) -> None:
    got = dist.latin_hypercube(n, d, seed)
    assert np.array_equal(got, sps.qmc.LatinHypercube(d=d, seed=seed).random(n))
    strata = np.sort(np.floor(got * n), axis=0)  # one point in each of the n strata
    assert np.array_equal(strata, np.tile(np.arange(n)[:, None], (1, d)))


def test_degenerate_inputs_are_refused_in_words() -> None:
    from ligfit.core.errors import LigfitError

    with pytest.raises(LigfitError, match="two or more groups"):
        kruskal_wallis([np.array([1.0, 2.0])])
    with pytest.raises(LigfitError, match="not all equal"):
        kruskal_wallis([np.array([1.0, 1.0]), np.array([1.0])])
    with pytest.raises(LigfitError, match="no empty row or column"):
        chi2_independence(np.array([[1, 2], [0, 0]]))
    with pytest.raises(LigfitError, match="at least 2 × 2"):
        chi2_independence(np.array([[1, 2, 3]]))
