"""The bundled SYNTHETIC demo study and the full pipeline."""

from __future__ import annotations

import json
import re
import shlex
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from ligfit.datasets.demo import generate

from .conftest import PUBLISHED, ROOT

SPEC_FILES = ["properties.csv", "group_summary.csv", "kruskal_wallis.csv", "pairwise.csv",
              "fit.json", "predictions.csv", "report.html"]


def test_demo_properties_within_2_percent_of_published_for_all_18(demo_dir):
    got = pd.read_csv(demo_dir / "properties.csv")
    pub = pd.read_csv(PUBLISHED / "marieswaran2021_specimens.csv")
    assert list(got["specimen"]) == list(pub["specimen"])
    for c in ("failure_force_N", "failure_elongation_mm", "stiffness_N_per_mm",
              "energy_to_failure_Nmm"):
        err = (got[c] - pub[c]).abs() / pub[c]
        assert err.max() < 0.02, (c, err.max())


def test_demo_writes_every_spec_output_with_spec_columns(demo_dir):
    for f in SPEC_FILES:
        assert (demo_dir / f).exists(), f
    props = pd.read_csv(demo_dir / "properties.csv")
    assert {"specimen", "strain_rate_per_s", "rupture_site", "failure_force_N",
            "strain_energy_density_mJ_per_mm3"} <= set(props.columns)
    assert list(pd.read_csv(demo_dir / "group_summary.csv").columns[:8]) == [
        "property", "group", "n", "mean", "sem", "median", "min", "max"]
    assert list(pd.read_csv(demo_dir / "kruskal_wallis.csv").columns[:4]) == [
        "property", "H", "df", "p"]
    assert list(pd.read_csv(demo_dir / "pairwise.csv").columns[:6]) == [
        "property", "group_a", "group_b", "U", "p", "method"]
    pred = pd.read_csv(demo_dir / "predictions.csv")
    assert list(pred.columns[:3]) == ["strain_rate_per_s", "elongation_mm", "force_N"]
    assert {0.1, 1.0, 0.003, 0.03, 0.3} <= set(pred["strain_rate_per_s"].round(6))
    fj = json.loads((demo_dir / "fit.json").read_text())
    assert fj["model"] == "devita-slaughter"
    assert set(fj["parameters"]) == {"alpha", "beta", "K_MPa", "eta_MPa_s"}
    assert fj["parameters"]["eta_MPa_s"]["unit"] == "MPa s"
    assert (demo_dir / "figures" / "properties.svg").exists()


def test_demo_is_labelled_synthetic_everywhere(demo_dir):
    from ligfit.datasets import demo_study_path

    d = demo_study_path().parent
    assert "SYNTHETIC" in (d / "README.md").read_text()
    assert "synthetic = true" in (d / "study.toml").read_text()
    assert (pd.read_csv(d / "specimens.csv")["data"] == "SYNTHETIC").all()
    for f in (d / "curves").glob("*.csv"):
        assert f.read_text().startswith("# SYNTHETIC")
    assert "SYNTHETIC DATA" in (demo_dir / "report.html").read_text()


@pytest.mark.slow
def test_seeded_generator_reproduces_the_published_targets_not_its_bytes(tmp_path):
    # The generator solves each curve's shape with scipy.optimize.least_squares, whose
    # iterates (and so the curve's bytes and a manual linear range) differ between numpy,
    # scipy and BLAS builds: on numpy 2.4.6/scipy 1.17.1 another build put S4's manual range
    # at 5.4587–9.6312 mm against the bundled 4.7916–8.9641 mm.  The bundled demo is the
    # reference (its bytes are pinned by requirements/reproduce.txt, see the README); what
    # the generator must do on every supported version is what it promises: curves whose
    # properties, as ligfit measures them, are within 2 % of the published Tables S2/S3,
    # with the published geometry, rates, speeds and rupture sites, marked SYNTHETIC.
    from ligfit.datasets import demo_study_path
    from ligfit.io.study import load_study
    from ligfit.properties import analyze_study

    bundled = pd.read_csv(demo_study_path().parent / "specimens.csv")
    out = generate(tmp_path / "regen", PUBLISHED / "marieswaran2021_specimens.csv")
    regen = pd.read_csv(out / "specimens.csv")
    same = ["specimen", "file", "strain_rate_per_s", "length_mm", "area_mm2", "rupture_site",
            "crosshead_mm_per_s", "data"]
    pd.testing.assert_frame_equal(regen[same], bundled[same])
    # the same specimens need an operator-chosen linear region (the family has no curve
    # whose force-band slope is the published stiffness for them; README)
    assert list(regen["linear_start_mm"].notna()) == list(bundled["linear_start_mm"].notna())
    for f in (out / "curves").glob("*.csv"):
        assert f.read_text().startswith("# SYNTHETIC")
    got = analyze_study(load_study(out / "study.toml"))
    pub = pd.read_csv(PUBLISHED / "marieswaran2021_specimens.csv")
    for c in ("failure_force_N", "failure_elongation_mm", "stiffness_N_per_mm",
              "energy_to_failure_Nmm"):
        measured = np.array([getattr(a, c) for a in got])
        err = np.abs(measured - pub[c].to_numpy()) / pub[c].to_numpy()
        assert err.max() < 0.02, (c, err.max())


def test_demo_curves_have_the_documented_sampling_and_speeds():
    from ligfit.datasets import demo_study_path

    d = demo_study_path().parent
    sheet = pd.read_csv(d / "specimens.csv")
    for r in sheet.itertuples():
        c = pd.read_csv(d / r.file, comment="#")
        assert np.allclose(np.diff(c["time_s"]), 0.01, atol=1e-6)  # 100 Hz
        v = np.polyfit(c["time_s"], c["elongation_mm"], 1)[0]
        assert v == pytest.approx({0.003: 0.083, 0.03: 0.83, 0.3: 8.33}[r.strain_rate_per_s],
                                  rel=1e-3)


def readme_commands() -> list[str]:
    text = (ROOT / "README.md").read_text()
    block = re.search(r"<!-- setup -->\s*```(?:bash|sh)?\n(.*?)```", text, re.S)
    assert block, "README must hold the set-up block"
    return [ln.strip() for ln in block.group(1).splitlines() if ln.strip()
            and not ln.startswith("#")]


def test_readme_has_exactly_two_setup_commands_and_ci_runs_the_test_one():
    cmds = readme_commands()
    assert len(cmds) == 2
    install, tests = cmds
    assert "pip install" in install and "ligfit demo" in install
    ci = (ROOT / ".ci" / "run").read_text()
    assert tests in ci  # CI runs exactly the README's test command


@pytest.mark.slow
def test_readme_demo_command_runs_as_written(tmp_path):
    install = readme_commands()[0]
    # the install half needs the network-free local checkout: run what follows it
    demo = install.split("&&", 1)[1].strip()
    argv = shlex.split(demo)
    assert argv[0] == "ligfit"
    p = subprocess.run([sys.executable, "-m", "ligfit", *argv[1:]], cwd=tmp_path,
                       capture_output=True, text=True, timeout=600)
    assert p.returncode == 0, p.stderr
    out = tmp_path / argv[argv.index("--out") + 1] if "--out" in argv else tmp_path / "ligfit-demo"
    assert (out / "report.html").exists()
    assert "SYNTHETIC" in p.stderr and "wrote" in p.stderr
    assert Path(out).is_dir()


def test_single_group_study_gets_descriptives_and_no_between_group_tests(tmp_path):
    from .conftest import FIXTURES, run_cli

    (tmp_path / "s.csv").write_text(
        "specimen,file,strain_rate_per_s,length_mm,area_mm2,rupture_site\n"
        f"A,{FIXTURES / 'mts_793_mpt.txt'},0.01,10,20,MS\n"
        f"B,{FIXTURES / 'zwick_testxpert_cp1252.txt'},0.01,10,20,TI\n")
    code, _, err = run_cli("analyze", str(tmp_path / "s.csv"), "--out", str(tmp_path / "o"),
                           "--quiet")
    assert code == 0, err
    s = pd.read_csv(tmp_path / "o" / "group_summary.csv")
    assert (s["n"] == 2).all() and len(s) == 8
    assert pd.read_csv(tmp_path / "o" / "kruskal_wallis.csv").empty
    assert (tmp_path / "o" / "report.html").exists()


def test_worked_example_states_the_file_count_the_demo_writes(demo_dir):
    # the worked example's console excerpt (moved from the README to the getting-started
    # page of the docs, issue 40) is what a user compares their run with
    text = (ROOT / "docs" / "getting-started.md").read_text()
    said = re.search(r"wrote (\d+) files to", text)
    assert said, "the worked example must show the 'wrote N files' line"
    written = sum(1 for f in demo_dir.rglob("*") if f.is_file())
    # demo_dir is written with --figures png,svg,pdf: count what the README's command writes
    extra = sum(1 for f in demo_dir.rglob("*") if f.suffix in (".svg", ".pdf"))
    assert int(said.group(1)) == written - extra
