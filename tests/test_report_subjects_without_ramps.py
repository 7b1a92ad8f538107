"""A study whose specimens repeat as subjects at two rates, without ``ramps`` records, gets
its report (it was an internal error: the report's repeated-measures section read a ramps
table that such a study does not have)."""

from __future__ import annotations

from ligfit.cli import main

from .tiny_study import write_tiny_study


def test_analyze_with_subjects_and_no_ramps_writes_the_report(tmp_path, monkeypatch, capsys):
    from ligfit.output import write

    draw = write.analysis_files  # the figures are not what this test is about (speed)
    monkeypatch.setattr(write, "analysis_files",
                        lambda o, **k: draw(o, **{**k, "figures": False}))
    study = write_tiny_study(tmp_path / "s")  # SYNTHETIC: S1, S3 are subject A; S2, S4 B
    sheet = (tmp_path / "s" / "specimens.csv").read_text().splitlines()
    (tmp_path / "s" / "specimens.csv").write_text("\n".join(
        [sheet[0] + ",subject"] + [row + f",{'AB'[i % 2]}" for i, row in
                                   enumerate(sheet[1:])]) + "\n")
    assert main(["analyze", str(study), "--out", str(tmp_path / "o"), "--quiet",
                 "--no-xlsx"]) == 0, capsys.readouterr().err
    html = (tmp_path / "o" / "report.html").read_text()
    assert "Friedman" in html or "Wilcoxon" in html  # the repeated-measures section is there
