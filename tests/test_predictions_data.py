"""Predictions know their data (issue 28): one extrapolation rule, predictions that stop
where the measurements stop, default rates from the study, validation over distinct rates.

The study is SYNTHETIC: sub-failure ramps of a known De Vita-Slaughter material, stopped at
10 % strain (as the canine toe-region tests of the issue), at three rates.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

import ligfit
from ligfit.datasets.synthetic import single_ramp_record, write_study
from ligfit.predict.prediction import (
    STRAIN_TOLERANCE,
    default_prediction_rates,
    extrapolation,
    prediction_table,
)

from .conftest import run_cli

TRUE = ligfit.DeVitaSlaughter(alpha=0.06, beta=2.5, K_MPa=150.0, eta_MPa_s=50.0)
START = dict(alpha=0.1, beta=2.0, K_MPa=100.0, eta_MPa_s=30.0)
END = 0.10  # every curve stops at 10 % strain


def _sheet(path, rates=(0.003, 0.03, 0.3), groups=None):
    specs = []
    for i, r in enumerate(rates):
        for k in range(2):
            rec = single_ramp_record(TRUE, rate_per_s=r, max_strain=END, length_mm=30.0,
                                     area_mm2=50.0 + 5 * k, sample_hz=min(2000.0, 3000 * r),
                                     noise_N=0.05, seed=10 * i + k)
            s = {"specimen": f"S{r:g}-{k}", "record": rec, "strain_rate_per_s": r}
            if groups:
                s["group"] = groups[k]
            specs.append(s)
    return write_study(path, specs, "stopped at 10 % strain")


@pytest.fixture(scope="module")
def fitted(tmp_path_factory):
    base = tmp_path_factory.mktemp("ten")
    st = ligfit.load_study(_sheet(base))
    res = ligfit.fit(st, initial=START, max_strain=0.3)
    fj = base / "fit.json"
    res.to_json(fj)
    return base, st, res, fj


def test_fit_json_records_the_strain_reached_per_rate(fitted):
    _, _, res, fj = fitted
    pairs = json.loads(fj.read_text())["settings"]["strain_reached_by_rate"]
    assert [p[0] for p in pairs] == [0.003, 0.03, 0.3]
    for _, s in pairs:  # the curves stop at 10 % strain, not at the 30 % cut-off
        assert s == pytest.approx(END, abs=0.002)


def test_every_prediction_row_beyond_the_data_is_extrapolated(fitted):
    _, _, res, _ = fitted
    table, _ = prediction_table(res, default_prediction_rates([0.003, 0.03, 0.3]), 0.3)
    strain = table["elongation_mm"] / res.settings.reference_length_mm
    beyond = strain > END * (1 + STRAIN_TOLERANCE) + 0.002
    assert beyond.any()
    assert table.loc[beyond, "extrapolated"].all()
    # at a tested rate, the rows within the data are not extrapolated
    inside = (table["strain_rate_per_s"] == 0.03) & (strain < 0.09)
    assert inside.any() and not table.loc[inside, "extrapolated"].any()


def test_analyze_predictions_stop_at_the_strain_measured(fitted):
    _, _, res, _ = fitted
    table, _ = prediction_table(res, [0.01, 0.1], None)  # no --max-strain: stop at the data
    strain = table["elongation_mm"] / res.settings.reference_length_mm
    assert strain.max() == pytest.approx(END, abs=0.002)
    assert not table["extrapolated"].any()  # 0.01 and 0.1 lie between the fitted rates


def test_no_extrapolated_row_is_drawn_solid(fitted):
    import matplotlib.pyplot as plt

    from ligfit.output.figures import plot_predictions

    _, _, res, _ = fitted
    ax = plot_predictions(res, default_prediction_rates([0.003, 0.03, 0.3]), 0.3)
    L = res.settings.reference_length_mm
    solid = [ln for ln in ax.get_lines() if ln.get_linestyle() == "-" and len(ln.get_xdata())]
    dashed = [ln for ln in ax.get_lines() if ln.get_linestyle() == "--"
              and len(ln.get_xdata())]
    assert solid and dashed
    for ln in solid:
        assert np.max(ln.get_xdata()) / L <= END * (1 + STRAIN_TOLERANCE) + 0.002
    # 3 1/s is ten times the top rate: every row extrapolated, nothing of it solid
    assert not [ln for ln in solid if ln.get_gid() == "solid 3"]
    plt.close(ax.figure)


def test_default_prediction_rates_come_from_the_study():
    # rates, geometric midpoints sqrt(0.003*0.03) = 0.00949, sqrt(0.03*0.3) = 0.0949, x10
    assert default_prediction_rates([0.003, 0.03, 0.3]) == (0.003, 0.00949, 0.03, 0.0949,
                                                             0.3, 3.0)


def test_one_rate_rule_factor_two_in_predict_and_validate(fitted, tmp_path):
    base, _, res, _ = fitted
    assert extrapolation(res, 0.55).notes == []  # within a factor 2 of 0.3
    assert extrapolation(res, 0.65).rate_outside
    assert not extrapolation(res, 0.0016).rate_outside and extrapolation(res, 0.0014).rate_outside
    # validate agrees: 0.5 1/s (1.7x the top rate) is no extrapolation, 1 1/s (3.3x) is
    new = ligfit.load_study(_sheet(tmp_path / "new", rates=(0.5, 1.0)))
    v = res.validate(new)
    ext = v.per_rate.set_index("strain_rate_per_s")["extrapolated"].to_dict()
    assert ext == {0.5: False, 1.0: True}


def test_export_opensim_says_the_ligament_works_beyond_the_fitted_strain(fitted, tmp_path):
    _, _, _, fj = fitted
    out = tmp_path / "l.osim"
    code, _, err = run_cli("export", "opensim", str(fj), "--strain-rate", "0.03",
                           "--area-mm2", "50", "--length-mm", "30", "--max-strain", "0.3",
                           "--out", str(out))
    assert code == 0, err
    assert "beyond the largest strain measured at the nearest fitted rate 0.03 1/s" in err
    assert "extrapolated: true" in out.read_text()


def test_an_old_fit_json_without_strains_per_rate_falls_back_with_a_note(fitted, tmp_path):
    _, _, _, fj = fitted
    d = json.loads(fj.read_text())
    del d["settings"]["strain_reached_by_rate"]
    old = tmp_path / "old.json"
    old.write_text(json.dumps(d))
    code, _, err = run_cli("predict", str(old), "--strain-rate", "0.03", "--max-strain", "0.3",
                           "--area-mm2", "50", "--length-mm", "30", "--out",
                           str(tmp_path / "p.csv"))
    assert code == 0, err
    assert "does not record the strain its curves reached per rate" in err
    assert "extrapolation" not in err  # the cut-off 0.3 stands for the strain reached


def test_validation_runs_over_distinct_rates_not_groups(tmp_path):
    """Two treatment groups, each at three rates: leave-one-rate-out runs (the old rule
    needed three groups); two rates only: the report says why it did not run."""
    from ligfit.pipeline import run

    st = ligfit.load_study(_sheet(tmp_path / "g", groups=("A", "B")))
    assert len(st.groups) == 2
    o = run(st, compare=False)
    assert sorted(o.loro["held_out_rate_per_s"].round(6)) == [0.003, 0.03, 0.3]
    st2 = ligfit.load_study(_sheet(tmp_path / "two", rates=(0.003, 0.03)))
    o2 = run(st2, compare=False)
    assert o2.loro.empty
    assert any("did not run: the study has 2 distinct strain rates" in n for n in o2.fit_notes)
