"""Hostile and faulty situations on the way out (issue 30, part A): the output folder is
ligfit's only where its manifest says so, and user text cannot become a spreadsheet formula,
a terminal control sequence or mathtext.

Every study here is SYNTHETIC (the bundled demo curves, or tables typed in the test).
"""

from __future__ import annotations

import fcntl
import io
import json
import os
import stat
import subprocess
import sys
import time
from pathlib import Path

import openpyxl
import pandas as pd
import pytest

from ligfit.cli import main
from ligfit.core.errors import LigfitError
from ligfit.core.neutral import csv_unprefixed, terminal_text
from ligfit.datasets import demo_study_path
from ligfit.output.folder import MANIFEST
from ligfit.output.write import write_set

from .test_study_manifest import _known_fit

DEMO_CURVES = demo_study_path().parent / "curves"
#: Text cells an attacker (or a careless spreadsheet) puts into a sheet (OWASP CSV injection).
HOSTILE = ["=cmd|' /C calc'!A0", '=HYPERLINK("http://x","y")', "+1+cmd", "-2+3", "@SUM(A1)",
           "\tTAB", "\rCR", "'quoted", "#N/A"]


def _sheet(folder: Path, name: str = "sheet.csv", n: int = 3) -> Path:
    """A SYNTHETIC sheet of ``n`` bundled demo curves (absolute paths)."""
    folder.mkdir(parents=True, exist_ok=True)
    rows = [{"specimen": f"S{i + 1}", "file": str(DEMO_CURVES / f"S{[1, 7, 13][i % 3]}.csv"),
             "strain_rate_per_s": [0.003, 0.03, 0.3][i % 3], "length_mm": 30, "area_mm2": 60}
            for i in range(n)]
    pd.DataFrame(rows).to_csv(folder / name, index=False)
    return folder / name


def _err(capsys: pytest.CaptureFixture[str]) -> str:
    return capsys.readouterr().err


# ------------------------------------------------------------------- the output folder

def test_out_root_is_refused_before_the_study_is_read(tmp_path, capsys):
    code = main(["analyze", str(tmp_path / "no-such-sheet.csv"), "--out", "/"])
    err = _err(capsys)
    assert code == 2 and "root folder" in err and "no-such-sheet" not in err


def test_out_home_or_a_folder_holding_it_is_refused(tmp_path, monkeypatch, capsys):
    home = tmp_path / "home"
    home.mkdir()
    monkeypatch.setenv("HOME", str(home))
    for out in (home, tmp_path):
        code = main(["stats", str(tmp_path / "home" / "t" / "no-table.csv"), "--group-by",
                     "g", "--out", str(out)])
        err = _err(capsys)
        assert code == 2 and "home" in err and "no-table" not in err, err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["home"]  # nothing written


def test_out_the_study_folder_is_refused_and_a_sheet_named_properties_csv_kept(tmp_path,
                                                                               capsys):
    study = tmp_path / "study"
    sheet = _sheet(study, "properties.csv")  # the sheet has the name of an output
    before = sheet.read_bytes()
    inode = study.stat().st_ino
    code = main(["analyze", str(sheet), "--out", str(study), "--quiet"])
    err = _err(capsys)
    assert code == 2 and "folder of the input" in err, err
    assert sheet.read_bytes() == before and study.stat().st_ino == inode
    assert sorted(p.name for p in study.iterdir()) == ["properties.csv"]


def test_out_the_folder_of_the_curves_is_refused(tmp_path, capsys):
    curves = tmp_path / "curves"
    curves.mkdir()
    for k in (1, 7, 13):
        (curves / f"S{k}.csv").write_bytes((DEMO_CURVES / f"S{k}.csv").read_bytes())
    sheet = _sheet(tmp_path / "sheets")
    df = pd.read_csv(sheet)
    df["file"] = [str(curves / Path(f).name) for f in df["file"]]
    df.to_csv(sheet, index=False)
    code = main(["analyze", str(sheet), "--out", str(curves), "--quiet"])
    assert code == 2 and "folder of the input" in _err(capsys)
    assert sorted(p.name for p in curves.iterdir()) == ["S1.csv", "S13.csv", "S7.csv"]


def test_a_write_protected_out_is_refused_and_left_as_it_was(tmp_path, capsys):
    out = tmp_path / "out"
    write_set({"group_summary.csv": b"old\n"}, out)
    os.chmod(out / "group_summary.csv", 0o444)
    os.chmod(out, 0o555)
    try:
        code = main(["stats", str(tmp_path / "t.csv"), "--group-by", "g", "--out", str(out)])
        err = _err(capsys)
        assert code == 2 and "write-protected" in err and "t.csv" not in err, err
        assert (out / "group_summary.csv").read_bytes() == b"old\n"
        assert stat.S_IMODE(out.stat().st_mode) == 0o555
    finally:
        os.chmod(out, 0o755)
    # a write-protected file of the set in a writable folder: refused too, named
    with pytest.raises(LigfitError, match="group_summary.csv is write-protected"):
        write_set({"group_summary.csv": b"new\n"}, out)
    assert (out / "group_summary.csv").read_bytes() == b"old\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]  # no orphaned staging


def test_users_files_with_ligfits_names_are_refused_unless_force(tmp_path, capsys):
    out = tmp_path / "out"
    out.mkdir()
    (out / "fit.json").write_text("my own fit")
    (out / "report.html").write_text("my own report")
    (out / "notes.txt").write_text("mine")
    code = main(["analyze", str(tmp_path / "no-sheet.csv"), "--out", str(out)])
    err = _err(capsys)
    assert code == 2 and "fit.json, report.html" in err and "--force" in err, err
    assert "no-sheet" not in err  # refused before the study is read
    assert (out / "fit.json").read_text() == "my own fit"
    with pytest.raises(LigfitError, match="fit.json"):
        write_set({"fit.json": b"{}\n"}, out)
    assert (out / "fit.json").read_text() == "my own fit"
    write_set({"fit.json": b"{}\n"}, out, force=True)  # --force replaces it
    assert (out / "fit.json").read_bytes() == b"{}\n"
    assert (out / "report.html").read_text() == "my own report"  # not in this set: kept
    assert (out / "notes.txt").read_text() == "mine"
    # a figure of the user's with the name of one of the set's: refused when the set is known
    (out / "figures").mkdir()
    (out / "figures" / "failure_force_N.png").write_bytes(b"mine")
    with pytest.raises(LigfitError, match="figures/failure_force_N.png"):
        write_set({"fit.json": b"{}\n", "figures/failure_force_N.png": b"png"}, out)
    assert (out / "figures" / "failure_force_N.png").read_bytes() == b"mine"


def test_the_folder_itself_is_kept_inode_mode_and_working_directory(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    os.chmod(out, 0o750)
    inode = out.stat().st_ino
    (out / "notes.txt").write_text("mine")
    write_set({"a.csv": b"1\n", "figures/x.png": b"x"}, out)
    assert out.stat().st_ino == inode and stat.S_IMODE(out.stat().st_mode) == 0o750
    write_set({"a.csv": b"2\n"}, out)
    assert out.stat().st_ino == inode and stat.S_IMODE(out.stat().st_mode) == 0o750
    assert (out / "a.csv").read_bytes() == b"2\n" and not (out / "figures").exists()
    assert (out / "notes.txt").read_text() == "mine"
    # a process working in the folder keeps it: its working directory is still the folder
    # at that path, not a removed one
    cwd = subprocess.Popen(["sleep", "5"], cwd=out)
    try:
        write_set({"a.csv": b"3\n"}, out)
        assert os.readlink(f"/proc/{cwd.pid}/cwd") == str(out.resolve())
        assert os.stat(f"/proc/{cwd.pid}/cwd").st_ino == out.stat().st_ino == inode
    finally:
        cwd.kill()
        cwd.wait()


def test_a_mathtext_group_label_is_drawn_as_written(tmp_path, capsys):
    table = tmp_path / "t.csv"
    pd.DataFrame({"group": ["$\\bar{$"] * 2 + ["b$x$"] * 2,
                  "failure_force_N": [1.0, 2.0, 3.0, 4.0]}).to_csv(table, index=False)
    code = main(["stats", str(table), "--group-by", "group", "--out", str(tmp_path / "o"),
                 "--no-xlsx", "--quiet", "--figures", "svg"])
    assert code == 0, _err(capsys)
    svg = (tmp_path / "o" / "figures" / "failure_force_N.svg").read_text()
    assert "$\\bar{$" in svg and "b$x$" in svg  # the labels as text, not typeset


def test_stale_staging_of_killed_runs_is_removed_and_live_or_foreign_kept(tmp_path):
    out = tmp_path / "out"
    write_set({"a.csv": b"1\n"}, out)
    past = time.time() - 60

    def staging(where: Path, name: str, lock: bool = True) -> Path:
        p = where / name
        p.mkdir()
        (p / "a.csv").write_bytes(b"half")
        if lock:
            (p / ".lock").touch()
        os.utime(p, (past, past))
        return p

    killed = staging(out, ".ligfit-staging-killed")  # its lock: nobody holds it
    legacy = staging(tmp_path, ".out.ligfit-staging-old", lock=False)  # an earlier version's
    live = staging(out, ".ligfit-staging-live")
    fd = os.open(live / ".lock", os.O_RDWR)
    fcntl.flock(fd, fcntl.LOCK_EX)  # a run still writing
    other = staging(out, ".ligfit-staging-other")
    if os.geteuid() == 0:
        os.chown(other, 65534, 65534)  # another user's
    else:  # only root can give a folder away: stand in with a live lock
        fd_other = os.open(other / ".lock", os.O_RDWR)
        fcntl.flock(fd_other, fcntl.LOCK_EX)
    newer = staging(out, ".ligfit-staging-newer")
    os.utime(newer, (time.time() + 60,) * 2)  # began after this run
    try:
        write_set({"a.csv": b"2\n"}, out)
    finally:
        os.close(fd)
        if os.geteuid() != 0:
            os.close(fd_other)
    assert not killed.exists() and not legacy.exists()
    assert live.exists() and other.exists() and newer.exists()
    assert (out / "a.csv").read_bytes() == b"2\n"


def _can_mount(where: Path) -> bool:
    try:
        r = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=1m", "ligfit-test", str(where)],
                           capture_output=True, timeout=10)
    except (OSError, subprocess.SubprocessError):
        return False
    return r.returncode == 0


def test_an_out_holding_a_mount_point_is_refused(tmp_path, capsys):
    out = tmp_path / "out"
    write_set({"group_summary.csv": b"old\n"}, out)
    mnt = out / "disk"
    mnt.mkdir()
    if not _can_mount(mnt):
        pytest.skip("cannot mount a tmpfs here")
    try:
        (mnt / "data.bin").write_bytes(b"precious")
        code = main(["stats", str(tmp_path / "t.csv"), "--group-by", "g", "--out", str(out)])
        err = _err(capsys)
        assert code == 2 and "mount point" in err and str(mnt) in err, err
        with pytest.raises(LigfitError, match="mount point"):
            write_set({"group_summary.csv": b"new\n"}, out)
        assert (mnt / "data.bin").read_bytes() == b"precious"
        assert (out / "group_summary.csv").read_bytes() == b"old\n"
    finally:
        subprocess.run(["umount", str(mnt)], check=False)


def test_predict_sidecar_never_replaces_the_input_fit(tmp_path, capsys, monkeypatch):
    _, fj = _known_fit(tmp_path)
    before = fj.read_bytes()
    monkeypatch.chdir(tmp_path)
    code = main(["predict", "fit.json", "--strain-rate", "0.1", "--out", "fit"])
    err = _err(capsys)
    assert code == 2 and "fit.json" in err and "input" in err, err
    assert fj.read_bytes() == before and not (tmp_path / "fit").exists()


def test_opensim_temporary_file_follows_no_link_and_removes_no_user_file(tmp_path, capsys):
    pytest.importorskip("opensim")
    _, fj = _known_fit(tmp_path)
    victim = tmp_path / "victim.txt"
    victim.write_text("precious")
    link = tmp_path / ".knee.osim.tmp"
    link.symlink_to(victim)
    args = ["export", "opensim", str(fj), "--strain-rate", "0.1", "--area-mm2", "60",
            "--length-mm", "30", "--quiet", "--no-blankevoort"]
    assert main([*args, "--out", str(tmp_path / "knee.osim")]) == 0, _err(capsys)
    assert victim.read_text() == "precious" and link.is_symlink()
    assert "<OpenSimDocument" in (tmp_path / "knee.osim").read_text()
    mine = tmp_path / ".hip.osim.tmp"
    mine.write_text("my file")
    assert main([*args, "--out", str(tmp_path / "hip.osim")]) == 0, _err(capsys)
    assert mine.read_text() == "my file"


# --------------------------------------------------------------- neutralised user text

def test_csv_prefixes_formula_text_only_and_reads_back_to_the_input():
    from ligfit.io.write import csv_text

    df = pd.DataFrame({"specimen": [*HOSTILE, "-5", "+1.5", "-1e-3", "plain"],
                       "value_N": [-1.0] * (len(HOSTILE) + 4)})
    text = csv_text(df)
    raw = pd.read_csv(io.StringIO(text), dtype=str, keep_default_na=False)
    # the rule (docs/guide/outputs): a text cell that begins with = + - @ TAB CR or ' and is not a
    # number gets one apostrophe; numbers (negative ones too) stay as they are
    for cell, orig in zip(raw["specimen"], df["specimen"], strict=True):
        starts = orig[:1] in ("=", "+", "-", "@", "\t", "\r", "'")
        try:
            float(orig)
            number = True
        except ValueError:
            number = False
        assert cell == ("'" + orig if starts and not number else orig)
    assert list(raw["value_N"]) == ["-1"] * len(df)  # a number column is never prefixed
    assert [csv_unprefixed(c) for c in raw["specimen"]] == list(df["specimen"])


def test_results_xlsx_holds_user_text_as_text_and_illegal_characters_escaped():
    from ligfit.output.workbook import workbook_bytes

    texts = [*HOSTILE, "vt\x0bbel\x07esc\x1b", "-5"]
    df = pd.DataFrame({"specimen": texts, "=HYPERLINK(\"x\")": texts,
                       "failure_force_N": range(len(texts))})
    wb = openpyxl.load_workbook(io.BytesIO(workbook_bytes({"properties": df})))
    ws = wb["properties"]
    assert not [c.coordinate for row in ws.iter_rows() for c in row if c.data_type == "f"]
    assert ws["B1"].value == '=HYPERLINK("x")' and ws["B1"].data_type == "s"
    got = [ws.cell(r, 1).value for r in range(3, 3 + len(texts))]
    # XML reads a carriage return as a line feed (XML 1.0, 2.11 end-of-line handling)
    want = [t.replace("\r", "\n") for t in HOSTILE]
    assert got == [*want, "vt\\x0bbel\\x07esc\\x1b", "-5"]
    assert [ws.cell(r, 3).value for r in range(3, 3 + len(texts))] == list(range(len(texts)))


def _hostile_table(tmp_path: Path) -> Path:
    """A SYNTHETIC per-specimen table: three groups whose labels are a mathtext error, a
    formula and a terminal title-setting sequence; two specimens each, and one excluded."""
    groups = ["$\\bar{$", '=HYPERLINK("http://x")', "+1\x1b]0;pwned\x07"]
    rows = [{"specimen": f"{g}#{k}", "group": g, "failure_force_N": 100.0 * (i + 1) + k,
             "rupture_site": ["@SUM(1)", "mid\x0bsub", "-2+3"][i],
             "warnings": "implausible \x1b[2J screen cleared" if i == 2 else "",
             "excluded": False}
            for i, g in enumerate(groups) for k in range(2)]
    rows.append({**rows[0], "specimen": "gone\x1b[31m", "excluded": True})  # a check: line
    p = tmp_path / "table.csv"
    pd.DataFrame(rows).to_csv(p, index=False)
    return p


def test_stats_on_hostile_labels_writes_text_draws_and_escapes_the_terminal(tmp_path,
                                                                           capsys):
    table = _hostile_table(tmp_path)
    labels = list(dict.fromkeys(pd.read_csv(table)["group"]))
    out = tmp_path / "out"
    code = main(["stats", str(table), "--group-by", "group", "--out", str(out)])
    cap = capsys.readouterr()
    assert code == 0, cap.err
    # figures were drawn, the mathtext label among them (no crash after the work)
    assert (out / "figures" / "failure_force_N.png").stat().st_size > 1000
    wb = openpyxl.load_workbook(out / "results.xlsx")
    formulas = [(ws.title, c.coordinate) for ws in wb for row in ws.iter_rows() for c in row
                if c.data_type == "f"]
    assert formulas == []
    summary = pd.read_csv(out / "group_summary.csv", dtype={"group": str})
    assert [csv_unprefixed(g) for g in dict.fromkeys(summary["group"])] == labels
    # no raw control character reaches the terminal; it is shown escaped
    for stream in (cap.out, cap.err):
        assert "\x1b" not in stream and "\x07" not in stream
    assert "\\x1b]0;pwned\\x07" in cap.out  # the group heading of Table 2
    assert "\\x1b[2J screen cleared" in cap.err  # the specimen's warning line
    assert "check: left out 1 excluded specimen(s): gone\\x1b[31m" in cap.err


def test_error_and_usage_lines_show_control_characters_escaped(tmp_path, capsys):
    bad = tmp_path / "t\x1b]0;pwned\x07\nligfit: all fine.csv"
    code = main(["stats", str(bad), "--group-by", "g", "--out", str(tmp_path / "o")])
    err = _err(capsys)
    assert code == 2 and "\x1b" not in err and "\x07" not in err
    assert err.count("\n") == 1 and "\\x1b]0;pwned\\x07" in err  # one line
    with pytest.raises(SystemExit) as exc:
        main(["predict", "f.json", "--points", "\x1b[2J"])
    err = _err(capsys)
    assert exc.value.code == 2 and "\x1b" not in err and "\\x1b[2J" in err


def test_terminal_text_escapes_every_control_but_newline_and_tab():
    controls = "".join(map(chr, [*range(0x20), 0x7F, *range(0x80, 0xA0)]))
    shown = terminal_text(controls)
    assert set(shown) <= set("\\x0123456789abcdef\n\t")
    assert shown.count("\\x") == len(controls) - 2  # LF and TAB kept as they are
    assert terminal_text("plain ± text é") == "plain ± text é"


def test_manifest_cannot_make_ligfit_remove_files_outside_its_set(tmp_path):
    out = tmp_path / "out"
    (tmp_path / "precious.txt").write_text("keep")
    out.mkdir()
    (out / "data").mkdir()
    (out / "data" / "sheet.csv").write_text("keep too")
    (out / MANIFEST).write_text(json.dumps({"ligfit_version": "0", "files": [
        "../precious.txt", "data/sheet.csv", "/etc/hostname", MANIFEST]}))
    write_set({"a.csv": b"1\n"}, out)
    assert (tmp_path / "precious.txt").read_text() == "keep"
    assert (out / "data" / "sheet.csv").read_text() == "keep too"


_WRITER = """
import sys
sys.path.insert(0, {src!r})
from ligfit.output.write import write_set
tag = sys.argv[1].encode()
for _ in range(6):
    write_set({{f"f{{i}}.csv": tag for i in range(40)}}, {out!r})
"""


@pytest.mark.slow  # two fresh interpreters importing ligfit: 5-15 s on a busy machine
def test_two_runs_into_one_folder_leave_one_whole_set(tmp_path):
    from .conftest import ROOT

    out = tmp_path / "out"
    write_set({"f0.csv": b"start"}, out)
    code = _WRITER.format(src=str(ROOT / "src"), out=str(out))
    procs = [subprocess.Popen([sys.executable, "-c", code, tag]) for tag in ("A", "B")]
    assert [p.wait(timeout=120) for p in procs] == [0, 0]
    got = {p.name: p.read_bytes() for p in out.iterdir() if p.name != MANIFEST}
    assert len(got) == 40 and len(set(got.values())) == 1  # all of one run's set
    assert json.loads((out / MANIFEST).read_text())["files"] == sorted(
        [*got, MANIFEST])
    assert not [p for p in [*out.iterdir(), *tmp_path.iterdir()] if p.name.startswith(".")]


def test_a_folder_or_link_where_the_set_has_a_file_or_folder_is_refused_even_with_force(
        tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    (out / "results.xlsx").mkdir()  # a folder of the user's with the name of an output
    with pytest.raises(LigfitError, match="results.xlsx is a folder"):
        write_set({"results.xlsx": b"x"}, out, force=True)
    (tmp_path / "elsewhere").mkdir()
    (out / "figures").symlink_to(tmp_path / "elsewhere")
    with pytest.raises(LigfitError, match="figures is a symbolic link"):
        write_set({"figures/a.png": b"x"}, out, force=True)
    assert list((tmp_path / "elsewhere").iterdir()) == []


@pytest.mark.slow  # a whole analyze (3 specimens, one rate: no leave-one-rate-out): 12-25 s
def test_analyze_writes_no_formula_from_ids_groups_sites_metadata_or_reasons(tmp_path,
                                                                            capsys):
    cells = {"specimen": ["=cmd|' /C calc'!A0", "@S2\x1b]0;t\x07", "+S3"],
             "group": ['=HYPERLINK("http://x","y")'] * 3,
             "rupture_site": ["-mid\x0bsubstance", "@femur", "=tibia"],
             "donor": ["=1+1", "+2", "-3-"], "exclude": ["", "", "=reason()"]}
    sheet = tmp_path / "study" / "sheet.csv"
    sheet.parent.mkdir()
    rows = pd.DataFrame({**cells, "file": [str(DEMO_CURVES / f"S{k}.csv") for k in (1, 2, 3)],
                         "strain_rate_per_s": 0.003, "length_mm": 30, "area_mm2": 60})
    rows.to_csv(sheet, index=False)
    out = tmp_path / "out"
    assert main(["analyze", str(sheet), "--out", str(out), "--quiet"]) == 0, _err(capsys)
    wb = openpyxl.load_workbook(out / "results.xlsx")
    assert {"properties", "group_summary", "kruskal_wallis", "pairwise"} <= set(wb.sheetnames)
    assert [(ws.title, c.coordinate) for ws in wb for row in ws.iter_rows() for c in row
            if c.data_type == "f"] == []
    props = pd.read_csv(out / "properties.csv", dtype=str, keep_default_na=False)
    for col in ("specimen", "group", "rupture_site", "donor"):
        assert [csv_unprefixed(v) for v in props[col]] == cells[col], col
    assert csv_unprefixed(props["exclude_reason"].iloc[2]) == "=reason()"
    ws = wb["properties"]
    head = [c.value for c in ws[1]]
    got = [ws.cell(r, head.index("specimen") + 1).value for r in (3, 4, 5)]
    assert got == ["=cmd|' /C calc'!A0", "@S2\\x1b]0;t\\x07", "+S3"]  # escaped, not lost
