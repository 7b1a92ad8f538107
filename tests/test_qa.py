"""Per-specimen QA figures, exclusion, overrides and group sanity (issue 12).

Expected values come from closed forms of the fixture curve (tests/fixtures/README.md: force
50·x² below 1 mm and 100·x − 50 above, sampled every 0.05 mm, peak at 2.7 mm) and from
Kruskal–Wallis / Mann–Whitney worked by hand on small tables.
"""

from __future__ import annotations

import math
import shutil
import warnings
from dataclasses import replace
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from ligfit.io.curve import Curve
from ligfit.io.specimen import Specimen
from ligfit.io.study import load_study
from ligfit.properties import analyze_curve, analyze_study, properties_table
from ligfit.stats import group_label, group_sanity, group_statistics

from .conftest import FIXTURES, fixture_curve, run_cli

DEMO = Path(__file__).resolve().parent.parent / "src" / "ligfit" / "data" / "demo"
SILICONES = FIXTURES / "qa_silicones_study.csv"


def _png_ok(path: Path) -> None:
    from matplotlib.image import imread

    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    img = imread(path)[..., :3]
    assert img.shape[0] > 300 and img.shape[1] > 400
    assert img.std() > 0.05  # not a blank canvas


# --- QA figures ---------------------------------------------------------------------------

def test_demo_has_a_qa_figure_for_every_specimen(demo_dir):
    props = pd.read_csv(demo_dir / "properties.csv")
    for sid in props["specimen"]:
        _png_ok(demo_dir / "figures" / "specimens" / f"{sid}.png")
    report = (demo_dir / "report.html").read_text()
    assert report.index("<h2>Checks</h2>") < report.index("<h2>The study</h2>")
    assert report.count('alt="QA figure of specimen ') == len(props)


@pytest.mark.slow
def test_vendor_sample_study_has_qa_figures(tmp_path):
    out = tmp_path / "out"
    code, _, err = run_cli("analyze", str(SILICONES), "--out", str(out))
    assert code == 0, err
    for stem in ("Ecoflex_00-30", "Dragon_Skin_10_MEDIUM", "Ecoflex_00-35_FAST"):
        _png_ok(out / "figures" / "specimens" / f"{stem}.png")
    # every specimen's warnings reach the console, one line per kind naming its specimens
    # (issue 42); issue 28: the exports end at their largest force, so they are read as
    # sub-failure tests (no "failure drop" to miss) and the console and report say so
    lines = [ln for ln in err.splitlines() if ln.startswith("check: ")
             and "sub-failure records" in ln]
    assert len(lines) == 1 and "Ecoflex 00-30" in lines[0].split(": sub-failure")[0]
    assert "subfailure record" in (out / "report.html").read_text()


def _fixture_specimen(**kw) -> tuple[Specimen, np.ndarray, np.ndarray]:
    _, x, F = fixture_curve()
    sp = Specimen(id="F1", curve=Curve(elongation_mm=x, force_N=F), length_mm=25.0,
                  area_mm2=40.0, strain_rate_per_s=0.004, crosshead_mm_per_s=0.1, group="0.004",
                  **kw)
    return sp, x, F


def _artist(ax, gid):
    found = [a for a in ax.get_children() if a.get_gid() == gid]
    assert len(found) == 1, gid
    return found[0]


def test_marked_failure_point_equals_failure_force_and_elongation():
    from ligfit.output.figures import plot_specimen, pyplot

    # manual linear region 1.0–2.3 mm from the zero: all on the straight part F = 100·x − 50
    sp, x, F = _fixture_specimen(linear_range_mm=(1.0, 2.3))
    a = analyze_study(load_study_from([sp]))[0]
    assert a.stiffness_N_per_mm == pytest.approx(100.0)
    # closed form: the peak is the last sample before the drop, x = 2.7 mm, F = 100·2.7 − 50
    assert a.failure_force_N == pytest.approx(220.0)
    # zero: 1 % of 220 N = 2.2 N crossed between 0.20 mm (2.0 N) and 0.25 mm (3.125 N)
    x0 = 0.2 + 0.2 / 1.125 * 0.05
    assert a.zero_offset_mm == pytest.approx(x0)
    assert a.failure_elongation_mm == pytest.approx(2.7 - x0)
    ax = plot_specimen(sp, a)
    fx, fy = _artist(ax, "failure").get_data()
    props = properties_table(load_study_from([sp]), analyses=[a]).iloc[0]
    assert fy[0] == props["failure_force_N"] == pytest.approx(220.0)
    assert fx[0] - a.zero_offset_mm == pytest.approx(props["failure_elongation_mm"], abs=1e-12)
    assert fx[0] == pytest.approx(2.7)
    zx, _ = _artist(ax, "zero").get_data()
    assert zx[0] == pytest.approx(x0)
    lx, ly = _artist(ax, "linear_fit").get_data()
    # the linear region lies on F = 100·x − 50 (recorded axis): the drawn line is that line
    assert np.allclose(ly, 100 * np.asarray(lx) - 50, atol=1e-6)
    pyplot().close(ax.figure)


def load_study_from(specimens):
    from ligfit.io.study import Study

    return Study(specimens=tuple(specimens), source="fixture")


def test_excluded_specimen_is_grey_with_reason_and_warnings_under_it():
    from ligfit.output.figures import plot_specimen, pyplot

    sp, _, _ = _fixture_specimen(exclude_reason="slipped in grip")
    a = analyze_study(load_study_from([sp]))[0]
    ax = plot_specimen(sp, a)
    assert "EXCLUDED: slipped in grip" in ax.get_title(loc="left")
    assert _artist(ax, "curve").get_color() == "0.55"
    assert "no warnings" in _artist(ax, "warnings").get_text()
    pyplot().close(ax.figure)


def test_qa_figure_draws_dollar_signs_in_user_text_as_text():
    from ligfit.output.figures import specimen_figures

    sp, _, _ = _fixture_specimen(exclude_reason=r"$\unknowncommand$ 5")
    st = load_study_from([sp])
    figs = specimen_figures(st, analyze_study(st))  # mathtext would raise here
    assert list(figs) == ["specimens/F1.png"]


# --- exclusion ----------------------------------------------------------------------------

def test_stats_leave_out_excluded_rows_hand_checked(tmp_path):
    # A = 1, 2, 3 (+ 100 excluded), B = 4, 5, 6.  Without the excluded row the ranks are
    # A 1..3, B 4..6: H = 12/(6·7)·(6²/3 + 15²/3) − 3·7 = 27/7 = 3.857, df 1,
    # p = P(χ²₁ > 27/7) = erfc(√(27/14)) = 0.0495; U = 0, exact p = 2/C(6,3) = 0.1;
    # mean A = 2, SEM A = 1/√3.  With it, H would be 1.125 (ranks 1, 2, 3, 7 vs 4, 5, 6).
    table = pd.DataFrame({"specimen": list("abcdefg"), "group": list("AAAABBB"),
                          "value": [1, 2, 3, 100, 4, 5, 6],
                          "excluded": [False, False, False, True, False, False, False]})
    path = tmp_path / "t.csv"
    table.to_csv(path, index=False)
    code, stdout, err = run_cli("stats", str(path), "--group-by", "group", "--out",
                                str(tmp_path / "s"), "--no-figures")
    assert code == 0, err
    assert "left out 1 excluded specimen(s): d" in err
    s = pd.read_csv(tmp_path / "s" / "group_summary.csv").set_index("group")
    assert s.loc["A", "n"] == 3 and s.loc["B", "n"] == 3
    assert s.loc["A", "mean"] == pytest.approx(2.0)
    assert s.loc["A", "sem"] == pytest.approx(1 / math.sqrt(3))
    kw = pd.read_csv(tmp_path / "s" / "kruskal_wallis.csv").iloc[0]
    assert kw["H"] == pytest.approx(27 / 7)
    assert kw["p"] == pytest.approx(math.erfc(math.sqrt(27 / 14)))
    pw = pd.read_csv(tmp_path / "s" / "pairwise.csv").iloc[0]
    assert pw["U"] == 0 and pw["p"] == pytest.approx(0.1)
    # the same table without the flag: the excluded value counts, H = 1.125 (by hand)
    table.drop(columns="excluded").to_csv(path, index=False)
    code, _, err = run_cli("stats", str(path), "--group-by", "group", "--out",
                           str(tmp_path / "s2"), "--no-figures")
    assert code == 0, err
    assert pd.read_csv(tmp_path / "s2" / "kruskal_wallis.csv")["H"].iloc[0] == \
        pytest.approx(1.125)


@pytest.fixture(scope="module")
def demo_copy(tmp_path_factory):
    d = tmp_path_factory.mktemp("democopy")
    shutil.copytree(DEMO, d / "demo")
    return d / "demo"


@pytest.mark.slow
def test_sheet_exclusion_gives_exactly_the_statistics_without_the_specimen(demo_copy):
    from ligfit.pipeline import run

    sheet = pd.read_csv(demo_copy / "specimens.csv", dtype=str, keep_default_na=False)
    sheet["exclude"] = ["slipped in grip" if s == "S3" else "no" for s in sheet["specimen"]]
    sheet.to_csv(demo_copy / "specimens.csv", index=False)
    st = load_study(demo_copy / "study.toml")
    assert [s.id for s in st.excluded_specimens] == ["S3"]
    out = run(st, compare=False)
    # S3 is analysed and listed, flagged
    row = out.properties.set_index("specimen").loc["S3"]
    assert bool(row["excluded"]) and row["exclude_reason"] == "slipped in grip"
    # statistics equal those of the table without S3
    cols = ["failure_force_N", "stiffness_N_per_mm"]
    without = out.properties[out.properties["specimen"] != "S3"]
    s, kw, pw = group_statistics(without, "strain_rate_per_s", cols, order=st.groups)
    got = out.summary[out.summary["property"].isin(cols)].reset_index(drop=True)
    pd.testing.assert_frame_equal(got, s)
    assert got.set_index(["property", "group"]).loc[("failure_force_N", "0.003"), "n"] == 5
    pd.testing.assert_frame_equal(
        out.kruskal[out.kruskal["property"].isin(cols)].reset_index(drop=True), kw)
    # and by hand: the mean failure force of 0.003 s⁻¹ is the mean of the five others
    five = without[without["strain_rate_per_s"] == 0.003]["failure_force_N"]
    assert len(five) == 5
    assert got.set_index(["property", "group"]).loc[("failure_force_N", "0.003"), "mean"] == \
        pytest.approx(sum(five) / 5)
    # fits and average curves leave S3 out
    assert "S3" not in [c["specimen"] for c in out.fit.curves]
    assert out.average[out.average["group"] == "0.003"]["n_specimens"].max() == 5
    assert any("S3" in c and "slipped in grip" in c for c in out.checks)


def test_cli_exclude_unknown_id_is_one_clear_error():
    code, _, err = run_cli("properties", str(DEMO / "study.toml"), "--exclude", "S99", "--quiet")
    assert code == 2
    assert "S99" in err and "Traceback" not in err


# --- overrides ----------------------------------------------------------------------------

def test_zero_override_measures_elongation_from_it():
    _, x, F = fixture_curve()
    a = analyze_curve(x, F, 25.0, 40.0, zero_mm=0.5)
    assert a.zero_offset_mm == 0.5
    assert a.failure_elongation_mm == pytest.approx(2.7 - 0.5)
    # ∫ from 0.5 of 50x² to 1 plus ∫ 100x − 50 to 2.7 = 14.583 + 229.5 (trapezoid error 0.01)
    assert a.energy_to_failure_Nmm == pytest.approx(50 / 3 * (1 - 0.125) + 229.5, rel=1e-3)
    assert any("set by hand" in w for w in a.warnings)


def test_failure_override_takes_the_nearest_sample():
    _, x, F = fixture_curve()
    a = analyze_curve(x, F, 25.0, 40.0, failure_mm=2.01)
    assert a.failure_force_N == pytest.approx(100 * 2.0 - 50)
    # zero threshold is 1 % of the new failure force: 1.5 N between 0.15 (1.125) and 0.2 (2.0)
    x0 = 0.15 + (1.5 - 1.125) / 0.875 * 0.05
    assert a.failure_elongation_mm == pytest.approx(2.0 - x0)


def test_overrides_file_applies_and_is_reported(demo_copy, tmp_path):
    ov = tmp_path / "overrides.csv"
    ov.write_text("specimen,linear_start_mm,linear_end_mm,zero_mm,failure_mm,exclude\n"
                  "S1,4.0,9.0,,,\nS2,,,,,bone fractured\n")
    out = tmp_path / "p.csv"
    code, _, err = run_cli("properties", str(demo_copy / "study.toml"), "--overrides", str(ov),
                           "--out", str(out), "--quiet")
    assert code == 0, err
    p = pd.read_csv(out, keep_default_na=False).set_index("specimen")
    assert p.loc["S1", "linear_method"] == "manual"
    assert 4.0 <= p.loc["S1", "linear_start_mm"] < 4.02
    assert 8.98 < p.loc["S1", "linear_end_mm"] <= 9.0
    assert p.loc["S1", "overridden"] == "linear_start_mm linear_end_mm"
    assert str(p.loc["S2", "excluded"]) == "True"
    assert p.loc["S2", "exclude_reason"] == "bone fractured"
    assert p.loc["S4", "overridden"] == ""


@pytest.mark.parametrize("body, words", [
    ("S1,4.0,,,,\n", "both linear_start_mm and linear_end_mm"),
    ("S77,,,,,x\n", "S77"),
    ("S1,5,4,,,\n", "must exceed"),
    ("S1,abc,5,,,\n", "not a number"),
])
def test_bad_overrides_file_is_one_clear_error(tmp_path, body, words):
    ov = tmp_path / "o.csv"
    ov.write_text("specimen,linear_start_mm,linear_end_mm,zero_mm,failure_mm,exclude\n" + body)
    code, _, err = run_cli("properties", str(DEMO / "study.toml"), "--overrides", str(ov),
                           "--quiet")
    assert code == 2, err
    assert words in err and str(ov) in err and "Traceback" not in err


# --- group sanity -------------------------------------------------------------------------

def test_groups_of_one_say_no_test(tmp_path):
    table = pd.DataFrame({"specimen": list("abcde"), "group": ["g1", "g2", "g3", "g4", "g5"],
                          "value": [1.0, 2.0, 3.0, 4.0, 5.0]})
    s, kw, pw = group_statistics(table, "group")
    assert math.isnan(kw["H"].iloc[0]) and kw["note"].iloc[0] == "n = 1: no test"
    assert pw["p"].isna().all() and (pw["note"] == "n = 1: no test").all()
    assert "one specimen" in group_sanity(table["group"], "group")[0]
    path = tmp_path / "t.csv"
    table.to_csv(path, index=False)
    code, stdout, err = run_cli("stats", str(path), "--group-by", "group", "--out",
                                str(tmp_path / "s"), "--no-figures")
    assert code == 0, err
    assert "n = 1: no test" in stdout and "4.000" not in stdout


def test_close_numeric_groups_warn():
    w = group_sanity([0.03, 0.03, 0.033, 0.033, 0.3, 0.3], "strain_rate_per_s")
    assert len(w) == 1 and "did you mean one group?" in w[0] and "0.033 s⁻¹" in w[0]
    assert group_sanity([0.003, 0.003, 0.03, 0.03, 0.3, 0.3], "strain_rate_per_s") == []


def test_rates_from_lengths_group_by_crosshead_speed(tmp_path):
    rows = ["specimen,file,crosshead_mm_per_s,length_mm,area_mm2"]
    for k in range(1, 7):
        shutil.copy(DEMO / "curves" / f"S{k}.csv", tmp_path / f"S{k}.csv")
        rows.append(f"S{k},S{k}.csv,{0.083 if k <= 3 else 0.83},{28 + k},60")
    (tmp_path / "s.csv").write_text("\n".join(rows) + "\n")
    st = load_study(tmp_path / "s.csv")
    assert len({s.strain_rate_per_s for s in st}) == 6
    assert st.group_column == "crosshead_mm_per_s" and st.groups == ["0.083", "0.83"]
    assert "grouped by crosshead_mm_per_s" in st.notes[0]
    p = properties_table(st)
    assert group_statistics(p, "crosshead_mm_per_s")[0]["n"].tolist()[:2] == [3, 3]


def test_text_grouping_column_works_in_stats(tmp_path):
    table = pd.DataFrame({"specimen": list("abcdef"), "rupture_site": list("FFFMMM"),
                          "treatment": ["incubated"] * 3 + ["fresh"] * 3,
                          "failure_force_N": [1.0, 2, 3, 4, 5, 6]})
    path = tmp_path / "t.csv"
    table.to_csv(path, index=False)
    for col in ("rupture_site", "treatment"):
        code, stdout, err = run_cli("stats", str(path), "--group-by", col, "--out",
                                    str(tmp_path / col))
        assert code == 0, err
        assert "s⁻¹" not in stdout and "1/s" not in stdout
    assert (tmp_path / "treatment" / "figures" / "failure_force_N.png").exists()


def test_group_labels_use_the_column_unit():
    assert group_label("0.003", "strain_rate_per_s") == "0.003 s⁻¹"
    assert group_label("0.083", "crosshead_mm_per_s") == "0.083 mm/s"
    assert group_label("incubated", "treatment") == "incubated"
    assert group_label("20", "temperature_C") == "20 °C"


# --- review page (no browser) -------------------------------------------------------------

def test_review_page_escapes_user_text(tmp_path):
    shutil.copy(DEMO / "curves" / "S1.csv", tmp_path / "a.csv")
    shutil.copy(DEMO / "curves" / "S7.csv", tmp_path / "b.csv")
    (tmp_path / "s.csv").write_text(
        "specimen,file,strain_rate_per_s,length_mm,area_mm2,exclude\n"
        '"<script>alert(1)</script>",a.csv,0.003,30,50,"<img src=x onerror=alert(2)>"\n'
        "B&1,b.csv,0.03,30,50,\n")
    code, _, err = run_cli("review", str(tmp_path / "s.csv"), "--out", str(tmp_path / "r"),
                           "--quiet")
    assert code == 0, err
    page = (tmp_path / "r" / "review.html").read_text()
    assert "<script>alert(1)" not in page and "<img src=x" not in page
    assert "&lt;script&gt;alert(1)&lt;/script&gt;" in page
    assert "\\u003cscript\\u003ealert(1)" in page  # in the JSON the script reads
    assert "B&amp;1" in page


def test_manifest_overrides_and_cli_exclude(tmp_path):
    demo_copy = tmp_path / "demo"
    shutil.copytree(DEMO, demo_copy)
    (demo_copy / "ov.csv").write_text("specimen,zero_mm\nS4,2.0\n")
    text = (demo_copy / "study.toml").read_text()
    (demo_copy / "with_ov.toml").write_text(text + '\n[analysis]\noverrides = "ov.csv"\n')
    out = tmp_path / "p.csv"
    code, _, err = run_cli("properties", str(demo_copy / "with_ov.toml"), "--exclude", "S5,S6",
                           "--out", str(out), "--quiet")
    assert code == 0, err
    p = pd.read_csv(out, keep_default_na=False).set_index("specimen")
    assert p.loc["S4", "overridden"] == "zero_mm"
    # the failure point is a recorded sample; elongation is measured from the manual zero
    st = load_study(demo_copy / "study.toml")
    x = np.asarray(st.specimens[3].curve.elongation_mm)
    a = analyze_study(st)[3]
    assert p.loc["S4", "failure_elongation_mm"] == pytest.approx(x[a.failure_index] - 2.0)
    assert [s for s in p.index if str(p.loc[s, "excluded"]) == "True"] == ["S5", "S6"]
    assert set(p.loc[["S5", "S6"], "exclude_reason"]) == {"excluded on the command line "
                                                          "(--exclude)"}


@pytest.mark.slow
def test_qa_figures_drawn_into_one_reused_figure_are_those_of_new_figures(tmp_path):
    """specimen_figures draws each specimen after the first into the cleared figure of the
    one before (a quarter less time): every PNG must be byte-identical to that of a new
    figure per specimen, on the SYNTHETIC demo (three rates, notes of different lengths,
    hence figures of different heights) and on a study with an excluded specimen drawn
    grey."""
    import ligfit
    from ligfit.datasets.demo import demo_study_path
    from ligfit.output.figures import specimen_figures
    from ligfit.properties import analyze_study, study_settings

    study = ligfit.load_study(demo_study_path())
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        analyses = analyze_study(study, study_settings(study))
        result = ligfit.fit(study.included(), analyses=[
            a for s, a in zip(study.specimens, analyses, strict=True) if not s.excluded])
    excluded = replace(study, specimens=[replace(study.specimens[1],
                                                 exclude_reason="grip slipped"),
                                         *study.specimens[2:5]])
    for st, an in ((study, analyses), (excluded, [analyses[1], *analyses[2:5]])):
        new = specimen_figures(st, an, result, reuse=False)
        reused = specimen_figures(st, an, result)
        assert list(reused) == list(new)
        for name in new:
            assert reused[name] == new[name], name


def test_qa_figure_of_a_curve_the_fit_fits_worse_than_its_mean_lists_that(demo_analysis):
    # the demo's fit notes R² < 0 on some curves (fit_report.txt); their QA figures must
    # say so, not "no warnings".  R² recomputed here from the model's forces along each curve
    from ligfit.output.figures import plot_specimen, pyplot

    o = demo_analysis
    res = o.fit
    hand = {}
    for c in res.data:
        force = c.area_mm2 * res.model.stress_along_MPa(c.time_s, c.log_strain,
                                                        c.log_strain_rate_per_s)
        f = np.asarray(c.force_N)
        hand[c.specimen] = 1 - np.sum((f - force) ** 2) / np.sum((f - f.mean()) ** 2)
    negative = sorted(s for s, r2 in hand.items() if r2 < 0)
    assert negative, "the demo fit no longer has a curve with R² < 0: pick another case"
    positive = sorted(s for s, r2 in hand.items() if r2 >= 0)
    by_id = {sp.id: (sp, a) for sp, a in zip(o.study.specimens, o.analyses, strict=True)}
    for sid in (*negative, positive[0]):
        sp, a = by_id[sid]
        ax = plot_specimen(sp, a, res, o.study.group_column)
        text = " ".join(_artist(ax, "warnings").get_text().split())  # wrapped to 95 columns
        if hand[sid] < 0:
            assert f"fit: R² {hand[sid]:.3f} < 0 on this curve" in text, text
            assert "worse than its mean force" in text
        else:
            assert "fit: R²" not in text
        pyplot().close(ax.figure)


def test_a_model_far_above_a_weak_specimen_does_not_squash_its_qa_figure():
    """A global fit a specimen does not follow (a specimen 20x weaker than the others, as a
    thinned-down curve from another lab) ran the model far above the recorded curve and the
    axis with it, flattening the curve the figure is for: the axis now stays on the data
    (1.15 x its peak), the legend says the model leaves it, and the next figure drawn into
    the reused one is still that of a new figure."""
    import ligfit
    from ligfit.datasets.demo import demo_study_path
    from ligfit.output.figures import plot_specimen, pyplot, specimen_figures
    from ligfit.properties import analyze_study

    study = ligfit.load_study(demo_study_path())
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        result = ligfit.fit(study.included())
    weak_sp = replace(study.specimens[0], curve=replace(
        study.specimens[0].curve, force_N=np.asarray(study.specimens[0].curve.force_N) * 0.05))
    st = replace(study, specimens=[weak_sp, *study.specimens[1:3]])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        an = analyze_study(st)
    ax = plot_specimen(st.specimens[0], an[0], result, st.group_column)
    top = float(np.max(weak_sp.curve.force_N))
    assert ax.get_ylim()[1] == pytest.approx(1.15 * top)
    model = _artist(ax, "model")
    assert model.get_ydata().max() > 1.25 * top and "(above the axis)" in model.get_label()
    pyplot().close(ax.figure)
    ax = plot_specimen(study.specimens[1], an[1], result, st.group_column)  # follows the fit
    assert "(above the axis)" not in _artist(ax, "model").get_label()
    pyplot().close(ax.figure)
    new = specimen_figures(st, an, result, reuse=False)
    assert specimen_figures(st, an, result) == new


def test_a_curve_fitted_worse_than_its_mean_gets_its_likely_causes_in_the_fit_notes(
        demo_analysis):
    res = demo_analysis.fit
    bad = [c["specimen"] for c in res.curves if c["r2"] < 0]
    assert bad, "the demo fit no longer has a curve with R² < 0: pick another case"
    for sid in bad:
        (w,) = [w for w in res.warnings if w.startswith(f"curve {sid} ")]
        assert "worse than its mean force" in w and "--origin fit" in w and "QA figure" in w


def test_figures_name_the_fit_they_show_and_a_missing_yield(demo_analysis):
    from ligfit.output.figures import plot_fit, plot_predictions, plot_specimen, pyplot

    o = demo_analysis
    ax = plot_fit(o.average, o.fit_paper, o.study)
    assert ax.get_title(loc="left").startswith("paper-mode fit (rate averages): ")
    pyplot().close(ax.figure)
    ax = plot_predictions(o.fit, o.prediction_rates, o.fit.settings.max_strain)
    assert ax.get_title(loc="left").startswith("specimen fit: ")
    pyplot().close(ax.figure)
    for sp, a in zip(o.study.specimens, o.analyses, strict=True):
        ax = plot_specimen(sp, a, o.fit, o.study.group_column)
        label = _artist(ax, "yield").get_label()
        # the analysis's own values decide: yield before failure, or none
        if a.yield_elongation_mm < a.failure_elongation_mm:
            # a value from the load-bearing zero says so (the axis is as recorded)
            assert label == (f"yield {a.yield_force_N:.4g} N, {a.yield_elongation_mm:.3g} mm "
                             "from zero")
        else:
            assert a.yield_force_N == a.failure_force_N and "no yield before failure" in label
        pyplot().close(ax.figure)
