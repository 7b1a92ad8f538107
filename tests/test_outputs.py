"""Outputs a lab can rely on: escaped report, whole output sets, permissions, reproducible
bytes, the results workbook, complete CLI help and a one-way module graph."""

from __future__ import annotations

import argparse
import ast
import json
import os
import re
import stat
import subprocess
import sys
import textwrap
import time
from html.parser import HTMLParser
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from ligfit.cli import build_parser, main
from ligfit.datasets import demo_study_path
from ligfit.output.folder import MANIFEST
from ligfit.output.write import write_set

from .conftest import ROOT, run_cli

SRC = ROOT / "src" / "ligfit"
PAYLOADS = ["<script>alert(1)</script>", '"><img src=x onerror=alert(2)>', "</style><b>x"]


# ----------------------------------------------------------------------------- escaping

class _Elements(HTMLParser):
    def __init__(self) -> None:
        super().__init__()
        self.tags: list[tuple[str, dict[str, str | None]]] = []
        self.text: list[str] = []
        self.style: list[str] = []
        self._in_style = False

    def handle_starttag(self, tag, attrs):
        self.tags.append((tag, dict(attrs)))
        self._in_style = tag == "style"

    def handle_endtag(self, tag):
        if tag == "style":
            self._in_style = False

    def handle_data(self, data):
        (self.style if self._in_style else self.text).append(data)


def _payload_study(tmp_path: Path) -> Path:
    """A SYNTHETIC study (6 bundled demo curves) whose every user string is a payload."""
    demo = demo_study_path().parent
    rows = []
    for i in range(6):
        g = PAYLOADS[i % 3]
        rows.append({"specimen": f"S{i + 1}{PAYLOADS[i % 3]}",
                     "file": str(demo / "curves" / f"S{[1, 7, 13, 2, 8, 14][i]}.csv"),
                     "strain_rate_per_s": [0.003, 0.03, 0.3][i % 3], "length_mm": 30,
                     "area_mm2": 60, "group": g, "rupture_site": PAYLOADS[(i + 1) % 3],
                     PAYLOADS[0]: PAYLOADS[1], PAYLOADS[1]: PAYLOADS[2]})
    pd.DataFrame(rows).to_csv(tmp_path / "sheet.csv", index=False)
    (tmp_path / "study.toml").write_text(textwrap.dedent(f"""\
        [study]
        sheet = "sheet.csv"
        name = '{PAYLOADS[0]} {PAYLOADS[1]}'
        tissue = '{PAYLOADS[2]}'
        synthetic = true
        [report]
        figures = ["svg", "png"]
        """))
    return tmp_path / "study.toml"


@pytest.mark.slow
def test_report_has_no_element_or_attribute_a_payload_created(tmp_path):
    import warnings

    from ligfit.output.write import analysis_files
    from ligfit.pipeline import run

    out = run(_payload_study(tmp_path), compare=False)
    with warnings.catch_warnings():  # long labels must not collapse a figure's layout
        warnings.simplefilter("error")
        files = analysis_files(out)
    html = files["report.html"].decode()
    p = _Elements()
    p.feed(html)
    tags = [t for t, _ in p.tags]
    assert tags.count("script") == 1 and tags.count("style") == 1  # ligfit's own only
    for tag, attrs in p.tags:
        assert not any(k.startswith("on") for k in attrs), (tag, attrs)
        if tag == "img":
            assert attrs["src"].startswith("data:image/png;base64,"), attrs
    css = (SRC / "output" / "templates" / "report.css").read_text()
    assert "".join(p.style) == css  # no payload closed the style early
    text = "".join(p.text)
    for s in PAYLOADS:  # shown as text, not dropped
        assert s in text, s
    # SVG text stays escaped: every SVG still parses as XML
    import xml.etree.ElementTree as ET

    svgs = [name for name in files if name.endswith(".svg")]
    assert "figures/properties.svg" in svgs  # the manifest's [report] figures asked for SVG
    for name in svgs:
        ET.fromstring(files[name])
    # the bold tag of the payload '</style><b>x' is no element: it is never in the markup raw
    assert "<b>x" not in html and "<script>alert" not in html and "<img src=x" not in html


# ----------------------------------------------------------------------------- output sets

def _set(tmp: Path) -> dict[str, bytes]:
    return {n: (tmp / n).read_bytes() for n in _names(tmp)}


def _names(d: Path) -> set[str]:
    """The files of a folder, a staging folder inside it (hidden) aside."""
    return {p.relative_to(d).as_posix() for p in d.rglob("*") if p.is_file()
            and not any(part.startswith(".") for part in p.relative_to(d).parts)}


def test_stale_ligfit_file_is_removed_and_user_files_survive(tmp_path):
    out = tmp_path / "out"
    write_set({"a.csv": b"old a\n", "rupture_sites.csv": b"other study\n",
               "figures/x.png": b"png"}, out)
    (out / "notes.txt").write_text("mine")
    (out / "figures" / "mine.svg").write_text("mine too")
    (out / "empty").mkdir()
    inode = (out / "notes.txt").stat().st_ino
    write_set({"a.csv": b"new a\n", "figures/y.png": b"png2"}, out)
    assert _names(out) == {"a.csv", "figures/y.png", "notes.txt", "figures/mine.svg", MANIFEST}
    assert (out / "a.csv").read_bytes() == b"new a\n"
    assert (out / "notes.txt").read_text() == "mine"
    assert (out / "notes.txt").stat().st_ino == inode  # the same file, not a copy
    assert (out / "empty").is_dir()
    m = json.loads((out / MANIFEST).read_text())
    assert set(m["files"]) == {"a.csv", "figures/y.png", MANIFEST}
    assert {"ligfit_version", "command", "time"} <= set(m)
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]  # no staging left


def test_an_unreadable_user_folder_is_left_alone_and_the_set_written(tmp_path):
    # the set is moved in file by file: a folder of the user's is never read or copied
    out = tmp_path / "out"
    write_set({"a.csv": b"old\n"}, out)
    (out / "private").mkdir()
    (out / "private" / "x.txt").write_text("mine")
    os.chmod(out / "private", 0)
    try:
        write_set({"a.csv": b"new\n"}, out)
        assert (out / "a.csv").read_bytes() == b"new\n"
    finally:
        os.chmod(out / "private", 0o755)
    assert (out / "private" / "x.txt").read_text() == "mine"


def test_a_symlinked_output_folder_is_written_through(tmp_path):
    real = tmp_path / "real"
    real.mkdir()
    (tmp_path / "link").symlink_to(real)
    write_set({"a.csv": b"1\n"}, tmp_path / "link")
    assert (tmp_path / "link").is_symlink() and (real / "a.csv").read_bytes() == b"1\n"


def test_outputs_follow_the_umask(tmp_path):
    old = os.umask(0o022)
    try:
        write_set({"a.csv": b"1\n", "figures/b.png": b"2"}, tmp_path / "out")
    finally:
        os.umask(old)
    mode = lambda p: stat.S_IMODE(p.stat().st_mode)  # noqa: E731
    assert mode(tmp_path / "out" / "a.csv") == 0o644
    assert mode(tmp_path / "out" / "figures" / "b.png") == 0o644
    assert mode(tmp_path / "out" / "figures") == 0o755
    assert mode(tmp_path / "out") == 0o755


def test_single_file_outputs_follow_the_umask(tmp_path):
    from ligfit.io.write import atomic_write_text

    old = os.umask(0o022)
    try:
        atomic_write_text(tmp_path / "fit.json", "{}")
    finally:
        os.umask(old)
    assert stat.S_IMODE((tmp_path / "fit.json").stat().st_mode) == 0o644


def test_a_failure_while_staging_leaves_the_old_set(tmp_path, monkeypatch):
    import ligfit.output.write as w

    out = tmp_path / "out"
    write_set({"a.csv": b"old\n", "b.csv": b"old b\n"}, out)
    before = _set(out)

    def boom(*a, **k):
        raise PermissionError(13, "Permission denied", "figures")

    monkeypatch.setattr(w, "_commit", boom)
    with pytest.raises(PermissionError):
        write_set({"a.csv": b"new\n", "figures/c.png": b"x"}, out)
    assert _set(out) == before
    assert [p.name for p in tmp_path.iterdir()] == ["out"]  # staging folder removed
    assert not [p for p in out.iterdir() if p.name.startswith(".")]


_KILL = """
import os, signal, sys
sys.path.insert(0, {src!r})
import ligfit.output.write as w
where = sys.argv[1]
orig = getattr(w, where)
def killer(*a, **k):
    os.kill(os.getpid(), signal.SIGKILL)
setattr(w, where, killer)
w.write_set({{"a.csv": b"new\\n", "c.csv": b"new c\\n"}}, {out!r})
"""


@pytest.mark.parametrize(("where", "expect"), [("_commit", "old"), ("_remove_leftovers", "new")])
def test_sigkill_during_writing_leaves_the_old_or_the_new_set(tmp_path, where, expect):
    out = tmp_path / "out"
    write_set({"a.csv": b"old\n", "b.csv": b"old b\n"}, out)
    (out / "mine.txt").write_text("mine")
    old = _set(out)
    code = subprocess.run([sys.executable, "-c", _KILL.format(src=str(ROOT / "src"),
                                                              out=str(out)), where]).returncode
    assert code == -9
    got = _set(out)
    if expect == "old":
        assert got == old
    else:
        assert set(got) == {"a.csv", "c.csv", "mine.txt", MANIFEST}
        assert got["a.csv"] == b"new\n" and got["mine.txt"] == b"mine"
    # the next run clears the staging folder the killed one left (its lock is free)
    assert [p.name for p in out.iterdir() if p.name.startswith(".ligfit-staging-")] \
        or expect == "new"
    write_set({"a.csv": b"third\n"}, out)
    assert [p.name for p in tmp_path.iterdir()] == ["out"]
    assert not [p for p in out.iterdir() if p.name.startswith(".")]


def test_out_naming_a_file_fails_fast_before_reading_data(tmp_path, capsys):
    f = tmp_path / "existing.txt"
    f.write_text("keep")
    t0 = time.perf_counter()
    code = main(["analyze", str(tmp_path / "no-such-study.csv"), "--out", str(f)])
    elapsed = time.perf_counter() - t0
    err = capsys.readouterr().err
    assert code == 2 and elapsed < 1.0
    assert "is a file, not a folder" in err and "no-such-study" not in err
    assert f.read_text() == "keep"


def test_ctrl_c_says_nothing_was_written(tmp_path, monkeypatch, capsys):
    import ligfit.pipeline

    def interrupted(*a, **k):
        raise KeyboardInterrupt

    monkeypatch.setattr(ligfit.pipeline, "run", interrupted)
    code = main(["demo", "--out", str(tmp_path / "o")])
    assert code == 130
    assert "interrupted; nothing was written" in capsys.readouterr().err
    assert not (tmp_path / "o").exists()


@pytest.mark.slow
def test_two_identical_runs_are_byte_identical_and_quiet_of_warnings(demo_dir, tmp_path):
    # the second run is not --quiet: its stderr must hold no library warning either
    code, stdout, err = run_cli("demo", "--out", str(tmp_path / "again"), "--figures",
                                "png,svg,pdf")
    assert code == 0, err
    assert "Warning" not in err and "warn" not in err.lower(), err
    assert max(len(line) for line in stdout.splitlines()) <= 100
    a, b = _set(demo_dir), _set(tmp_path / "again")
    assert set(a) == set(b)
    kinds = {n.rsplit(".", 1)[-1] for n in a}
    assert {"png", "svg", "pdf", "csv", "json", "html", "xlsx", "txt"} <= kinds
    differ = sorted(n for n in a if a[n] != b[n])
    assert differ == [MANIFEST]  # records the time of the run, by design


def test_quiet_is_quiet(tmp_path):
    from .conftest import PUBLISHED

    code, out, err = run_cli("stats", str(PUBLISHED / "marieswaran2021_specimens.csv"),
                             "--group-by", "strain_rate_per_s", "--out", str(tmp_path / "s"),
                             "--no-figures", "--quiet")
    assert (code, out, err) == (0, "", "")


# ----------------------------------------------------------------------------- CSV and xlsx

def test_csv_floats_have_no_binary_noise_and_round_trip(tmp_path):
    from ligfit.io.write import csv_text

    v = np.array([0.1 + 0.8, 1 / 3, 123456.789, 2.5e-7])
    text = csv_text(pd.DataFrame({"x": v}))
    assert text.splitlines()[1] == "0.9"  # not 0.8999999999999999
    back = pd.read_csv(__import__("io").StringIO(text))["x"].to_numpy()
    np.testing.assert_allclose(back, v, rtol=5e-10)


def test_properties_file_column_is_one_rule_whatever_the_working_folder(tmp_path):
    demo = demo_study_path()
    code1, out1, _ = run_cli("properties", str(demo), "--quiet", cwd=tmp_path)
    code2, out2, _ = run_cli("properties", os.path.relpath(demo, demo.parent.parent),
                             "--quiet", cwd=demo.parent.parent)
    assert code1 == code2 == 0
    f1 = pd.read_csv(__import__("io").StringIO(out1))["file"]
    f2 = pd.read_csv(__import__("io").StringIO(out2))["file"]
    assert list(f1) == list(f2) == [f"curves/S{i}.csv" for i in range(1, 19)]


def test_results_xlsx_read_back_equals_the_csvs(demo_dir):
    import openpyxl

    x = demo_dir / "results.xlsx"
    for sheet, csv in [("properties", "properties.csv"), ("group_summary", "group_summary.csv"),
                       ("kruskal_wallis", "kruskal_wallis.csv"), ("pairwise", "pairwise.csv"),
                       ("rupture_sites", "rupture_sites.csv")]:
        got = pd.read_excel(x, sheet_name=sheet, skiprows=[1])
        want = pd.read_csv(demo_dir / csv)
        pd.testing.assert_frame_equal(got, want, check_dtype=False, obj=sheet)
    fit = pd.read_excel(x, sheet_name="fit", skiprows=[1]).set_index("parameter")
    fj = json.loads((demo_dir / "fit.json").read_text())["parameters"]
    assert set(fit.index) == set(fj)
    for name, p in fj.items():
        assert fit.loc[name, "value"] == pytest.approx(p["value"], rel=1e-9)
        assert fit.loc[name, "ci95_low"] == pytest.approx(p["ci95"][0], rel=1e-9)
        assert fit.loc[name, "unit"] == p["unit"] or (pd.isna(fit.loc[name, "unit"])
                                                     and p["unit"] == "")
    wb = openpyxl.load_workbook(x)
    ws = wb["properties"]
    header = [c.value for c in ws[1]]
    units = dict(zip(header, [c.value for c in ws[2]], strict=True))
    assert units["failure_force_N"] == "N" and units["stiffness_N_per_mm"] == "N/mm"
    assert units["strain_rate_per_s"] == "1/s" and units["failure_strain"].startswith("–")
    assert units["crosshead_mm_per_s"] == "mm/s"  # not '1/s' ('_per_s' matched first)
    assert all(wb[s].freeze_panes == "A3" for s in wb.sheetnames)


def test_no_xlsx_skips_the_workbook(tmp_path):
    from .conftest import PUBLISHED

    code, _, err = run_cli("stats", str(PUBLISHED / "marieswaran2021_specimens.csv"),
                           "--group-by", "strain_rate_per_s", "--out", str(tmp_path / "s"),
                           "--no-figures", "--no-xlsx")
    assert code == 0, err
    assert not (tmp_path / "s" / "results.xlsx").exists()
    assert (tmp_path / "s" / "group_summary.csv").exists()


# ----------------------------------------------------------------------------- CLI

def _walk(p: argparse.ArgumentParser, path: str = "ligfit"):
    for a in p._actions:
        if isinstance(a, argparse._SubParsersAction):
            for name, sp in a.choices.items():
                yield from _walk(sp, f"{path} {name}")
        yield path, p, a


def test_every_cli_argument_has_help_and_shows_its_default():
    n = 0
    for path, p, a in _walk(build_parser()):
        if isinstance(a, argparse._HelpAction):
            continue
        n += 1
        name = "/".join(a.option_strings) or a.dest
        assert a.help and len(a.help) > 10, f"{path} {name} has no help"
        if a.option_strings and a.default not in (None, False, argparse.SUPPRESS) \
                and not a.required:
            shown = p._get_formatter()._get_help_string(a)
            assert "default" in shown, f"{path} {name}: default not shown"
    assert n > 60
    h = build_parser()._subparsers._group_actions[0].choices  # type: ignore[union-attr]
    from ligfit.models import REGISTRY

    fit_help = h["fit"].format_help()
    assert all(m in " ".join(fit_help.split()) for m in REGISTRY)
    assert "0 = off" in fit_help and "TOML" in fit_help and "CSV" in fit_help
    # the manifest's value comes before the built-in default (ligfit.core.settings.layered)
    assert "default: the manifest's [fit] max_strain, else 0.3" in " ".join(fit_help.split())


@pytest.mark.parametrize("cmd", [["fit", "s.csv"], ["predict", "f.json", "--strain-rate", "1"],
                                 ["analyze", "s.csv"],
                                 ["export", "opensim", "f.json", "--strain-rate", "1",
                                  "--area-mm2", "1", "--length-mm", "1", "--out", "x.osim"]])
def test_max_strain_above_one_says_strain_is_a_fraction(cmd, capsys):
    with pytest.raises(SystemExit) as e:
        main([*cmd, "--max-strain", "30"])
    assert e.value.code == 2
    assert "strain is a fraction (0.3 = 30 %)" in capsys.readouterr().err


def test_manifest_max_strain_is_validated_the_same_way(tmp_path, capsys):
    demo = demo_study_path().parent
    (tmp_path / "s.toml").write_text(f'[study]\nsheet = "{demo / "specimens.csv"}"\n'
                                     '[fit]\nmax_strain = 30\n')
    assert main(["analyze", str(tmp_path / "s.toml"), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert "[fit]: max_strain = 30 is above 10: strain is a fraction" in err
    assert not (tmp_path / "o").exists()


def test_predict_without_geometry_says_so_and_records_it(demo_dir, tmp_path):
    out = tmp_path / "c.csv"
    code, _, err = run_cli("predict", str(demo_dir / "fit.json"), "--strain-rate", "0.1",
                           "--out", str(out))
    assert code == 0, err
    assert "--area-mm2 and --length-mm not given" in err and "reference geometry" in err
    meta = json.loads(Path(f"{out}.json").read_text())
    settings = json.loads((demo_dir / "fit.json").read_text())["settings"]
    assert meta["area_mm2"] == settings["reference_area_mm2"]
    assert meta["defaulted"] == ["--area-mm2", "--length-mm"]


def test_predict_points_zero_names_points(capsys):
    with pytest.raises(SystemExit):
        main(["predict", "f.json", "--strain-rate", "1", "--points", "0"])
    assert "argument --points: must be a whole number in [2, 1000000]" in capsys.readouterr().err


def test_predict_matches_an_independent_quadrature_of_the_model(demo_dir, tmp_path):
    """De Vita–Slaughter eq. S1 integrated numerically (scipy.quad), not with ligfit's code."""
    from math import exp, log

    from scipy.integrate import quad

    out = tmp_path / "c.csv"
    code, _, err = run_cli("predict", str(demo_dir / "fit.json"), "--strain-rate", "0.1",
                           "--area-mm2", "50", "--length-mm", "30", "--max-strain", "0.2",
                           "--out", str(out))
    assert code == 0, err
    pv = {k: v["value"] for k, v in
          json.loads((demo_dir / "fit.json").read_text())["parameters"].items()}
    a, b, K, eta = pv["alpha"], pv["beta"], pv["K_MPa"], pv["eta_MPa_s"]
    c = pd.read_csv(out)
    v = 0.1 * 30.0  # crosshead speed mm/s of a nominal 0.1 1/s on 30 mm
    for i in (40, 150, 300):
        dL = c["elongation_mm"].iloc[i]
        eps, rate = log(1 + dL / 30.0), v / (30.0 + dL)
        dens = lambda x: (b / a) * (x / a) ** (b - 1) * exp(-((x / a) ** b))  # noqa: E731
        P = quad(lambda x: (K * (eps - x) + eta * rate) * dens(x), 0.0, eps,  # noqa: B023
                 epsabs=0, epsrel=1e-12, limit=200)[0]
        assert c["force_N"].iloc[i] == pytest.approx(50.0 * P, rel=1e-7), i


# ----------------------------------------------------------------------------- other fixes

def test_console_table2_fits_100_columns_for_many_groups():
    from ligfit.output.tables import format_table2

    rows = [{"property": "failure_force_N", "group": f"group {k}", "n": 6, "mean": 1234.56,
             "sem": 123.45, "median": 1200.0, "min": 1000.25, "max": 1500.75} for k in range(5)]
    t = format_table2(pd.DataFrame(rows), pd.DataFrame([{"property": "failure_force_N",
                                                         "H": 5.8364, "df": 4, "p": 0.0541}]))
    assert max(len(line) for line in t.splitlines()) <= 100
    assert all(f"group {k}" in t for k in range(5)) and "H = 5.836, p = 0.054" in t
    assert "1234.56 ± 123.45" in t and "1200.00 (1000.25–1500.75)" in t


def test_repr_study_is_one_line_per_specimen():
    import ligfit

    st = ligfit.load_study(demo_study_path())
    lines = repr(st).splitlines()
    assert len(lines) == len(st) + 1 and "array" not in repr(st)
    assert lines[1].strip().startswith("S1:")


def test_constant_force_curve_says_the_force_never_rises(tmp_path, capsys):
    t = np.arange(0, 10, 0.01)
    pd.DataFrame({"time_s": t, "elongation_mm": 0.1 * t, "force_N": 5.0}).to_csv(
        tmp_path / "c.csv", index=False)
    (tmp_path / "s.csv").write_text("specimen,file,strain_rate_per_s,length_mm,area_mm2\n"
                                    "A,c.csv,0.003,30,40\n")
    assert main(["properties", str(tmp_path / "s.csv"), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "force never rises" in err and "sampling rate" not in err


def test_a_directory_given_as_curve_file_says_it_is_a_directory(tmp_path, capsys):
    (tmp_path / "curves").mkdir()
    (tmp_path / "s.csv").write_text("specimen,file,strain_rate_per_s,length_mm,area_mm2\n"
                                    "A,curves,0.003,30,40\n")
    assert main(["properties", str(tmp_path / "s.csv"), "--quiet"]) == 2
    assert "is a directory" in capsys.readouterr().err


def test_prediction_colours_are_readable_on_white():
    from ligfit.output.figures import sequential_colors

    def lum(c):
        f = [v / 12.92 if v <= 0.03928 else ((v + 0.055) / 1.055) ** 2.4 for v in c[:3]]
        return 0.2126 * f[0] + 0.7152 * f[1] + 0.0722 * f[2]

    assert min(1.05 / (lum(c) + 0.05) for c in sequential_colors(6)) >= 3.0  # WCAG graphics


def test_report_tables_use_human_headings_and_literature_orientation(demo_dir):
    html = (demo_dir / "report.html").read_text()
    for raw in ("held_out_nrmse_mean", "strain_rate_per_s</th>", "rmse_N</th>", "n_curves"):
        assert raw not in html, raw
    assert "held-out NRMSE, mean (–)" in html and "RMSE (N)" in html
    assert "<th>orientation</th>" in html
    # (embedded PNGs are base64: any four letters occur in them by chance)
    text = re.sub(r"data:image/png;base64,[A-Za-z0-9+/=]+", "", html)
    assert "SPEC" not in text and "ligfit docs model" in text  # a guide the install has


def test_opensim_export_writes_no_log_file(demo_dir, tmp_path):
    pytest.importorskip("opensim")
    code, _, err = run_cli("export", "opensim", str(demo_dir / "fit.json"), "--strain-rate",
                           "0.03", "--area-mm2", "40", "--length-mm", "30", "--out", "x.osim",
                           cwd=tmp_path)
    assert code == 0, err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["x.osim"]


def test_opensim_log_is_not_in_the_repository():
    assert not (ROOT / "opensim.log").exists() or "opensim.log" in (
        ROOT / ".gitignore").read_text().split()
    assert "opensim.log" in (ROOT / ".gitignore").read_text().split()


# ----------------------------------------------------------------------------- architecture

def _module_name(path: Path) -> str:
    rel = path.relative_to(SRC.parent).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _imports(path: Path, modules: set[str], type_only: bool = True) -> set[str]:
    """ligfit modules imported by a file (lazy imports too; the imports of TYPE_CHECKING
    blocks unless ``type_only`` is false)."""
    tree = ast.parse(path.read_text())
    me = _module_name(path)
    pkg = me if path.name == "__init__.py" else me.rpartition(".")[0]
    skip: set[int] = set()
    for node in ast.walk(tree):
        if not type_only and isinstance(node, ast.If) \
                and "TYPE_CHECKING" in ast.unparse(node.test):
            skip |= {id(n) for b in node.body for n in ast.walk(b)}
    out: set[str] = set()
    for node in ast.walk(tree):
        if id(node) in skip:
            continue
        if isinstance(node, ast.Import):
            out |= {a.name for a in node.names if a.name.split(".")[0] == "ligfit"}
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = pkg.split(".")
                base = base[: len(base) - (node.level - 1)]
                mod = ".".join(base + ([node.module] if node.module else []))
            else:
                mod = node.module or ""
            if mod.split(".")[0] != "ligfit":
                continue
            for a in node.names:
                sub = f"{mod}.{a.name}"
                out.add(sub if sub in modules else mod)
    return {m for m in out if m in modules and m != me}


def test_module_import_graph_is_acyclic_and_one_way():
    """No circle, type-only (TYPE_CHECKING) and function-local imports included."""
    import graphlib

    files = list(SRC.rglob("*.py"))
    modules = {_module_name(p) for p in files}
    graph = {_module_name(p): _imports(p, modules) for p in files}
    graphlib.TopologicalSorter(graph).prepare()  # raises CycleError on a cycle
    for m, deps in graph.items():
        if not m.startswith(("ligfit.output", "ligfit.cli")):
            assert not {d for d in deps if d.startswith("ligfit.output")}, m
        assert "ligfit.cli" not in deps or m == "ligfit.__main__", m
    assert "ligfit.output.report" in graph["ligfit.output.write"]
    assert not any(d.startswith("ligfit.output") for d in graph["ligfit.pipeline"])


def _local_imports(path: Path) -> set[str]:
    """Absolute names of the modules a file imports inside functions."""
    tree = ast.parse(path.read_text())
    me = _module_name(path)
    pkg = me if path.name == "__init__.py" else me.rpartition(".")[0]
    out = set()
    for fn in ast.walk(tree):
        if not isinstance(fn, ast.FunctionDef | ast.AsyncFunctionDef):
            continue
        for node in ast.walk(fn):
            if isinstance(node, ast.Import):
                out |= {a.name for a in node.names}
            elif isinstance(node, ast.ImportFrom):
                if node.level:
                    base = pkg.split(".")
                    base = base[: len(base) - (node.level - 1)]
                    out.add(".".join(base + ([node.module] if node.module else [])))
                else:
                    out.add(node.module or "")
    return out


def test_every_function_local_import_is_a_listed_lazy_import():
    from ligfit.core.lazy import LAZY_IMPORTS

    found = {_module_name(p): _local_imports(p) for p in SRC.rglob("*.py")}
    found = {m: v for m, v in found.items() if v}
    unlisted = {m: sorted(v - set(LAZY_IMPORTS.get(m, {}))) for m, v in found.items()}
    assert not {m: v for m, v in unlisted.items() if v}
    stale = {m: sorted(set(v) - found.get(m, set())) for m, v in LAZY_IMPORTS.items()}
    assert not {m: v for m, v in stale.items() if v}


def test_only_output_imports_matplotlib_and_jinja2():
    for p in SRC.rglob("*.py"):
        text = p.read_text()
        if "output" in p.relative_to(SRC).parts:
            continue
        for lib in ("matplotlib", "jinja2"):
            assert f"import {lib}" not in text and f"from {lib}" not in text, (p, lib)
