"""Issue 42: checks a person reads (findings grouped, ranked and short), paths relative to
the study, significant digits, figures that fit the protocol, legends inside their figures.

Every study here is SYNTHETIC: a De Vita-Slaughter ramp to failure
(:func:`ligfit.datasets.synthetic.single_ramp_record`) written with channel names ligfit does
not know ("Ch1 (s)", ...), and the closed-form load-unload and ramp-hold records of
``tests/test_protocols.py``.
"""

from __future__ import annotations

import csv
import re
import zipfile
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

import ligfit
from ligfit.core.findings import (
    Finding,
    classify,
    display_path,
    grouped,
    merged,
    relative_text,
    specimen_ranges,
)
from ligfit.core.formats import decimals_for, significant
from ligfit.datasets.synthetic import single_ramp_record
from ligfit.properties.protocols import relaxation_properties

from .conftest import run_cli
from .test_protocols import XM, C, load_unload, ramp_hold

MODEL = ligfit.DeVitaSlaughter(alpha=0.06, beta=2.5, K_MPa=150.0, eta_MPa_s=50.0)
#: the issue's 10-curve study: 5 rates typed within 10 % of the intended 0.003, 0.03, 0.3
RATES = [0.003, 0.0031, 0.003, 0.0032, 0.03, 0.031, 0.03, 0.033, 0.3, 0.31]
TYPOS = {"C1", "C3", "C5", "C7", "C9"}
BAD_AREA = "C7"


def ten_curve_study(folder: Path) -> Path:
    """SYNTHETIC: 10 ramps to failure, channels 'Ch1 (s)', 'Ch2 (mm)', 'Ch3 (N)' (names no
    reader knows, units that say the roles), 5 rate typos, C7's area typed 10x."""
    (folder / "curves").mkdir(parents=True)
    rows = ["specimen,file,strain_rate_per_s,length_mm,area_mm2"]
    for k, r in enumerate(RATES):
        rec = single_ramp_record(MODEL, rate_per_s=r, failure_strain=0.2 + 0.01 * k, seed=k,
                                 sample_hz=min(1000.0, 70.0 / r))
        lines = ["Ch1 (s),Ch2 (mm),Ch3 (N)"] + [
            f"{t:.5f},{x:.5f},{f:.4f}" for t, x, f in
            zip(rec.time_s, rec.elongation_mm, rec.force_N, strict=True)]
        (folder / f"curves/C{k}.csv").write_text("\n".join(lines) + "\n")
        area = 10 * rec.area_mm2 if f"C{k}" == BAD_AREA else rec.area_mm2
        rows.append(f"C{k},curves/C{k}.csv,{r},{rec.length_mm},{area}")
    (folder / "specimens.csv").write_text("\n".join(rows) + "\n")
    return folder / "specimens.csv"


# --- findings as records -------------------------------------------------------------------

def test_a_sentence_gets_its_kind_severity_and_fix():
    f = classify("column 3 'Ch3 (N)' taken as force from its unit 'N' (the name is not one "
                 "ligfit knows): check the roles with ligfit inspect, or name the columns in "
                 "[import] columns", ("C0",))
    assert (f.kind, f.severity, f.specimens) == ("channel-from-unit", "note", ("C0",))
    assert "check the roles" not in f.message and "[import] columns" in f.fix
    # a sentence no rule knows is a problem (shown, never folded away)
    assert classify("something new happened").severity == "problem"


def test_identical_findings_of_several_specimens_merge_problems_first():
    order = ["S1", "S2", "S3"]
    fs = [Finding("k", "note", ("S2",), "m"), Finding("p", "problem", ("S3",), "bad"),
          Finding("k", "note", ("S1",), "m")]
    out = merged(fs, order)
    assert [f.severity for f in out] == ["problem", "note"]
    assert out[1].specimens == ("S1", "S2")


def test_specimen_runs_read_first_to_last():
    order = [f"C{k}" for k in range(10)]
    assert specimen_ranges(order, order) == "C0–C9"
    assert specimen_ranges(["C1", "C3", "C4", "C5", "C9"], order) == "C1, C3–C5, C9"
    assert specimen_ranges(["C0", "C1"], order) == "C0, C1"
    # a run stays within one series of ids: two series are named apart
    mixed = ["RH0", "RH1", "RH2", "LU0", "LU1", "F0"]
    assert specimen_ranges(mixed[:5], mixed) == "RH0–RH2, LU0, LU1"


def test_one_line_per_kind_names_the_units_in_column_order():
    order = ["A", "B"]
    texts = [f"column {i} '{n}' taken as {r} from its unit '{u}' (the name is not one ligfit "
             "knows): check the roles with ligfit inspect, or name the columns in [import] "
             "columns" for i, n, r, u in ((3, "Ch3 (N)", "force", "N"),
                                          (1, "Ch1 (s)", "time", "s"),
                                          (2, "Ch2 (mm)", "elongation", "mm"))]
    fs = [classify(t, (s,)) for s in order for t in texts]
    (g,) = grouped(fs, order)
    assert g.text.startswith("A, B: channel names not recognised; roles taken from their "
                             "units (s, mm, N)")
    assert len(g.findings) == 3  # each column's sentence, once for both specimens


@pytest.fixture(scope="module")
def ten(tmp_path_factory):
    base = tmp_path_factory.mktemp("ten")
    sheet = ten_curve_study(base / "study")
    out = base / "out"
    code, stdout, err = run_cli("analyze", str(sheet), "--out", str(out), "--no-xlsx")
    assert code == 0, err
    return base, sheet, out, err


def test_ten_curve_study_checks_box_is_short_names_every_problem_and_specimen(ten):
    base, sheet, out, err = ten
    html = (out / "report.html").read_text()
    box = html[html.index('<section id="checks">'):html.index("</section>",
                                                              html.index('id="checks"'))]
    shown = box.split('<details class="notes">')[0]  # before the folded notes
    # the top-level lines (each kind's own list of findings is a disclosure inside its line)
    items = re.findall(r"^<li>(.*?)(?=<details|</li>)", shown, re.M)
    assert 1 <= len(items) <= 8
    found = pd.read_csv(out / "findings.csv", keep_default_na=False)
    problems = found[found["severity"] == "problem"]
    # the rate typos and the area are problems; both shown before any disclosure
    assert {"close-groups", "implausible-area"} <= set(problems["kind"])
    for kind in set(problems["kind"]):
        specs = {s for r in problems[problems["kind"] == kind]["specimens"] for s in
                 r.split(";") if s}
        line = next(i for i in items if _names(i, specs))
        assert line
    area_line = next(i for i in items if "area_mm2" in i)
    assert area_line.startswith(f"{BAD_AREA}:")
    rate_line = next(i for i in items if "kept apart" in i)
    assert "C0–C9" in rate_line  # every typo's group and the intended one
    # the notes (channels from units) are folded, one line for all ten specimens
    notes = box.split('<details class="notes">')[1].split("</details>")[0]
    assert "C0–C9: channel names not recognised; roles taken from their units (s, mm, N)" \
        in notes
    # the same on the terminal: one line per kind, the typos among the problems
    lines = [ln for ln in err.splitlines() if ln.startswith("check: ")]
    assert len(lines) <= 8
    assert any(ln.startswith("check: problem: C7: implausible area_mm2") for ln in lines)
    assert any(ln.startswith("check: note: C0–C9: channel names") for ln in lines)
    assert lines.index(next(ln for ln in lines if "note:" in ln)) > max(
        k for k, ln in enumerate(lines) if "problem:" in ln)


def _names(text: str, specs: set[str]) -> bool:
    """Every specimen of ``specs`` named in ``text``, singly or inside a 'first–last' run."""
    named: set[str] = set()
    for part in text.split(":")[0].split(", "):
        a, _, b = part.partition("–")
        if b:
            named |= {f"C{k}" for k in range(int(a[1:]), int(b[1:]) + 1)}
        else:
            named.add(a)
    return specs <= named


def test_findings_csv_lists_each_finding_with_its_columns(ten):
    _, _, out, _ = ten
    with (out / "findings.csv").open(newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert list(rows[0]) == ["severity", "kind", "specimens", "message", "fix"]
    chans = [r for r in rows if r["kind"] == "channel-from-unit"]
    assert len(chans) == 3  # one per column, merged over the ten specimens
    assert all(r["specimens"] == ";".join(f"C{k}" for k in range(10)) for r in chans)
    typos = {s for r in rows if r["kind"] == "close-groups" for s in r["specimens"].split(";")}
    assert TYPOS <= typos
    # severities in order: problems, notes, info
    sev = [r["severity"] for r in rows]
    assert sev == sorted(sev, key=["problem", "note", "info"].index)


def test_verbose_prints_every_finding(ten, tmp_path):
    _, sheet, _, err = ten
    code, _, verr = run_cli("properties", str(sheet), "--out", str(tmp_path / "p.csv"),
                            "--verbose")
    assert code == 0, verr
    # each of the three column sentences, under the one line of its kind
    for col in ("Ch1 (s)", "Ch2 (mm)", "Ch3 (N)"):
        assert sum(f"'{col}' taken as" in ln for ln in verr.splitlines()) == 1
    assert "'Ch1 (s)' taken as" not in err  # not without --verbose


def test_an_excluded_specimen_is_listed_once(tmp_path):
    sheet = ten_curve_study(tmp_path / "study")
    text = sheet.read_text().replace("curves/C4.csv", "curves/missing.csv")
    sheet.write_text(text)
    out = tmp_path / "out"
    code, _, err = run_cli("analyze", str(sheet), "--out", str(out), "--no-xlsx",
                           "--keep-going")
    assert code == 0, err
    found = pd.read_csv(out / "findings.csv", keep_default_na=False)
    about = found[found["specimens"].str.split(";").map(lambda s: "C4" in s)]
    assert len(about) == 1 and about["kind"].iloc[0] == "could-not-read"
    html = (out / "report.html").read_text()
    box = html[html.index('<section id="checks">'):html.index("<h2>The study</h2>")]
    before = box.split("<details")[0] + box.split("</details>")[-1]
    assert before.count("C4") == 1  # the Excluded specimens list, not the box again
    assert str(tmp_path) not in html


# --- paths ---------------------------------------------------------------------------------

def test_display_path_is_relative_to_the_study_or_the_name():
    assert display_path("/data/study/curves/a.csv", "/data/study") == "curves/a.csv"
    assert display_path("/elsewhere/a.csv", "/data/study") == "a.csv"
    assert relative_text("file /data/study/x.csv: bad (N/mm, 1/s)", "/data/study") == \
        "file x.csv: bad (N/mm, 1/s)"


def _every_output_text(folder: Path) -> dict[str, str]:
    out = {}
    for p in folder.rglob("*"):
        if not p.is_file():
            continue
        if p.suffix == ".xlsx":
            with zipfile.ZipFile(p) as z:
                out[str(p)] = "".join(z.read(n).decode("utf-8", "replace")
                                      for n in z.namelist())
        else:
            out[str(p)] = p.read_bytes().decode("utf-8", "replace")
    return out


def test_no_absolute_path_in_any_output_of_a_study_in_a_temporary_folder(ten, tmp_path):
    base, sheet, out, _ = ten
    for name, text in _every_output_text(out).items():
        assert str(base) not in text, name
    # review, fit, predict and validate of the same study
    code, _, err = run_cli("review", str(sheet), "--out", str(tmp_path / "rv"))
    assert code == 0, err
    fit = tmp_path / "f.json"
    assert run_cli("fit", str(sheet), "--out", str(fit), "--quiet")[0] == 0
    assert run_cli("predict", str(fit), "--strain-rate", "0.01", "--out",
                   str(tmp_path / "p.csv"), "--quiet")[0] == 0
    assert run_cli("validate", str(fit), str(sheet), "--out", str(tmp_path / "val"),
                   "--quiet")[0] == 0
    for name, text in _every_output_text(tmp_path).items():
        assert str(base) not in text and str(tmp_path) not in text, name


def test_no_absolute_path_in_the_demo_outputs(demo_dir):
    for name, text in _every_output_text(demo_dir).items():
        assert str(demo_dir) not in text, name
        assert str(Path(ligfit.__file__).parent) not in text, name


# --- numbers with significant digits -------------------------------------------------------

def test_significant_digits_not_fixed_decimals():
    assert significant(0.01234) == "0.01234"
    assert significant(0.0) == "0"
    assert significant(1234.5) in ("1234", "1235")
    assert significant(12.3456) == "12.35"
    assert significant(float("nan")) == "n/a"
    assert decimals_for([0.0123, 0.02]) == 3  # 0.02 -> '0.020': two significant digits
    assert decimals_for([245.3, 12.0]) == 2  # as published


def test_sub_newton_forces_read_with_significant_digits_in_report_and_review(tmp_path):
    """SYNTHETIC ramps of a few hundred millinewtons (a mouse ligament): forces scaled
    by 1e-3, so the report, Table 2 and the review page must not say 0.0 N."""
    folder = tmp_path / "small"
    (folder / "curves").mkdir(parents=True)
    rows = ["specimen,file,strain_rate_per_s,length_mm,area_mm2"]
    for k in range(4):
        rec = single_ramp_record(MODEL, rate_per_s=0.01, seed=k, sample_hz=100,
                                 failure_strain=0.17 + 0.01 * k,
                                 area_mm2=0.005, length_mm=5.0, noise_N=0.00002)
        pd.DataFrame({"time_s": rec.time_s, "elongation_mm": rec.elongation_mm,
                      "force_N": rec.force_N}).to_csv(folder / f"curves/M{k}.csv", index=False)
        rows.append(f"M{k},curves/M{k}.csv,0.01,5,0.005")
        peak = float(np.max(rec.force_N))
        assert 0.02 < peak < 0.2  # sub-newton by construction
    (folder / "s.csv").write_text("\n".join(rows) + "\n")
    out = tmp_path / "out"
    code, stdout, err = run_cli("analyze", str(folder / "s.csv"), "--out", str(out),
                                "--no-xlsx")
    assert code == 0, err
    props = pd.read_csv(out / "properties.csv")
    html = (out / "report.html").read_text()
    for v in props["failure_force_N"]:
        assert significant(float(v)) in html
    assert "0.0 N" not in html
    # Table 2 on the terminal: the failure force's mean with two significant digits at
    # least (read back within 5 % of the mean of properties.csv, never "0.0")
    mean = float(props["failure_force_N"].mean())
    block = stdout[stdout.index("Failure force (N)"):]
    shown = re.search(r"mean ± SEM\s+([0-9.]+) ±", block)
    assert shown is not None
    assert float(shown.group(1)) == pytest.approx(mean, rel=0.05)
    code, _, err = run_cli("review", str(folder / "s.csv"), "--out", str(tmp_path / "rv"))
    page = (tmp_path / "rv" / "review.html").read_text()
    assert "toFixed(1)} N" not in page and "sig(ff)" in page


# --- a negative Prony weight ---------------------------------------------------------------

def _hold_record(c1: float, c2: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """SYNTHETIC: 1 s ramp to 3 mm, then y = 1 - c1 - c2 + c1 e^(-t/2) + c2 e^(-t/50)."""
    t_r = np.linspace(0, 1, 101)
    t_h = np.linspace(0, 300, 30001)[1:]
    y = 1 - c1 - c2 + c1 * np.exp(-t_h / 2) + c2 * np.exp(-t_h / 50)
    return (np.concatenate([t_r, 1 + t_h]), np.concatenate([3 * t_r, np.full(t_h.size, 3.0)]),
            np.concatenate([100 * t_r, 100 * y]))


def test_a_negative_prony_weight_is_a_problem_finding():
    v, notes = relaxation_properties(*_hold_record(0.7, -0.3))
    assert v["g2"] < 0  # the hold was built with c2 = -0.3 (a force that recovers)
    (neg,) = [n for n in notes if "negative" in n]
    assert f"g2 = {v['g2']:.3g}" in neg
    f = classify(neg, ("R1",))
    assert (f.kind, f.severity) == ("prony-negative-weight", "problem")
    # a relaxing material's weights: no such note
    v, notes = relaxation_properties(*_hold_record(0.3, 0.2))
    assert v["g1"] > 0 and v["g2"] > 0 and not any("negative" in n for n in notes)


# --- figures per protocol, legends inside ---------------------------------------------------

def mixed_study(folder: Path) -> Path:
    """SYNTHETIC: 3 ramp-hold, 2 load-unload, 3 ramps to failure; long group names."""
    folder.mkdir(parents=True)
    rows = ["specimen,file,strain_rate_per_s,length_mm,area_mm2,group"]

    def put(name, t, x, F, group):
        pd.DataFrame({"time_s": t, "elongation_mm": x, "force_N": F}).to_csv(
            folder / f"{name}.csv", index=False)
        rows.append(f"{name},{name}.csv,0.01,20,10,{group}")

    for k in range(3):
        t, x, F = ramp_hold(seed=k)
        put(f"RH{k}", t, x, F * (1 + 0.1 * k), "stress relaxation after 6 % strain and "
            "300 s hold in phosphate-buffered saline at 37 °C")
    t1, x1, F1 = load_unload()
    for k in range(2):
        put(f"LU{k}", t1, x1, F1 * (1 + 0.2 * k), "load-unload preconditioning cycle "
            "of the contralateral knee")
    for k in range(3):
        r = single_ramp_record(MODEL, rate_per_s=0.01, seed=k, sample_hz=50, area_mm2=10,
                               length_mm=20)
        put(f"F{k}", r.time_s, r.elongation_mm, r.force_N, "failure")
    (folder / "s.csv").write_text("\n".join(rows) + "\n")
    return folder / "s.csv"


def _legends_inside(monkeypatch) -> list[str]:
    """Patch the PNG renderer: after each figure is drawn, every legend's and title's
    bounding box is checked against the figure's; returns the list of those outside."""
    from ligfit.output.figures import render, specimen

    bad: list[str] = []
    original = render.png_bytes

    def checked(fig, dpi):
        data = original(fig, dpi)
        r = fig.canvas.get_renderer()
        box = fig.bbox
        for ax in fig.axes:
            items = [ax.get_legend(), ax.title, ax._left_title, ax._right_title]
            for it in items:
                if it is None or not it.get_visible() or (hasattr(it, "get_text")
                                                          and not it.get_text()):
                    continue
                e = it.get_window_extent(r)
                if e.x0 < box.x0 - 1 or e.x1 > box.x1 + 1 or e.y0 < box.y0 - 1 \
                        or e.y1 > box.y1 + 1:
                    bad.append(f"{fig.get_label() or ax.get_ylabel()}: {type(it).__name__} "
                               f"{e.x0:.0f}..{e.x1:.0f} of {box.x1:.0f}")
        return data

    monkeypatch.setattr(render, "png_bytes", checked)
    monkeypatch.setattr(specimen, "png_bytes", checked)
    return bad


def test_every_legend_lies_inside_its_figure_on_the_demo(demo_analysis, monkeypatch):
    from ligfit.output.figures import analysis_figures

    bad = _legends_inside(monkeypatch)
    figs = analysis_figures(demo_analysis)
    assert len(figs) > 20
    assert bad == []


@pytest.fixture(scope="module")
def mixed(tmp_path_factory):
    base = tmp_path_factory.mktemp("mixed")
    sheet = mixed_study(base / "study")
    from ligfit.pipeline import run

    return run(ligfit.load_study(sheet), compare=False)


def test_every_legend_lies_inside_its_figure_on_a_long_label_study(mixed, monkeypatch):
    from ligfit.output.figures import analysis_figures

    bad = _legends_inside(monkeypatch)
    analysis_figures(mixed)
    assert bad == []


def test_curves_figure_draws_each_protocol_as_it_was_run(mixed):
    from ligfit.output.figures import pyplot
    from ligfit.output.figures.plots import curve_panels, plot_curves

    kept = mixed.included
    assert curve_panels(kept) == ["loading", "relaxation", "loops"]
    plt = pyplot()
    fig, axes = plt.subplots(1, 3)
    for ax, p in zip(axes, ("loading", "relaxation", "loops"), strict=True):
        plot_curves(kept, mixed.included_analyses, ax=ax, panel=p)
    load, relax, loops = axes
    # failure markers only on the three failure records
    marks = [ln for ln in load.lines if ln.get_marker() == "v"]
    assert len(marks) == 3
    # relaxation: log time, F/F_peak from 1 down; the Prony fit within 1 % of the record
    assert relax.get_xscale() == "log"
    data = [ln for ln in relax.lines if ln.get_linestyle() == "-"]
    fits = [ln for ln in relax.lines if ln.get_linestyle() == "--"]
    assert len(data) == len(fits) == 3
    for d, f in zip(data, fits, strict=True):
        y, yf = d.get_ydata(), f.get_ydata()
        # (the peak is the ramp's local fit, the first sample after it carries noise)
        assert y.max() <= 1.01 and np.max(np.abs(y - yf)) < 0.01
    # loops: each load-unload cycle filled; its area is the hysteresis energy of cycles.csv
    polys = loops.patches
    assert len(polys) == 2
    for poly, sid in zip(polys, ("LU0", "LU1"), strict=True):
        xy = poly.get_xy()
        area = 0.5 * abs(np.dot(xy[:, 0], np.roll(xy[:, 1], 1))
                         - np.dot(xy[:, 1], np.roll(xy[:, 0], 1)))
        # closed form of the cycle (test_protocols): hysteresis = c xm³ / 3, scaled
        scale = 1.0 + 0.2 * int(sid[-1])
        assert area == pytest.approx(scale * C * XM ** 3 / 3, rel=0.01)
    plt.close(fig)


# --- every sentence has a rule ---------------------------------------------------------------

CORPUS = Path(__file__).parent / "corpus"


def test_every_sentence_on_real_records_has_a_rule(tmp_path, mixed):
    """The licensed corpus records (tests/corpus: elastomers, PCL, a cyclic Bluehill export,
    brain tissue, rubber tables) and the SYNTHETIC protocol study: each finding has its
    kind from RULES (an unknown sentence would stand as a 'problem' of its own kind)."""
    from ligfit.core.findings import RULES
    from ligfit.pipeline import run_findings
    from ligfit.properties.table import analyze_study

    files = [*sorted((CORPUS / "srmd_elastomers_DbCL").glob("*.csv")),
             *sorted((CORPUS / "mts_pcl_bulk_MIT").glob("test_run_*.txt")),
             CORPUS / "bluehill_cyclic_CC0" / "Specimen_RawData_6.csv",
             *sorted((CORPUS / "brain_digitized_MIT").glob("brain_*.csv")),
             *sorted((CORPUS / "rubber_tables_MIT").glob("*.csv"))]
    assert len(files) == 21
    rows = ["specimen,file,strain_rate_per_s,length_mm,area_mm2"]
    rows += [f"{p.stem},{p},0.01,30,10" for p in files]
    (tmp_path / "s.csv").write_text("\n".join(rows) + "\n")
    st = ligfit.load_study(tmp_path / "s.csv")
    found = list(run_findings(st, analyze_study(st, progress=False)))
    found += list(mixed.findings)
    known = {r.kind for r in RULES}
    assert {f.kind for f in found} - known == set(), [f.message for f in found
                                                      if f.kind not in known]
    # the corpus's sub-failure records: a note and an info, not a wall of problems
    kinds = {f.kind: f.severity for f in found}
    assert kinds["subfailure-stiffness"] == "note" and kinds["not-failure-test"] == "info"


# --- default prediction rates ------------------------------------------------------------------

def test_default_prediction_rates_within_a_factor_1_5_are_one():
    from ligfit.predict.prediction import default_prediction_rates

    # a one-rate study whose measured rates scatter by up to 12 %: one rate (their geometric
    # mean, 3 significant digits) and the decade above, not 7 near-identical curves + 7 mids
    one = [0.01, 0.0102, 0.0098, 0.0105, 0.011, 0.0099, 0.0101]
    g = float(np.exp(np.mean(np.log(one))))  # 0.010204...
    assert default_prediction_rates(one) == (round(g, 4), round(10 * g, 3))
    # the study with rate typos: three rates, two midpoints, the decade above
    got = default_prediction_rates(RATES)
    assert len(got) == 6
    assert all(b / a >= 1.5 for a, b in zip(got[:-1], got[1:], strict=False))
    assert got[0] == pytest.approx((0.003 * 0.0031 * 0.003 * 0.0032) ** 0.25, rel=2e-3)
    # rates a factor 2 apart: both kept, no midpoint closer than 1.5 to either
    assert default_prediction_rates([0.01, 0.02]) == (0.01, 0.02, 0.2)


def test_curves_legends_name_what_each_panel_draws(mixed):
    """Each panel's legend: the groups it draws (in their line colour) and its extra keys,
    nothing of the other panels (the relaxation group is not in the ramps' legend)."""
    from matplotlib.colors import to_hex

    from ligfit.output.figures import pyplot
    from ligfit.output.figures.plots import plot_curves

    kept = mixed.included
    plt = pyplot()
    fig, axes = plt.subplots(1, 3)
    expected = {"loading": ["failure"],
                "relaxation": ["stress relaxation after…", "Prony fit (2 terms)"],
                "loops": ["load-unload preconditio…", "hysteresis"]}
    for ax, (panel, labels) in zip(axes, expected.items(), strict=True):
        plot_curves(kept, mixed.included_analyses, ax=ax, panel=panel)
        legend = ax.get_legend()
        texts = [t.get_text() for t in legend.get_texts()]
        assert [t.replace("...", "…") for t in texts] == labels, panel
        drawn = {to_hex(ln.get_color()) for ln in ax.lines if ln.get_linestyle() == "-"}
        key = legend.legend_handles[0]
        assert to_hex(key.get_color()) in drawn, panel  # the group's key is a drawn colour
    plt.close(fig)


def test_a_relaxation_qa_figure_has_its_hold_over_log_time(mixed):
    from ligfit.output.figures import plot_specimen, pyplot

    by_id = {sp.id: (sp, a) for sp, a in zip(mixed.study.specimens, mixed.analyses,
                                              strict=True)}
    ax = plot_specimen(*by_id["RH0"])
    (ins,) = ax.child_axes
    assert ins.get_xscale() == "log" and ins.get_gid() == "relaxation_inset"
    data, fit = ins.lines
    assert np.max(np.abs(data.get_ydata() - fit.get_ydata())) < 0.01
    pyplot().close(ax.figure)
    ax = plot_specimen(*by_id["F0"])
    assert ax.child_axes == []  # a ramp to failure: no inset
    pyplot().close(ax.figure)
