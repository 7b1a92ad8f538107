"""Group statistics reproduce Marieswaran 2021 Tables 2 and 3; both Mann-Whitney conventions
against independent computations."""

from __future__ import annotations

import math
from itertools import combinations

import numpy as np
import pandas as pd
import pytest
from scipy import stats as sps

from ligfit.stats import adjust, group_statistics, mann_whitney, mwu_exact_p, rupture_sites

from .conftest import PUBLISHED, run_cli

RATE_OF = {"A": "0.003", "B": "0.03", "C": "0.3"}


@pytest.fixture(scope="module")
def cli_stats(tmp_path_factory):
    out = tmp_path_factory.mktemp("stats")
    code, stdout, err = run_cli("stats", str(PUBLISHED / "marieswaran2021_specimens.csv"),
                                "--group-by", "strain_rate_per_s", "--out", str(out))
    assert code == 0, err
    return out, stdout


def test_cli_descriptives_match_table2_within_truncation(cli_stats):
    out, stdout = cli_stats
    s = pd.read_csv(out / "group_summary.csv", dtype={"group": str})
    t2 = pd.read_csv(PUBLISHED / "marieswaran2021_table2.csv")
    checked = 0
    for r in t2.itertuples():
        row = s[(s["property"] == r.column) & (s["group"] == RATE_OF[r.group])].iloc[0]
        for stat in ("mean", "sem", "median", "min", "max"):
            pub = getattr(r, stat)
            if r.column == "stiffness_N_per_mm" and r.group == "A" and stat == "max":
                assert pub == 69.16 and row[stat] == pytest.approx(69.19)  # the README's typo
                continue
            assert abs(row[stat] - pub) < 0.01, (r.column, r.group, stat, row[stat], pub)
            checked += 1
        assert row["n"] == 6
    assert checked == 24 * 5 - 1
    assert "Failure force (N)" in stdout and "5.836" in stdout


def test_cli_kruskal_wallis_h_and_p_match_table2_to_3_decimals(cli_stats):
    out, _ = cli_stats
    kw = pd.read_csv(out / "kruskal_wallis.csv").set_index("property")
    t2 = pd.read_csv(PUBLISHED / "marieswaran2021_table2.csv").drop_duplicates("column")
    assert len(t2) == 8
    for r in t2.itertuples():
        assert round(kw.loc[r.column, "H"], 3) == r.H
        assert round(kw.loc[r.column, "p"], 3) == r.P
        assert kw.loc[r.column, "df"] == 2


def test_cli_pairwise_exact_p_match_table3_including_tied_pair(cli_stats):
    out, _ = cli_stats
    pw = pd.read_csv(out / "pairwise.csv", dtype={"group_a": str, "group_b": str})
    t3 = pd.read_csv(PUBLISHED / "marieswaran2021_table3.csv")
    n = 0
    for r in t3.itertuples():
        for pair, pub in (("AB", r.p_AB), ("AC", r.p_AC), ("BC", r.p_BC)):
            m = pw[(pw["property"] == r.column) & (pw["group_a"] == RATE_OF[pair[0]])
                   & (pw["group_b"] == RATE_OF[pair[1]])].iloc[0]
            assert round(m["p"], 3) == pub, (r.column, pair, m["p"], pub)
            assert m["method"].startswith("exact")
            n += 1
    assert n == 12
    sed = pw[(pw["property"] == "strain_energy_density_mJ_per_mm3") & (pw["group_a"] == "0.003")
             & (pw["group_b"] == "0.03")].iloc[0]
    assert sed["U"] == 0.5  # the tie across groups named in the data README


def test_kruskal_wallis_matches_the_tie_corrected_formula_by_hand():
    groups = [[1, 2, 2, 5], [2, 6, 7], [8, 8, 9, 10]]
    x = np.concatenate(groups)
    N = len(x)
    r = sps.rankdata(x)
    idx = np.cumsum([0] + [len(g) for g in groups])
    bounds = zip(idx[:-1], idx[1:], strict=True)
    H = 12 / (N * (N + 1)) * sum(r[a:b].sum() ** 2 / (b - a) for a, b in bounds) - 3 * (N + 1)
    _, t = np.unique(x, return_counts=True)
    H /= 1 - (t**3 - t).sum() / (N**3 - N)
    df = pd.DataFrame({"g": np.repeat(["a", "b", "c"], [4, 3, 4]), "v": x})
    _, kw, _ = group_statistics(df, "g", ["v"])
    assert kw["H"].iloc[0] == pytest.approx(H, rel=1e-12)
    assert kw["p"].iloc[0] == pytest.approx(math.exp(-H / 2), rel=1e-12)  # chi2(2) survival


def enumerate_u(n1: int, n2: int) -> np.ndarray:
    """U of every assignment of ranks 1..n1+n2 to the first group (untied null)."""
    out = []
    for c in combinations(range(1, n1 + n2 + 1), n1):
        out.append(sum(c) - n1 * (n1 + 1) / 2)
    return np.array(out)


@pytest.mark.parametrize("n1, n2", [(2, 3), (3, 3), (4, 5), (6, 6), (3, 7)])
def test_exact_p_equals_enumeration_of_all_rank_assignments(n1, n2):
    us = enumerate_u(n1, n2)
    for u in range(0, n1 * n2 // 2 + 1):
        assert mwu_exact_p(u, n1, n2) == pytest.approx(min(1, 2 * np.mean(us <= u)), abs=1e-15)


def test_exact_p_agrees_with_scipy_for_untied_samples():
    rng = np.random.default_rng(3)
    for _ in range(20):
        a, b = rng.normal(size=6), rng.normal(0.8, size=7)
        ref = sps.mannwhitneyu(a, b, method="exact").pvalue
        assert mann_whitney(a, b, "exact")["p"] == pytest.approx(ref, rel=1e-12)


def test_tied_samples_exact_uses_floor_u_untied_and_asymptotic_is_tie_corrected():
    a = [1.0, 2.0, 3.0, 4.0, 5.0, 6.0]
    b = [6.0, 7.0, 8.0, 9.0, 10.0, 11.0]  # one tie across groups: U = 0.5
    r = mann_whitney(a, b, "exact")
    assert r["U"] == 0.5
    assert r["p"] == pytest.approx(2 / 924)  # 2 P(U <= 0) = 2 / C(12, 6)
    ra = mann_whitney(a, b, "asymptotic")
    ref = sps.mannwhitneyu(a, b, method="asymptotic", use_continuity=False).pvalue
    assert ra["p"] == pytest.approx(ref, rel=1e-12)
    # hand: var = n1 n2/12 [(N+1) - sum(t^3-t)/(N(N-1))], t = 2 once
    var = 36 / 12 * (13 - 6 / (12 * 11))
    assert ra["z"] == pytest.approx((0.5 - 18) / math.sqrt(var))


def test_bonferroni_and_holm():
    p = [0.01, 0.04, 0.03]
    np.testing.assert_allclose(adjust(p, "bonferroni"), [0.03, 0.12, 0.09])
    np.testing.assert_allclose(adjust(p, "holm"), [0.03, 0.06, 0.06])


def test_rupture_site_exact_test_matches_fisher_for_2x2_and_counts_the_study():
    df = pd.DataFrame({"g": ["a"] * 5 + ["b"] * 5,
                       "rupture_site": ["FI"] * 4 + ["TI"] + ["FI"] + ["TI"] * 4})
    _, tests = rupture_sites(df, "g")
    assert tests["fisher_freeman_halton_p"] == pytest.approx(
        sps.fisher_exact([[4, 1], [1, 4]]).pvalue, rel=1e-9)
    d = pd.read_csv(PUBLISHED / "marieswaran2021_specimens.csv")
    tab, _ = rupture_sites(d, "strain_rate_per_s")
    assert tab.loc["0.003"].to_dict() == {"FI": 3, "MS": 0, "TI": 3}
    assert tab.loc["0.3"].to_dict() == {"FI": 2, "MS": 0, "TI": 4}


def test_dunn_p_equals_a_hand_computation_with_tie_correction():
    """Dunn (1964): z = (R̄i − R̄j) / sqrt((N(N+1)/12 − Σ(t³−t)/(12(N−1))) (1/ni + 1/nj)),
    p = 2(1 − Φ(|z|)); ranks averaged over ties. Computed here from scratch, not with
    scikit-posthocs."""
    import math

    from ligfit.stats import dunn

    d = pd.read_csv(PUBLISHED / "marieswaran2021_specimens.csv")
    m = dunn(d, "strain_rate_per_s", "failure_stress_MPa")
    assert list(m.index) == ["0.003", "0.03", "0.3"]
    v = d["failure_stress_MPa"].to_numpy(float)
    g = d["strain_rate_per_s"].map(lambda x: f"{x:g}").to_numpy()
    order = np.argsort(v, kind="mergesort")
    ranks = np.empty(len(v))
    i = 0
    while i < len(v):  # average ranks of tied runs
        j = i
        while j + 1 < len(v) and v[order[j + 1]] == v[order[i]]:
            j += 1
        ranks[order[i:j + 1]] = (i + j) / 2 + 1
        i = j + 1
    n = len(v)
    _, t = np.unique(v, return_counts=True)
    var = n * (n + 1) / 12 - float(np.sum(t**3 - t)) / (12 * (n - 1))
    for a, b in [("0.003", "0.03"), ("0.003", "0.3"), ("0.03", "0.3")]:
        ra, rb = ranks[g == a], ranks[g == b]
        z = (ra.mean() - rb.mean()) / math.sqrt(var * (1 / len(ra) + 1 / len(rb)))
        p = math.erfc(abs(z) / math.sqrt(2))
        assert m.loc[a, b] == pytest.approx(p, rel=1e-12), (a, b)
    bonf = dunn(d, "strain_rate_per_s", "failure_stress_MPa", "bonferroni")
    assert bonf.loc["0.003", "0.03"] == pytest.approx(min(1.0, 3 * m.loc["0.003", "0.03"]))


def test_rank_biserial_is_positive_when_group_b_is_larger():
    df = pd.DataFrame({"g": ["a"] * 4 + ["b"] * 4, "v": [1, 2, 3, 4, 5, 6, 7, 8]})
    _, _, pw = group_statistics(df, "g", ["v"])
    assert pw["r_rank_biserial"].iloc[0] == 1.0 and pw["U"].iloc[0] == 0


@pytest.mark.slow
def test_cli_labels_groups_and_writes_dunn_and_figures(tmp_path):
    code, stdout, err = run_cli("stats", str(PUBLISHED / "marieswaran2021_specimens.csv"),
                                "--group-by", "strain_rate_per_s", "--label", "0.003=A",
                                "--label", "0.03=B", "--label", "0.3=C", "--mwu", "asymptotic",
                                "--out", str(tmp_path))
    assert code == 0, err
    s = pd.read_csv(tmp_path / "group_summary.csv")
    assert list(dict.fromkeys(s["group"])) == ["A", "B", "C"]
    pw = pd.read_csv(tmp_path / "pairwise.csv")
    assert pw["method"].str.startswith("asymptotic").all()
    d = pd.read_csv(tmp_path / "dunn.csv")
    assert set(zip(d["group_a"], d["group_b"], strict=True)) == {("A", "B"), ("A", "C"),
                                                                 ("B", "C")}
    assert (tmp_path / "figures" / "failure_stress_MPa.png").exists()
    assert (tmp_path / "figures" / "rupture_sites.png").exists()
    assert not list((tmp_path / "figures").glob("*.svg"))  # PNG only unless asked


def test_cli_stats_refuses_a_blank_group_cell_naming_file_and_row(tmp_path):
    # rows 2-5: groups a and b; row 6: X with no group (a nameless group of its own before)
    table = tmp_path / "props.csv"
    rows = "A1,a,1,False\nA2,a,2,False\nB1,b,3,False\nB2,b,4,False\n"
    table.write_text("specimen,group,failure_force_N,excluded\n" + rows + "X,,5,False\n")
    code, _, err = run_cli("stats", str(table), "--group-by", "group", "--out",
                           str(tmp_path / "out"))
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert code == 2 and len(lines) == 1 and "Traceback" not in err
    assert f"{table}, row 6, column group: specimen 'X' has an empty group cell" in lines[0]
    assert not (tmp_path / "out").exists()
    # the same row excluded is left out, as analyze leaves it out: groups a and b only
    table.write_text("specimen,group,failure_force_N,excluded\n" + rows + "X,,5,True\n")
    code, _, err = run_cli("stats", str(table), "--group-by", "group", "--out",
                           str(tmp_path / "out"))
    assert code == 0, err
    s = pd.read_csv(tmp_path / "out" / "group_summary.csv")
    assert list(zip(s["group"], s["n"], s["mean"], strict=True)) == [("a", 2, 1.5),
                                                                     ("b", 2, 3.5)]
