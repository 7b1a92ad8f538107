"""Issue 27: one bad specimen does not stop a study (SYNTHETIC curves written here)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from ligfit.cli import main
from ligfit.core.errors import InputFileError
from ligfit.io import load_study

HEADER = "specimen,file,strain_rate_per_s,length_mm,area_mm2,rupture_site,linear_start_mm," \
         "linear_end_mm"


def _write_study(d: Path, broken: bool = True) -> Path:
    """18 SYNTHETIC specimens in two rate groups; with ``broken``, S17's curve has a bad
    cell and S18's manual linear range lies beyond its failure point; without, the sheet
    leaves both out."""
    rng = np.random.default_rng(7)
    rows = [HEADER]
    for k in range(18):
        sid = f"S{k + 1:02d}"
        x = np.round(np.arange(0, 3.0, 0.02), 4)
        scale = rng.uniform(0.8, 1.2) * (1.5 if k % 2 else 1.0)
        F = scale * np.where(x < 1.0, 50 * x**2, 100 * x - 50)
        F[-5:] = F[-6] * 0.05
        rate = 0.01 if k % 2 else 0.1
        t = x / (rate * 30.0)  # crosshead = rate x L0
        lines = ["Time (s),Extension (mm),Load (N)"]
        lines += [f"{a:.4f},{b:.4f},{c:.4f}" for a, b, c in zip(t, x, F, strict=True)]
        if k == 16:
            lines[60] = "4.0000,abc,120.0000"  # file line 61
        (d / f"{sid}.csv").write_text("\n".join(lines) + "\n")
        manual = ",50,60" if k == 17 else ",,"
        if broken or k < 16:
            rows.append(f"{sid},{sid}.csv,{rate},30,20,midsubstance{manual}")
    sheet = d / ("study.csv" if broken else "clean.csv")
    sheet.write_text("\n".join(rows) + "\n")
    return sheet


def test_all_problems_are_listed_together_and_nothing_is_written(tmp_path, capsys):
    sheet = _write_study(tmp_path)
    with pytest.raises(InputFileError, match="S17.csv, line 61"):
        load_study(sheet)  # reading: every row read first; one problem is raised as itself
    st = load_study(sheet, keep_going=True)
    assert [sid for sid, _ in st.failures] == ["S17"] and st.specimens[16].excluded
    out = tmp_path / "out"
    assert main(["analyze", str(sheet), "--out", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err
    lines = [ln for ln in err.splitlines() if ln.startswith("  S")]
    assert len(lines) == 2 and lines[0].startswith("  S17:") and lines[1].startswith("  S18:")
    assert "line 61" in lines[0] and "manual linear region 50 to 60 mm" in lines[1]
    assert "--keep-going" in err
    assert not out.exists() or not any(out.iterdir())


@pytest.mark.slow
def test_keep_going_excludes_the_two_and_the_statistics_are_those_of_the_sixteen(tmp_path,
                                                                                capsys):
    sheet = _write_study(tmp_path)
    clean = _write_study(tmp_path, broken=False)
    out, ref = tmp_path / "out", tmp_path / "ref"
    assert main(["analyze", str(sheet), "--out", str(out), "--quiet", "--keep-going",
                 "--no-xlsx"]) == 0
    err = capsys.readouterr().err
    assert "kept going: 16 specimens analysed, 2 excluded" in err
    assert "S17" in err and "S18" in err
    props = pd.read_csv(out / "properties.csv")
    ex = props.set_index("specimen")["excluded"].astype(bool)
    assert sorted(ex[ex].index) == ["S17", "S18"] and (~ex).sum() == 16
    reasons = props.set_index("specimen")["exclude_reason"]
    assert reasons["S17"].startswith("could not be read") and "line 61" in reasons["S17"]
    assert reasons["S18"].startswith("could not be analysed")
    assert (out / "figures" / "specimens" / "S17.png").is_file()  # its QA figure, greyed
    assert (out / "figures" / "specimens" / "S18.png").is_file()
    assert main(["analyze", str(clean), "--out", str(ref), "--quiet", "--no-xlsx"]) == 0
    capsys.readouterr()
    for name in ("group_summary.csv", "kruskal_wallis.csv", "pairwise.csv"):
        pd.testing.assert_frame_equal(pd.read_csv(out / name), pd.read_csv(ref / name))
    drop = ["excluded", "exclude_reason", "warnings"]
    kept = props[~props["excluded"].astype(bool)].drop(columns=drop).reset_index(drop=True)
    clean_props = pd.read_csv(ref / "properties.csv").drop(columns=drop)
    pd.testing.assert_frame_equal(kept, clean_props)
