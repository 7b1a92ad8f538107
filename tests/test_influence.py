"""Influence of each specimen on the global fit, and the specimen-level robust refit
(issue 41: one bad specimen must not sink the fit).

The study is SYNTHETIC: ten toe–linear–failure curves (quadratic toe to 2 mm, then linear,
failure at 10.5 mm; 0.5 N Gaussian noise; three rates), one of them (S7) with its
cross-section typed 10x too large in the sheet (500 mm² for 50).  NOT measured data.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from ligfit.core.errors import InputFileError
from ligfit.fitting import FitResult, fit
from ligfit.fitting.influence import HAMPEL, R2_LIFT, hampel_weight
from ligfit.io import load_study
from ligfit.io.fitfile import check_fit

from .conftest import run_cli

BAD = "S7"


def toe_linear_curve(k_N_per_mm: float, rate_per_s: float, seed: int, L_mm: float = 30.0,
                     toe_mm: float = 2.0, fail_mm: float = 10.5, hz: float = 100.0,
                     noise_N: float = 0.5) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """SYNTHETIC toe–linear–failure record at constant crosshead speed rate × L."""
    rng = np.random.default_rng(seed)
    v = rate_per_s * L_mm
    t = np.arange(0.0, (fail_mm + 1.0) / v, 1.0 / hz)
    x = v * t
    F = np.where(x < toe_mm, k_N_per_mm * x**2 / (2 * toe_mm), k_N_per_mm * (x - toe_mm / 2))
    post = x > fail_mm
    F[post] = k_N_per_mm * (fail_mm - toe_mm / 2) * (0.03 + 0.97 * np.exp(-(x[post] - fail_mm)
                                                                         / 0.05))
    return t, x, F + rng.normal(0.0, noise_N, x.size)


def write_outlier_study(folder: Path, bad_area_mm2: float | None = 500.0,
                        exclude_bad: bool = False, prefix: str = "S", seed0: int = 0) -> Path:
    """The SYNTHETIC ten-curve study; the seventh specimen's sheet area ``bad_area_mm2``
    (None: its true 50); ids ``prefix`` + 1..10, noise seeds ``seed0`` + 0..9."""
    (folder / "curves").mkdir(parents=True, exist_ok=True)
    rows = []
    for i in range(10):
        rate = (0.003, 0.03, 0.3)[i % 3]
        t, x, F = toe_linear_curve(120.0 * (1 + 0.08 * np.sin(i + 1)), rate, seed=seed0 + i)
        sid = f"{prefix}{i + 1}"
        bad = i == 6
        body = "\n".join(f"{a:.4f},{b:.5f},{c:.3f}" for a, b, c in zip(t, x, F, strict=True))
        (folder / f"curves/{sid}.csv").write_text(
            "# SYNTHETIC toe-linear-failure curve (ligfit tests; NOT measured data)\n"
            "time_s,elongation_mm,force_N\n" + body + "\n")
        area = bad_area_mm2 if bad and bad_area_mm2 is not None else 50.0
        rows.append({"specimen": sid, "file": f"curves/{sid}.csv", "strain_rate_per_s": rate,
                     "length_mm": 30.0, "area_mm2": area, "data": "SYNTHETIC",
                     "exclude": "area not checked" if exclude_bad and bad else ""})
    sheet = folder / "specimens.csv"
    pd.DataFrame(rows).to_csv(sheet, index=False)
    return sheet


@pytest.fixture(scope="module")
def bad_sheet(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return write_outlier_study(tmp_path_factory.mktemp("outlier"))


@pytest.fixture(scope="module")
def bad_fit(bad_sheet: Path) -> FitResult:
    return fit(load_study(bad_sheet), n_starts=3)


@pytest.fixture(scope="module")
def nine_curve_fit(bad_sheet: Path) -> FitResult:
    """The reference of the acceptance: the same fit of the nine good curves alone (S7
    excluded in the sheet, no influence computed)."""
    st = load_study(bad_sheet).with_exclusions({BAD: "reference fit"}).included()
    return fit(st, n_starts=3, influence=False)


def test_hampel_weight_is_the_three_part_redescending_weight():
    a, b, c = HAMPEL
    u = np.array([0.0, 1.0, a, (a + b) / 2, b, (b + c) / 2, c, 2 * c, np.nan])
    # by hand: 1 up to a; a/u up to b; a (c - u) / (u (c - b)) up to c; 0 beyond
    m = (a + b) / 2
    q = (b + c) / 2
    expected = [1.0, 1.0, 1.0, a / m, a / b, a * (c - q) / (q * (c - b)), 0.0, 0.0, 0.0]
    np.testing.assert_allclose(hampel_weight(u), expected, rtol=1e-15, atol=0)


def test_leave_one_out_is_the_fit_of_the_others(bad_fit, nine_curve_fit):
    # S7 left out: the warm-started refit reaches the optimum a cold fit of the nine finds
    row = next(r for r in bad_fit.influence if r["specimen"] == BAD)
    for n, p in nine_curve_fit.parameters.items():
        if n == "eta_MPa_s":  # undetermined (no rate effect in the data): 0.096 SE apart
            continue
        assert row[f"{n}_without"] == pytest.approx(p.value, rel=1e-4), n
    # the others' R² without S7 is the nine-curve fit's own R²
    assert row["r2_rest_without"] == pytest.approx(nine_curve_fit.goodness["r2"], abs=1e-5)
    # ... and with it: the least-squares fit's R² on the nine curves' samples, by hand
    ls = bad_fit.robust["least_squares"]
    lsm = type(bad_fit.model)(**{k: v["value"] for k, v in ls["parameters"].items()})
    F, Fhat = [], []
    for c in bad_fit.data:
        if c.specimen != BAD:
            F.append(c.force_N)
            Fhat.append(c.area_mm2 * lsm.nominal_stress_MPa(c.log_strain,
                                                            c.log_strain_rate_per_s))
    F, Fhat = np.concatenate(F), np.concatenate(Fhat)
    r2 = 1 - np.sum((F - Fhat) ** 2) / np.sum((F - F.mean()) ** 2)
    assert row["r2_rest"] == pytest.approx(r2, abs=1e-9)
    assert row["delta_r2_rest"] > R2_LIFT and row["influential"]
    # Δ in SE units: (value without − value) / stderr of the least-squares fit
    for n, p in ls["parameters"].items():
        assert row[f"delta_{n}_se"] == pytest.approx(
            (row[f"{n}_without"] - p["value"]) / p["stderr"], rel=1e-12)
    # one row per specimen, no other specimen influential
    assert [r["specimen"] for r in bad_fit.influence] == [f"S{i}" for i in range(1, 11)]
    assert [r["specimen"] for r in bad_fit.influence if r["influential"]] == [BAD]


def test_the_default_fit_is_not_captured_by_the_wrong_area(bad_fit, nine_curve_fit):
    # before issue 41: K 1.3e4 MPa, six of the nine good curves with R² < 0
    K9 = nine_curve_fit.parameters["K_MPa"].value
    assert abs(bad_fit.parameters["K_MPa"].value / K9 - 1) < 0.10
    good = [c for c in bad_fit.curves if c["specimen"] != BAD]
    assert len(good) == 9 and min(c["r2"] for c in good) >= 0.9
    assert bad_fit.robust["down_weighted"] == {BAD: 0.0}
    assert bad_fit.robust["goodness_full_weight"]["n"] == sum(c["n"] for c in good)
    # the least-squares fit it replaced is kept, and was captured
    ls_K = bad_fit.robust["least_squares"]["parameters"]["K_MPa"]["value"]
    assert abs(ls_K / K9 - 1) > 1.0
    # predictions' reference area: the mean of the specimens the result stands on
    assert bad_fit.settings.reference_area_mm2 == pytest.approx(50.0)
    # one warning names S7, its influence, the plausibility flag and what to do
    named = [w for w in bad_fit.warnings if "influential" in w]
    assert len(named) == 1
    w = named[0]
    assert f"{BAD} (" in w and "R² -0.8" in w and "0.987" in w
    assert "implausible area_mm2: 500 mm²" in w and "weight 0.00" in w
    assert "fix the sheet" in w and "exclude column" in w and "keep it" in w
    assert not any("R²" in x and "< 0" in x and f"curve {BAD} " not in x
                   for x in bad_fit.warnings)


def test_a_clean_study_gives_the_least_squares_fit_bit_for_bit(tmp_path):
    st = load_study(write_outlier_study(tmp_path, bad_area_mm2=None))
    with_influence = fit(st)
    plain = fit(st, influence=False)
    assert with_influence.robust == {}
    assert with_influence.model.values() == plain.model.values()
    assert with_influence.warnings == plain.warnings
    assert len(with_influence.influence) == 10
    assert not any(r["influential"] for r in with_influence.influence)
    assert all(r["robust_weight"] == 1.0 for r in with_influence.influence)


def test_two_specimens_have_no_influence(bad_sheet):
    st = load_study(bad_sheet)
    two = st.with_exclusions({s.id: "test" for s in st.specimens[2:]}).included()
    r = fit(two)
    assert r.influence == [] and r.robust == {}


def test_fit_json_round_trips_influence_and_robust(bad_fit, tmp_path):
    path = tmp_path / "FIT.json"
    bad_fit.to_json(path)
    back = FitResult.from_json(path)
    assert json.loads(back.to_json()) == json.loads(path.read_text())
    assert back.influence[6]["specimen"] == BAD and back.robust["weights"][BAD] == 0.0


@pytest.mark.parametrize(("edit", "field"), [
    (lambda d: d["influence"][0].update(robust_weight=1.5), "influence[0].robust_weight"),
    (lambda d: d["influence"][1].update(delta_G_se=1.0), "influence[1].delta_G_se"),
    (lambda d: d["influence"][2].update(beyond_interval=["G"]),
     "influence[2].beyond_interval[0]"),
    (lambda d: d["influence"][3].update(influential="yes"), "influence[3].influential"),
    (lambda d: d["robust"]["weights"].update(S7=-0.1), "robust.weights.S7"),
    (lambda d: d["robust"].pop("least_squares"), "robust.least_squares"),
])
def test_fit_json_refuses_a_bad_influence_field(bad_fit, edit, field):
    d = json.loads(bad_fit.to_json())
    check_fit(d)  # as written: accepted
    edit(d)
    with pytest.raises(InputFileError, match=field.replace("[", r"\[").replace("]", r"\]")):
        check_fit(d)


def test_ligfit_fit_names_the_specimen_once(bad_sheet, tmp_path):
    code, out, err = run_cli("fit", str(bad_sheet), "--out", str(tmp_path / "f.json"))
    assert code == 0, err
    lines = [x for x in err.splitlines() if x.startswith("ligfit: warning:")
             and "influential" in x]
    assert len(lines) == 1 and BAD in lines[0]
    assert "[[Robust fit]]" in out and "S7 weight 0.00" in out
    assert "[[Influence]]" in out


def test_excluding_the_specimen_leaves_no_influential_one(tmp_path):
    st = load_study(write_outlier_study(tmp_path, exclude_bad=True))
    r = fit(st.included(), n_starts=3)
    assert len(r.influence) == 9 and not any(x["influential"] for x in r.influence)
    assert r.robust == {}


@pytest.mark.slow
def test_analyze_writes_influence_csv_and_the_report_says_it(bad_sheet, tmp_path):
    out = tmp_path / "out"
    code, _, err = run_cli("analyze", str(bad_sheet), "--out", str(out), "--quiet",
                           "--no-xlsx")
    assert code == 0, err
    t = pd.read_csv(out / "influence.csv")
    assert list(t["specimen"]) == [f"S{i}" for i in range(1, 11)]
    assert list(t.loc[t["influential"], "specimen"]) == [BAD]
    assert t.set_index("specimen").loc[BAD, "robust_weight"] == 0.0
    assert "implausible area_mm2" in t.set_index("specimen").loc[BAD, "flagged"]
    html = (out / "report.html").read_text()
    assert "Influence of each specimen" in html and "down-weighted S7 (weight 0.00)" in html
    fitted = json.loads((out / "fit.json").read_text())
    assert [r["specimen"] for r in fitted["influence"]] == list(t["specimen"])


def test_a_change_beyond_a_determined_interval_is_influential():
    from ligfit.fitting.influence import LeaveOut, influence_rows
    from ligfit.fitting.result import FitParameter

    params = {"K_MPa": FitParameter(value=100.0, stderr=2.0, ci95=[96.0, 104.0], unit="MPa"),
              # an interval wider than the value: not determined, no yardstick
              "eta_MPa_s": FitParameter(value=1.0, stderr=1.0, ci95=[0.1, 3.0], unit="MPa s")}
    outs = [LeaveOut("A", np.zeros(2), {"K_MPa": 108.5, "eta_MPa_s": 1.0}, True, 5, 0.9, 0.9),
            LeaveOut("B", np.zeros(2), {"K_MPa": 107.5, "eta_MPa_s": 9.0}, True, 5, 0.9,
                     0.95),
            LeaveOut("C", np.zeros(2), {"K_MPa": 100.0, "eta_MPa_s": 1.0}, True, 5, 0.5,
                     0.61)]
    rows = influence_rows(outs, params, ["K_MPa", "eta_MPa_s"])
    # A: |108.5 - 100| = 8.5 > the interval's width 8; B: 7.5 < 8, and eta's 8 is not
    # counted (its interval is wider than its value); C: the others' R² up by 0.11 > 0.1
    assert [r["beyond_interval"] for r in rows] == [["K_MPa"], [], []]
    assert [r["influential"] for r in rows] == [True, False, True]
    assert rows[0]["delta_K_MPa_se"] == pytest.approx(8.5 / 2.0)
    assert rows[1]["delta_eta_MPa_s_se"] == pytest.approx(8.0)
    assert rows[2]["delta_r2_rest"] == pytest.approx(0.11)


def test_a_validation_verdict_carried_by_one_curve_says_so(tmp_path):
    from ligfit.predict import validate_study

    res = fit(load_study(write_outlier_study(tmp_path / "fit", bad_area_mm2=None)))
    good = validate_study(res, load_study(write_outlier_study(
        tmp_path / "good", bad_area_mm2=None, prefix="V", seed0=100)))
    bad = validate_study(res, load_study(write_outlier_study(
        tmp_path / "bad", prefix="V", seed0=100)))
    # by hand from the per-curve table: with V7 the slow rate's mean NRMSE is far above the
    # rule's 0.05, without it every rate's is below
    t = bad.table
    slow = t[t["strain_rate_per_s"] == 0.003]
    assert slow["nrmse"].mean() > 0.05
    assert slow.loc[slow["specimen"] != "V7", "nrmse"].mean() <= 0.05
    assert t.loc[t["specimen"] != "V7"].groupby("strain_rate_per_s")["nrmse"].mean().max() \
        <= 0.05
    notes = [w for w in bad.warnings if "rests on one curve" in w]
    assert len(notes) == 1 and "V7 (0.003 1/s" in notes[0]
    assert "without it: the fit predicts the independent specimens" in notes[0]
    assert "rests on one curve" in bad.verdict
    # the clean validation: its verdict stands without any one curve
    assert not any("rests on one curve" in w for w in good.warnings)


def test_population_outlier_is_measured_against_the_others():
    from ligfit.fitting.influence import POPULATION_Z, population_outliers

    K = [80.0, 85.0, 90.0, 88.0, 9.0]
    rows = [{"specimen": f"P{i}", "parameters": {"K_MPa": {"value": k}}}
            for i, k in enumerate(K)]
    w = population_outliers(rows, ["K_MPa"], {"P4": ["implausible area_mm2: 500 mm²"]})
    # by hand: log 9 against the other four's log mean and sample SD
    rest = np.log(K[:4])
    z = abs(np.log(9.0) - rest.mean()) / rest.std(ddof=1)
    assert z > POPULATION_Z
    assert f"P4's own K_MPa 9 is {z:.0f} SDs" in w
    assert f"geometric mean {np.exp(rest.mean()):.4g}; with it {np.exp(np.log(K).mean()):.4g}" in w
    assert "already flagged: implausible area_mm2" in w and "P0" not in w
    # at a limit of a specimen's search: no spread to measure against
    rows[0]["parameters"]["K_MPa"]["at_bound"] = "lower"
    assert population_outliers(rows, ["K_MPa"], {}) == ""


def test_population_fit_keeps_the_influence_and_names_the_outlier(bad_sheet):
    r = fit(load_study(bad_sheet), population=True)
    assert len(r.influence) == 10 and r.robust["down_weighted"] == {BAD: 0.0}
    assert sum("influential specimen: S7" in w for w in r.warnings) == 1
    assert sum(w.startswith("population fit: S7's own K_MPa") for w in r.warnings) == 1
