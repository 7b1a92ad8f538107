"""A hand-made lab study (SYNTHETIC demo curves, ';' sheet, decimal commas, one curve
written in kN under a force_N header) run through the CLI as a new user would."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from ligfit.predict import validate_study

from .conftest import run_cli

DEMO = Path(__file__).resolve().parents[1] / "src" / "ligfit" / "data" / "demo" / "curves"
ROWS = [("S1", "0,003", "32,0", "50,0", "FI"), ("S3", "0,003", "34,0", "80,0", "FI"),
        ("S7", "0,03", "35,0", "44,0", "FI"), ("S8", "0,03", "30,0", "50,0", "FI"),
        ("S9", "0,03", "32,0", "50,0", "MS"), ("S13", "0,3", "31,0", "77,0", "FI"),
        ("S14", "0,3", "30,0", "99,0", "FI")]


def lab_study(tmp: Path, kn_specimen: str = "S8") -> Path:
    """SYNTHETIC study from the bundled demo curves; ``kn_specimen``'s force is in kN."""
    (tmp / "curves").mkdir()
    for sid, *_ in ROWS:
        text = (DEMO / f"{sid}.csv").read_text()
        if sid == kn_specimen:
            lines = text.splitlines()
            body = [lines[0], lines[1]] + [
                ",".join([*ln.split(",")[:2], f"{float(ln.split(',')[2]) / 1000:.6f}"])
                for ln in lines[2:]]
            text = "\n".join(body) + "\n"
        (tmp / "curves" / f"{sid}.csv").write_text(text)
    sheet = tmp / "specimens.csv"
    sheet.write_text("specimen;file;strain_rate_per_s;length_mm;area_mm2;rupture_site;data\n"
                     + "".join(f"{s};curves/{s}.csv;{r};{L};{A};{site};SYNTHETIC\n"
                               for s, r, L, A, site in ROWS))
    return sheet


def test_population_fit_with_an_undetermined_specimen_gives_open_interval(tmp_path):
    # S8's force is 1000x too small: its per-specimen scale parameters are undetermined
    # (log-SE in the thousands); exp(1.96 * se) used to overflow into an internal error
    sheet = lab_study(tmp_path)
    out = tmp_path / "fit.json"
    code, _, err = run_cli("fit", str(sheet), "--population", "--out", str(out))
    assert code == 0, err
    assert "Traceback" not in err and "internal error" not in err
    fit = json.loads(out.read_text())
    for s in fit["specimens"]:
        for p in s["parameters"].values():
            lo, hi = p["ci95"]
            if lo is not None and hi is not None:  # a closed interval holds its value
                assert lo <= p["value"] <= hi and np.isfinite([lo, hi]).all()
    ks = {s["specimen"]: s["parameters"]["K_MPa"] for s in fit["specimens"]}
    # relative SE of the kN specimen's K is far beyond any meaningful interval
    assert ks["S8"]["stderr"] > 5 * ks["S8"]["value"]
    assert None in ks["S8"]["ci95"]


def test_fit_says_the_plausibility_check_of_a_curve_in_kN(tmp_path):
    # 'properties' flags S8 (modulus ~0.04 MPa: force in kN labelled N); 'fit' fits the same
    # curves and used to say nothing about it
    sheet = lab_study(tmp_path)
    for extra in ((), ("--quiet",)):
        code, _, err = run_cli("fit", str(sheet), "--out", str(tmp_path / "fit.json"), *extra)
        assert code == 0, err
        s8 = [ln for ln in err.splitlines() if "S8" in ln and "implausible Young" in ln]
        assert len(s8) == 1 and "kN" in s8[0], err
        assert not any("S1" in ln and "implausible" in ln for ln in err.splitlines())


def test_validate_leaves_out_excluded_specimens_and_says_when_not_independent(tmp_path):
    sheet = lab_study(tmp_path, kn_specimen="")
    fit_json = tmp_path / "fit.json"
    assert run_cli("fit", str(sheet), "--quiet", "--out", str(fit_json))[0] == 0
    # the same sheet, S3 now excluded: a user "validating" on the fitted specimens
    text = sheet.read_text().splitlines()
    text[0] += ";exclude"
    text[1:] = [ln + (";grip slippage" if ln.startswith("S3;") else ";") for ln in text[1:]]
    sheet2 = tmp_path / "again.csv"
    sheet2.write_text("\n".join(text) + "\n")
    out = tmp_path / "val"
    code, stdout, err = run_cli("validate", str(fit_json), str(sheet2), "--out", str(out))
    assert code == 0, err
    table = (out / "validation.csv").read_text().splitlines()
    ids = [ln.split(",")[0] for ln in table[1:]]
    assert "S3" not in ids and len(ids) == len(ROWS) - 1  # the excluded one is not validated
    assert "excluded" in err and "S3" in err
    assert "not independent" in err and "not independent" in json.loads(
        (out / "validation.json").read_text())["verdict"].lower()


@pytest.mark.slow
def test_a_sheet_or_curves_marked_synthetic_label_report_review_and_fit(tmp_path):
    # no manifest saying synthetic = true: the sheet's data column and the curve headers say
    # SYNTHETIC, as ligfit.datasets.synthetic.write_study writes them
    from ligfit.io import load_study

    sheet = lab_study(tmp_path, kn_specimen="")
    assert load_study(sheet).synthetic
    out = tmp_path / "out"
    code, stdout, err = run_cli("analyze", str(sheet), "--out", str(out), "--quiet")
    assert code == 0, err
    assert "SYNTHETIC DATA" in (out / "report.html").read_text()
    assert json.loads((out / "fit.json").read_text())["settings"]["data"] == "SYNTHETIC"
    code, stdout, err = run_cli("fit", str(sheet), "--out", str(tmp_path / "f.json"))
    assert code == 0 and "data: SYNTHETIC" in stdout, err
    assert run_cli("review", str(sheet), "--out", str(tmp_path / "rev"), "--quiet")[0] == 0
    assert "SYNTHETIC DATA" in (tmp_path / "rev" / "review.html").read_text()


def test_lower_case_synthetic_is_a_material_not_a_label(tmp_path):
    from ligfit.io import load_study

    sheet = lab_study(tmp_path, kn_specimen="")
    sheet.write_text(sheet.read_text().replace(";SYNTHETIC\n", ";synthetic graft\n"))
    for f in (tmp_path / "curves").iterdir():  # measured-looking files: no banner line
        f.write_text("\n".join(f.read_text().splitlines()[1:]) + "\n")
    assert not load_study(sheet).synthetic


def test_prediction_from_a_synthetic_fit_says_synthetic(tmp_path):
    sheet = lab_study(tmp_path, kn_specimen="")
    fit_json = tmp_path / "fit.json"
    assert run_cli("fit", str(sheet), "--quiet", "--out", str(fit_json))[0] == 0
    out = tmp_path / "p.csv"
    code, _, err = run_cli("predict", str(fit_json), "--strain-rate", "0.03", "--area-mm2",
                           "50", "--length-mm", "30", "--out", str(out))
    assert code == 0 and "SYNTHETIC" in err, err
    assert json.loads((tmp_path / "p.csv.json").read_text())["data"] == "SYNTHETIC"


def test_out_on_an_input_file_is_refused_and_the_input_kept(tmp_path):
    sheet = lab_study(tmp_path, kn_specimen="")
    curve = tmp_path / "curves" / "S1.csv"
    before = {p: p.read_bytes() for p in (sheet, curve)}
    for args in (("properties", str(sheet), "--out", str(sheet)),
                 ("inspect", str(curve), "--out", str(curve)),
                 ("fit", str(sheet), "--out", str(curve))):
        code, _, err = run_cli(*args)
        assert code == 2 and len(err.strip().splitlines()) == 1, err
        assert "input file" in err and "another output name" in err
    assert {p: p.read_bytes() for p in before} == before


def test_usage_errors_are_one_line_exit_2(tmp_path):
    sheet = lab_study(tmp_path, kn_specimen="")
    code, _, err = run_cli("fit", str(sheet), "--max-strain", "30")
    assert code == 2 and len(err.strip().splitlines()) == 1, err
    assert "--max-strain" in err and "0.3" in err


def test_unknown_unit_fix_names_a_unit_of_the_right_quantity(tmp_path):
    f = tmp_path / "unk.csv"
    f.write_text("Time (s),Extension (furlong),Load (N)\n"
                 + "".join(f"{i},{i},{i * i}\n" for i in range(8)))
    code, _, err = run_cli("inspect", str(f))
    assert code == 2 and "furlong" in err
    assert 'elongation = "mm"' in err  # not a force unit for a length column


def test_tampered_fit_json_rates_and_domain_give_one_clean_error(tmp_path):
    sheet = lab_study(tmp_path, kn_specimen="")
    good = tmp_path / "fit.json"
    assert run_cli("fit", str(sheet), "--quiet", "--out", str(good))[0] == 0
    d = json.loads(good.read_text())
    bad_rates = json.loads(json.dumps(d))
    bad_rates["settings"]["rates_per_s"] = "abc"  # was an internal error (float('a'))
    neg = json.loads(json.dumps(d))
    neg["parameters"]["K_MPa"]["value"] = -5.0  # its message used to nest itself twice
    for name, doc, words in (("rates", bad_rates, "settings.rates_per_s"),
                             ("neg", neg, "outside its domain")):
        f = tmp_path / f"{name}.json"
        f.write_text(json.dumps(doc))
        out = tmp_path / f"{name}.csv"
        code, _, err = run_cli("predict", str(f), "--strain-rate", "0.03", "--out", str(out))
        assert code == 2 and len(err.strip().splitlines()) == 1, err
        assert words in err and err.count("give a FIT.json") == 1, err
        assert not out.exists()


@pytest.mark.slow
def test_stats_of_a_properties_table_repeats_its_plausibility_warnings(tmp_path):
    sheet = lab_study(tmp_path)
    props = tmp_path / "props.csv"
    assert run_cli("properties", str(sheet), "--quiet", "--out", str(props))[0] == 0
    code, _, err = run_cli("stats", str(props), "--group-by", "rupture_site", "--quiet",
                           "--out", str(tmp_path / "st"))
    assert code == 0, err
    lines = [ln for ln in err.splitlines() if "implausible" in ln]
    assert len(lines) == 1 and "S8" in lines[0], err


@pytest.mark.slow
def test_figures_of_a_synthetic_study_say_synthetic(tmp_path, monkeypatch):
    from ligfit.io import load_study
    from ligfit.output import figures
    from ligfit.properties import analyze_study

    sheet = lab_study(tmp_path, kn_specimen="")
    out = tmp_path / "out"
    code, _, err = run_cli("analyze", str(sheet), "--out", str(out), "--quiet",
                           "--figures", "png,svg")
    assert code == 0, err
    for stem in ("curves", "fit", "properties"):  # the mark's gid is kept in the SVG
        assert 'id="synthetic"' in (out / "figures" / f"{stem}.svg").read_text()
    marked = []
    # the QA figures look the mark up in their own module, figures.specimen
    monkeypatch.setattr(figures.specimen, "mark_synthetic", lambda fig: marked.append(fig))
    st = load_study(sheet)
    figures.specimen_figures(st, analyze_study(st))
    assert len(marked) == len(st.specimens)  # every QA figure is marked


def test_opensim_export_of_a_synthetic_fit_says_synthetic(tmp_path):
    sheet = lab_study(tmp_path, kn_specimen="")
    fit_json = tmp_path / "fit.json"
    assert run_cli("fit", str(sheet), "--quiet", "--out", str(fit_json))[0] == 0
    osim = tmp_path / "lig.osim"
    code, _, err = run_cli("export", "opensim", str(fit_json), "--strain-rate", "0.03",
                           "--area-mm2", "50", "--length-mm", "30", "--out", str(osim))
    assert code == 0 and "SYNTHETIC" in err, err
    assert "SYNTHETIC" in osim.read_text().splitlines()[1]  # the header comment


def test_validation_figure_shows_the_mean_of_all_curves_and_says_not_independent(tmp_path):
    import ligfit
    from ligfit.io import load_study
    from ligfit.output.figures import plot_validation, pyplot

    st = load_study(lab_study(tmp_path, kn_specimen=""))
    res = ligfit.fit(st)
    v = validate_study(res, st)
    ax = plot_validation(v, res.model.name)
    assert "NOT independent" in ax.get_title(loc="left")
    for g, d in v.average.groupby("group"):
        full = d.loc[d["n_specimens"] == d["n_specimens"].max(), "elongation_mm"]
        line = next(ln for ln in ax.get_lines() if ln.get_label().startswith(f"{g} s⁻¹ measured"))
        # the plotted mean stops where the shortest curve of the rate ends
        assert line.get_xdata().max() == full.max()
    pyplot().close("all")


def test_a_tenfold_rate_typo_is_caught_from_the_recorded_speed(tmp_path):
    # S9 was pulled at 0.83 mm/s (L0 32 mm, 0.026 1/s); the sheet says 0.3 instead of 0.03:
    # it would silently join the 0.3 1/s group of the statistics
    sheet = lab_study(tmp_path, kn_specimen="")
    sheet.write_text(sheet.read_text().replace("S9;curves/S9.csv;0,03;", "S9;curves/S9.csv;0,3;"))
    code, _, err = run_cli("properties", str(sheet), "--quiet", "--out", str(tmp_path / "p.csv"))
    assert code == 0, err
    s9 = [ln for ln in err.splitlines() if "S9" in ln]
    assert len(s9) == 1 and "0.83 mm/s" in s9[0] and "disagree" in s9[0], err
    # the correct sheet (nominal rates, 15 % from the recorded speeds) raises no such note
    sheet.write_text(sheet.read_text().replace("S9;curves/S9.csv;0,3;", "S9;curves/S9.csv;0,03;"))
    code, _, err = run_cli("properties", str(sheet), "--quiet", "--out", str(tmp_path / "p.csv"))
    assert code == 0 and "record's own" not in err, err
