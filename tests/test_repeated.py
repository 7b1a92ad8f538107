"""Repeated-measures statistics (issue 31): per-ramp properties (ramps.csv), Friedman with its
exact p, Kendall's W, Wilcoxon signed-rank with SPSS's conventions, the mixed model's rate
exponent, and the refusal of independent-group tests on repeated specimens.

Every study here is SYNTHETIC: multi-ramp records generated with a known power law of rate.
"""

from __future__ import annotations

import math
import warnings
from itertools import permutations, product

import numpy as np
import pandas as pd
import pytest
import scipy.stats as ss

import ligfit
from ligfit.cli import main
from ligfit.datasets.synthetic import SyntheticRecord, multi_ramp_record, write_study
from ligfit.stats.repeated import (
    friedman,
    ramp_table,
    rate_levels,
    repeated_statistics,
    study_repeated,
    wilcoxon_signed_rank,
)

RATES = (0.003, 0.03, 0.3)
EXPONENT = 0.05  # the generator's rate exponent: every sub-failure ramp's force × (r/0.03)^b


def power_law_records(n: int = 8, seed: int = 3, resid: float = 0.03, hz: float = 100.0):
    """SYNTHETIC: n specimens, each 3 sub-failure ramps (rates in a random order) + one to
    failure.  The model has no viscosity (eta = 0): the rate effect is only the generator's
    factor (r/0.03)^EXPONENT × exp(N(0, resid)) on each sub-failure ramp's force."""
    rng = np.random.default_rng(seed)
    out = []
    for i in range(n):
        m = ligfit.DeVitaSlaughter(alpha=0.06, beta=2.5,
                                   K_MPa=400.0 * float(np.exp(rng.normal(0, 0.2))),
                                   eta_MPa_s=0.0)
        order = tuple(float(r) for r in rng.permutation(RATES))
        rec = multi_ramp_record(m, rates_per_s=order, length_mm=30.0, area_mm2=50.0,
                                sample_hz=hz, noise_N=0.0, seed=i)
        F = rec.force_N.copy()
        factors = []
        for (s0, _, e), r in zip(rec.ramps[:-1], order, strict=True):
            f = (r / 0.03) ** EXPONENT * float(np.exp(rng.normal(0, resid)))
            F[s0:e] *= f
            factors.append(f)
        F += rng.normal(0, 0.2, F.size)
        out.append((f"P{i}", SyntheticRecord(rec.time_s, rec.elongation_mm, F, rec.length_mm,
                                             rec.area_mm2, rec.ramps, rec.parameters),
                    m, order, factors))
    return out


@pytest.fixture(scope="module")
def ramps_study(tmp_path_factory):
    recs = power_law_records()
    specs = [{"specimen": sid, "record": rec, "strain_rate_per_s": 0.03, "protocol": "ramps"}
             for sid, rec, *_ in recs]
    sheet = write_study(tmp_path_factory.mktemp("rm"), specs, "power-law ramps")
    return sheet, ligfit.load_study(sheet), recs


# --- the tests themselves, against published or hand-enumerated values -------------------

@pytest.mark.parametrize("blocks, chi2, p_table", [
    # Friedman (1937) / Siegel (1956) Table N, k = 3, n = 3: exact P(χ² ≥ value)
    ([(1, 2, 3), (1, 2, 3), (1, 2, 3)], 6.0, 0.028),
    ([(1, 2, 3), (1, 2, 3), (2, 1, 3)], 4.667, 0.194),
    ([(1, 2, 3), (2, 1, 3), (1, 3, 2)], 2.667, 0.361),
    ([(1, 2, 3), (3, 1, 2), (1, 2, 3)], 2.0, 0.528),
    ([(1, 2, 3), (2, 3, 1), (2, 1, 3)], 0.667, 0.944),
])
def test_friedman_exact_p_matches_the_published_table_for_3_specimens_3_rates(blocks, chi2,
                                                                                p_table):
    f = friedman(np.array(blocks, float))
    assert f["chi2"] == pytest.approx(chi2, abs=5e-4)
    assert round(f["p_exact"], 3) == p_table
    assert f["method"] == "exact" and f["p"] == f["p_exact"]
    assert f["kendall_w"] == pytest.approx(f["chi2"] / (3 * 2))


def _brute_friedman_p(values: np.ndarray) -> float:
    """Every within-block permutation of the observed ranks, enumerated one by one."""
    ranks = np.vstack([ss.rankdata(r) for r in values])
    n, k = ranks.shape

    def stat(rk: np.ndarray) -> float:
        R = rk.sum(axis=0)
        return (k - 1) * ((R - n * (k + 1) / 2) ** 2).sum() / ((rk**2).sum()
                                                                - n * k * (k + 1) ** 2 / 4)
    obs = stat(ranks)
    per_block = [sorted(set(permutations(r))) for r in ranks]
    hits = total = 0.0
    for combo in product(*per_block):
        w = 1.0 / math.prod(len(p) for p in per_block)
        total += w
        hits += w * (stat(np.array(combo)) >= obs - 1e-9)
    return hits / total


def test_friedman_exact_p_equals_brute_force_enumeration_with_and_without_ties():
    rng = np.random.default_rng(0)
    untied = rng.normal(size=(5, 3)) + [0.0, 0.4, 0.8]
    tied = np.array([[1, 1, 2], [3, 2, 2], [1, 2, 3], [2, 3, 1], [1, 2, 2.0]])
    for v in (untied, tied):
        assert friedman(v)["p_exact"] == pytest.approx(_brute_friedman_p(v), rel=1e-12)


def test_friedman_statistic_and_asymptotic_p_match_scipy_tie_corrected():
    rng = np.random.default_rng(1)
    for v in (rng.normal(size=(8, 3)) + [0, 0.5, 1.0],
              np.round(rng.normal(size=(10, 4)), 0)):  # many ties
        ref = ss.friedmanchisquare(*v.T)
        f = friedman(v)
        assert f["chi2"] == pytest.approx(ref.statistic, rel=1e-12)
        assert f["p_asymptotic"] == pytest.approx(ref.pvalue, rel=1e-10)
        assert f["df"] == v.shape[1] - 1 and f["n"] == v.shape[0]


def test_identical_rankings_give_kendall_w_1_and_exact_p_of_one_ordering():
    v = np.tile([1.0, 2.0, 3.0], (8, 1)) + np.arange(8)[:, None]
    f = friedman(v)
    assert f["kendall_w"] == pytest.approx(1.0)
    assert f["p_exact"] == pytest.approx(6.0 ** -7, rel=1e-12)  # 6 orderings of 6^8


def test_wilcoxon_reproduces_hollander_wolfe_depression_example():
    """Hollander & Wolfe (1973), p. 29 (the example of R's wilcox.test): Hamilton depression
    scores of 9 patients; x − y has T+ = 40 (V in R), one-sided exact p = 10/512 = 0.01953
    (subsets of 1..9 with sum ≤ 5, counted by hand: 1+1+1+2+2+3), so SPSS's two-sided exact
    Sig. prints .039."""
    x = [1.83, 0.50, 1.62, 2.48, 1.68, 1.88, 1.55, 3.06, 1.30]
    y = [0.878, 0.647, 0.598, 2.05, 1.06, 1.29, 1.06, 3.14, 1.29]
    w = wilcoxon_signed_rank(y, x)  # differences x − y (b − a)
    assert w["W"] == 40.0 and w["n"] == 9 and w["method"] == "exact"
    assert f"{w['p']:.3f}" == "0.039"
    assert w["p"] == pytest.approx(20 / 512, rel=1e-12)


def test_wilcoxon_exact_p_equals_sign_enumeration_and_scipy():
    rng = np.random.default_rng(2)
    a = rng.normal(size=11)
    b = a + rng.normal(0.6, 1.0, size=11)
    d = b - a
    r = ss.rankdata(np.abs(d))
    tplus = r[d > 0].sum()
    sums = np.array([r[list(s)].sum() for s in product([False, True], repeat=11)
                     for s in [np.array(s)]])
    t = min(tplus, r.sum() - tplus)
    brute = min(1.0, 2 * float(np.mean(sums <= t + 1e-9)))
    w = wilcoxon_signed_rank(a, b)
    assert w["W"] == tplus and w["method"] == "exact"
    assert w["p"] == pytest.approx(brute, rel=1e-12)
    assert w["p"] == pytest.approx(ss.wilcoxon(a, b, method="exact").pvalue, rel=1e-12)
    # all six differences of one sign: 2/2^6, SPSS prints .031
    assert wilcoxon_signed_rank(np.zeros(6), np.arange(1, 7.0))["p"] == 2 / 64


def test_wilcoxon_with_ties_or_zeros_is_asymptotic_without_continuity_correction():
    a = np.arange(1, 10.0)
    b = a + np.array([1, 1, 2, 2, -3, 3, 4, 0, 2.0])  # ties, and one zero difference
    w = wilcoxon_signed_rank(a, b)
    # scipy < 1.15 calls the normal approximation "approx" (renamed "asymptotic")
    approx = "asymptotic" if "asymptotic" in ss.wilcoxon.__doc__ else "approx"
    with warnings.catch_warnings():  # scipy < 1.15 warns that n = 8 is small: asked for
        warnings.filterwarnings("ignore", "Sample size too small", UserWarning)
        ref = ss.wilcoxon(a, b, method=approx, correction=False, zero_method="wilcox")
    assert w["method"] == "asymptotic" and w["n"] == 8
    assert w["p"] == pytest.approx(ref.pvalue, rel=1e-10)


def test_holm_correction_adjusts_the_pairwise_p_within_each_property():
    rng = np.random.default_rng(4)
    rows = [{"s": f"S{i}", "g": g, "v": float(rng.normal(j * 0.7))}
            for i in range(7) for j, g in enumerate(["a", "b", "c"])]
    df = pd.DataFrame(rows)
    _, none, _ = repeated_statistics(df, "g", "s", ["v"], rate=None)
    _, holm, _ = repeated_statistics(df, "g", "s", ["v"], rate=None, correction="holm")
    p = np.sort(none["p"].to_numpy())
    expected = np.maximum.accumulate(np.minimum(1, p * np.array([3, 2, 1])))
    np.testing.assert_allclose(np.sort(holm["p"].to_numpy()), expected)
    np.testing.assert_allclose(holm["p_unadjusted"], none["p"])


# --- per-ramp properties and the study -----------------------------------------------------

def test_rate_levels_group_measured_rates_within_a_factor_1_5():
    levels = rate_levels([0.00301, 0.0299, 0.302, 0.00298, 0.0301, 0.298])
    assert list(levels) == ["0.003", "0.03", "0.3", "0.003", "0.03", "0.3"]


def test_ramp_table_gives_each_sub_failure_ramp_its_generated_rate_strain_and_force(
        ramps_study):
    _, st, recs = ramps_study
    r = ramp_table(st, ligfit.properties.analyze_study(st))
    assert len(r) == 8 * 4 and r["final"].sum() == 8
    for sid, rec, m, order, factors in recs:
        mine = r[(r["specimen"] == sid) & ~r["final"]]
        np.testing.assert_allclose(mine["strain_rate_per_s"], order, rtol=1e-6)
        np.testing.assert_allclose(mine["peak_strain"], 0.04, rtol=1e-9)
        # force at 3 % strain: the model (memoryless, eta = 0) × the generator's factor,
        # within the 0.2 N load-cell noise of one sample
        e = np.log1p(0.03)
        truth = np.array(factors) * rec.area_mm2 * float(m.nominal_stress_MPa(e, 0.0))
        np.testing.assert_allclose(mine["force_at_strain_0.03_N"], truth, atol=1.0)
        # energy of the loading part: trapezoid of the same samples, from its start
        s0, p, _ = rec.ramps[0]
        assert mine["energy_Nmm"].iloc[0] == pytest.approx(
            np.trapezoid(rec.force_N[s0:p + 1], rec.elongation_mm[s0:p + 1]), rel=1e-6)


@pytest.mark.slow
def test_ramps_study_analyze_gives_friedman_wilcoxon_mixed_model_and_no_kruskal_on_ramps(
        ramps_study, tmp_path, capsys):
    sheet, _, _ = ramps_study
    out = tmp_path / "out"
    assert main(["analyze", str(sheet), "--out", str(out), "--quiet", "--no-xlsx"]) == 0
    ramps = pd.read_csv(out / "ramps.csv")
    fr = pd.read_csv(out / "friedman.csv")
    wx = pd.read_csv(out / "wilcoxon.csv")
    mm = pd.read_csv(out / "mixed_model.csv")
    kw = pd.read_csv(out / "kruskal_wallis.csv")
    assert not set(kw["property"]) & set(ramps.columns)  # no Kruskal-Wallis on the ramps
    row = fr.set_index("property").loc["peak_force_N"]
    assert (row["n"], row["df"]) == (8, 2)
    # every specimen orders its three ramps the same way (the rate effect beats the noise):
    # Kendall's W = 1, exact p = 6/6^8, each Wilcoxon pair 2/2^8
    assert row["kendall_w"] == pytest.approx(1.0)
    assert row["p"] == pytest.approx(6.0 ** -7, rel=1e-6)
    pf = wx[wx["property"] == "peak_force_N"]
    assert len(pf) == 3 and (pf["W"] == 36).all()
    np.testing.assert_allclose(pf["p"], 2 / 256)
    for prop in ("peak_force_N", "stiffness_N_per_mm", "force_at_strain_0.03_N"):
        m = mm.set_index("property").loc[prop]
        assert m["n_specimens"] == 8
        assert m["ci95_low"] < EXPONENT < m["ci95_high"], prop
        assert m["ci95_high"] - m["ci95_low"] < 0.03  # informative, not a wide interval
    assert (out / "figures" / "repeated_peak_force_N.png").exists()
    assert "Repeated measures" in (out / "report.html").read_text(encoding="utf-8")


def _subject_table() -> pd.DataFrame:
    """SYNTHETIC: one row per ramp file, three rows (rates) per subject."""
    rng = np.random.default_rng(5)
    rows = []
    for i in range(6):
        base = float(np.exp(rng.normal(0, 0.2)))
        for r in RATES:
            rows.append({"specimen": f"S{i}-{r}", "subject": f"S{i}", "strain_rate_per_s": r,
                         "failure_force_N": 1000 * base * (r / 0.03) ** 0.1
                         * float(np.exp(rng.normal(0, 0.02)))})
    return pd.DataFrame(rows)


def test_sheet_rows_of_one_subject_get_friedman_instead_of_kruskal_wallis():
    df = _subject_table()
    fr, wx, mm, repeats, notes = study_repeated(df, None, "strain_rate_per_s")
    assert sorted(repeats) == [f"S{i}" for i in range(6)]
    assert fr["table"].eq("properties.csv").all() and fr["n"].iloc[0] == 6
    m = mm.iloc[0]
    assert m["ci95_low"] < 0.1 < m["ci95_high"]
    assert "not by Kruskal-Wallis" in notes[-1]


def test_stats_refuses_independent_tests_on_repeated_subjects_unless_told(tmp_path, capsys):
    table = tmp_path / "rows.csv"
    _subject_table().to_csv(table, index=False)
    code = main(["stats", str(table), "--group-by", "strain_rate_per_s", "--out",
                 str(tmp_path / "o"), "--no-figures", "--no-xlsx", "--quiet"])
    err = capsys.readouterr().err
    assert code == 2
    assert "S0 (0.003, 0.03, 0.3)" in err and "pseudo-replication" in err
    assert not (tmp_path / "o").exists()
    assert main(["stats", str(table), "--group-by", "strain_rate_per_s", "--out",
                 str(tmp_path / "o"), "--no-figures", "--no-xlsx", "--quiet",
                 "--independent"]) == 0


def test_spaghetti_plot_draws_each_specimen_and_the_median_per_level():
    from ligfit.output.repeated_figures import plot_spaghetti

    df = _subject_table()
    ax = plot_spaghetti(df, "failure_force_N", "strain_rate_per_s", "subject")
    lines = [ln for ln in ax.get_lines() if ln.get_gid() == "specimen_line"]
    med = next(ln for ln in ax.get_lines() if ln.get_gid() == "median")
    assert len(lines) == 6
    expected = df.groupby("strain_rate_per_s")["failure_force_N"].median().to_numpy()
    np.testing.assert_allclose(med.get_ydata(), expected)
    np.testing.assert_allclose(med.get_xdata(), RATES)
    import matplotlib.pyplot as plt

    plt.close(ax.figure)


def test_ramp_stiffness_does_not_depend_on_how_densely_a_fast_ramp_is_sampled():
    """SYNTHETIC: one 0.3 1/s ramp sampled at 100 Hz (4 samples in its top quarter) and at
    5 kHz: the slope over the top quarter agrees within 0.5 % (a fit through the 4 samples
    alone is about 3 % stiffer on this toe curve — a false rate effect)."""
    from ligfit.properties.segments import split_ramps

    m = ligfit.DeVitaSlaughter(alpha=0.06, beta=2.5, K_MPa=400.0, eta_MPa_s=0.0)
    ks = []
    for hz in (100.0, 5000.0):
        rec = multi_ramp_record(m, rates_per_s=(0.3,), sample_hz=hz, noise_N=0.0)
        ramps = split_ramps(rec.time_s, rec.elongation_mm, rec.force_N, length_mm=30.0)
        ks.append(ligfit.stats.repeated.ramp_properties(rec.elongation_mm, rec.force_N, ramps[0],
                                                  30.0, 50.0)["stiffness_N_per_mm"])
    assert ks[0] == pytest.approx(ks[1], rel=5e-3)


def test_analyze_of_a_sheet_with_subjects_runs_friedman_not_kruskal_wallis(tmp_path):
    """SYNTHETIC: 6 subjects, each with one single-ramp file at 0.003 and one at 0.3 1/s (the
    sheet-row workaround); viscosity makes every subject's failure force rise with rate."""
    from ligfit.datasets.synthetic import single_ramp_record
    from ligfit.pipeline import run

    rng = np.random.default_rng(0)
    specs = []
    for i in range(6):
        m = ligfit.DeVitaSlaughter(alpha=0.06, beta=2.5,
                                   K_MPa=400 * float(np.exp(rng.normal(0, 0.2))), eta_MPa_s=30.0)
        for r in (0.003, 0.3):
            rec = single_ramp_record(m, rate_per_s=r, sample_hz=50.0 if r < 0.01 else 4000.0,
                                     noise_N=0.2, seed=i)
            specs.append({"specimen": f"S{i}_{r}", "record": rec, "strain_rate_per_s": r})
    sheet = write_study(tmp_path, specs, "subjects")
    df = pd.read_csv(sheet)
    df["subject"] = df["specimen"].str.split("_").str[0]
    df.to_csv(sheet, index=False)
    o = run(sheet, compare=False)
    assert o.kruskal.empty and o.pairwise.empty
    f = o.friedman.set_index("property").loc["failure_force_N"]
    assert (f["n"], f["k"], f["table"]) == (6, 2, "properties.csv")
    assert f["p"] == pytest.approx(2 / 64)  # k = 2: the sign test, all six of one sign
    w = o.wilcoxon.set_index("property").loc["failure_force_N"]
    assert (w["W"], w["p"]) == (21.0, 2 / 64)
    assert any("pseudo-replication" in n and "S0 (0.003, 0.3)" in n for n in o.repeated_notes)


def test_console_summary_names_each_test_with_its_values():
    from ligfit.stats.repeated import format_repeated

    fr, _, mm, _, _ = study_repeated(_subject_table(), None, "strain_rate_per_s")
    text = format_repeated(fr, mm)
    r, m = fr.iloc[0], mm.iloc[0]
    assert f"chi2 {r['chi2']:.3f} (df 2), p {r['p']:.3g} exact" in text
    assert f"exponent {m['rate_exponent']:.4f} [{m['ci95_low']:.4f}, {m['ci95_high']:.4f}]" \
        in text
