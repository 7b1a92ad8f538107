"""No output of any command replaces a file it reads, nor a folder holding one.

The SYNTHETIC tiny study (tests/tiny_study.py) with a manifest naming its sheet and an
overrides file, a FIT.json of it and a loading history: every command that writes is run
with ``--out`` set to each of its inputs in turn (and to the folders holding them); each
run must exit 2 naming the input, and every input must be byte-identical afterwards
(SHA-256 before and after).
"""

from __future__ import annotations

import hashlib
from pathlib import Path

import pytest

from .conftest import run_cli
from .tiny_study import write_tiny_study


@pytest.fixture(scope="module")
def lab(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    d = tmp_path_factory.mktemp("protected")
    (d / "overrides.csv").write_text("specimen,exclude\nS1,no\n")
    study = write_tiny_study(d, n=25, manifest='\n[analysis]\noverrides = "overrides.csv"\n')
    fit = d / "FIT.json"
    code, _, err = run_cli("fit", str(study), "--starts", "1", "--out", str(fit), "--quiet")
    assert code == 0, err
    history = d / "history.csv"
    history.write_text("time_s,elongation_mm\n0,0\n1,0.5\n2,1.0\n3,1.0\n")
    run_overrides = d / "run-overrides.csv"
    run_overrides.write_text("specimen,exclude\nS2,no\n")
    return {"manifest": study, "sheet": d / "specimens.csv", "curve": d / "curves" / "S1.csv",
            "curve3": d / "curves" / "S3.csv", "overrides": d / "overrides.csv",
            "run_overrides": run_overrides, "fit": fit, "history": history}


def _hashes(lab: dict[str, Path]) -> dict[str, str]:
    files = {p for p in lab.values()} | set((lab["sheet"].parent / "curves").iterdir())
    return {str(p): hashlib.sha256(p.read_bytes()).hexdigest() for p in files}


#: each command that writes, with the inputs it reads (keys of ``lab``)
COMMANDS: dict[str, tuple[list[str], tuple[str, ...]]] = {
    "properties": (["properties", "{manifest}", "--overrides", "{run_overrides}"],
                   ("manifest", "sheet", "curve", "curve3", "overrides", "run_overrides")),
    "fit": (["fit", "{manifest}", "--overrides", "{run_overrides}"],
            ("manifest", "sheet", "curve", "overrides", "run_overrides")),
    "analyze": (["analyze", "{manifest}", "--overrides", "{run_overrides}"],
                ("manifest", "sheet", "curve", "overrides", "run_overrides")),
    "review": (["review", "{manifest}"], ("manifest", "sheet", "curve", "overrides")),
    "predict": (["predict", "{fit}", "--history", "{history}"], ("fit", "history")),
    "validate": (["validate", "{fit}", "{manifest}"],
                 ("fit", "manifest", "sheet", "curve", "overrides")),
    "export": (["export", "opensim", "{fit}", "--strain-rate", "0.05", "--area-mm2", "50",
                "--length-mm", "30"], ("fit",)),
    "plan": (["plan", "{fit}", "--rates", "0.01,0.1", "--strain", "0.1"], ("fit",)),
    "inspect": (["inspect", "{curve}", "--manifest", "{manifest}"],
                ("curve", "manifest", "sheet", "curve3")),
    "stats": (["stats", "{sheet}", "--group-by", "strain_rate_per_s"], ("sheet",)),
}
def _quiet(command: str) -> list[str]:
    return [] if command == "inspect" else ["--quiet"]


CASES = [(c, k) for c, (_, keys) in COMMANDS.items() for k in keys]


@pytest.mark.parametrize(("command", "target"), CASES, ids=[f"{c}-{k}" for c, k in CASES])
def test_out_on_an_input_is_refused_and_every_input_kept(lab: dict[str, Path], command: str,
                                                         target: str) -> None:
    args, _ = COMMANDS[command]
    before = _hashes(lab)
    argv = [a.format(**{k: str(v) for k, v in lab.items()}) for a in args]
    code, out, err = run_cli(*argv, "--out", str(lab[target]), *_quiet(command))
    assert code == 2, (code, err)
    assert str(lab[target]) in err and "--out" in err, err
    assert len(err.strip().splitlines()) == 1, err
    assert _hashes(lab) == before


#: the study's folder holds every input; the curves' folder those of the commands that read
#: curves
FOLDERS = [(c, where) for c, (_, keys) in COMMANDS.items() for where in ("study", "curves")
           if where == "study" or "curve" in keys]


@pytest.mark.parametrize(("command", "where"), FOLDERS, ids=[f"{c}-{w}" for c, w in FOLDERS])
def test_out_on_a_folder_holding_inputs_is_refused(lab: dict[str, Path], command: str,
                                                   where: str) -> None:
    """The study's folder or its curves' folder as ``--out``: refused naming an input, and
    nothing in them changes."""
    args, _ = COMMANDS[command]
    folder = lab["sheet"].parent if where == "study" else lab["curve"].parent
    names = sorted(p.name for p in folder.iterdir())
    before = _hashes(lab)
    argv = [a.format(**{k: str(v) for k, v in lab.items()}) for a in args]
    code, _, err = run_cli(*argv, "--out", str(folder), *_quiet(command))
    assert code == 2, (code, err)
    assert "input" in err and "--out" in err, err
    assert _hashes(lab) == before
    assert sorted(p.name for p in folder.iterdir()) == names


def test_the_sheet_a_manifest_names_is_an_input(lab: dict[str, Path]) -> None:
    """The case of the issue: ``properties study.toml --out specimens.csv`` replaced the
    sheet (exit 0) and the next run failed."""
    code, _, err = run_cli("properties", str(lab["manifest"]), "--out", str(lab["sheet"]))
    assert code == 2
    assert f"is the input file {lab['sheet']} (the sheet study.toml names)" in err


def test_a_table_read_one_column_at_a_time_is_an_input(tmp_path: Path) -> None:
    """``file = table.csv#COLUMN`` ([import] wide): the table itself is protected."""
    table = tmp_path / "table.csv"
    table.write_text("elongation_mm,S1,S2\n0,0,0\n1,5,6\n")
    (tmp_path / "specimens.csv").write_text(
        "specimen,file,strain_rate_per_s,length_mm,area_mm2,rupture_site\n"
        "S1,table.csv#S1,0.01,30,50,MS\nS2,table.csv#S2,0.01,30,50,MS\n")
    before = table.read_bytes()
    code, _, err = run_cli("properties", str(tmp_path / "specimens.csv"), "--out", str(table))
    assert code == 2 and f"is the input file {table} (a curve (row 2" in err, err
    assert table.read_bytes() == before
