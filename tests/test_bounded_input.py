"""Issue 30, part B: bounded reading, FIT.json checked field by field, statistics that scale,
a load-bearing zero a dropout does not move, ids compared as people read them, refusals that
say what is wrong.

Every curve here is the bundled SYNTHETIC demo curve S1 (or a few lines written below); the
FIT.json fixtures in tests/fixtures/fit_json are today's format, written by ``ligfit fit`` on
the SYNTHETIC demo study.
"""

from __future__ import annotations

import json
import math
import os
import signal
import stat
import tracemalloc
import zipfile
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from ligfit.cli import main
from ligfit.core.errors import InputFileError, LigfitError
from ligfit.core.settings import AnalysisSettings
from ligfit.fitting import FitResult
from ligfit.io import load_study, read_curve
from ligfit.properties import analyze_curve

from .conftest import FIXTURES, PUBLISHED

DEMO_CURVES = PUBLISHED / "demo" / "curves"
FIT_V0 = FIXTURES / "fit_json" / "demo_fit_v0.json"
POP_V0 = FIXTURES / "fit_json" / "demo_population_fit_v0.json"
HEADER = "specimen,file,strain_rate_per_s,length_mm,area_mm2,rupture_site\n"
SMALL = "time_s,elongation_mm,force_N\n" + "".join(
    f"{i * 0.1:.1f},{i * 0.05:.3f},{(0 if i < 5 else (i - 5) ** 2 * 3.0) if i < 60 else 10.0}\n"
    for i in range(70))


@pytest.fixture(autouse=True)
def watchdog() -> Iterator[None]:
    """A read that blocks (a FIFO on the old code) fails the test after 20 s, not never."""
    def expire(signum: int, frame: object) -> None:
        raise TimeoutError("the read blocked (no bounded reading)")

    old = signal.signal(signal.SIGALRM, expire)
    signal.alarm(20)
    try:
        yield
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, old)


def study(tmp: Path, rows: str, manifest: str | None = None) -> Path:
    """A sheet of the given rows (curves: the demo's S1 and S2 copied to c/), or a manifest
    holding ``manifest`` beside it."""
    (tmp / "c").mkdir(exist_ok=True)
    for sid in ("S1", "S2"):
        (tmp / "c" / f"{sid}.csv").write_bytes((DEMO_CURVES / f"{sid}.csv").read_bytes())
    sheet = tmp / "sheet.csv"
    sheet.write_text(HEADER + rows)
    if manifest is None:
        return sheet
    m = tmp / "study.toml"
    m.write_text(f'[study]\nsheet = "sheet.csv"\n{manifest}\n')
    return m


TWO = "S1,c/S1.csv,0.003,32,50,FI\nS2,c/S2.csv,0.003,30,72,TI\n"


# ----------------------------------------------------------------------- what a path is

def test_a_fifo_as_curve_is_named_a_pipe_not_missing(tmp_path: Path) -> None:
    fifo = tmp_path / "curve.csv"
    os.mkfifo(fifo)
    with pytest.raises(InputFileError, match="named pipe") as exc:
        read_curve(fifo)
    assert "does not exist" not in str(exc.value)


@pytest.mark.skipif(not Path("/dev/zero").exists(), reason="no /dev/zero")
def test_dev_zero_as_curve_is_named_a_device(tmp_path: Path) -> None:
    link = tmp_path / "curve.csv"
    link.symlink_to("/dev/zero")
    with pytest.raises(InputFileError, match="character device"):
        read_curve(link)


def test_a_symlink_loop_as_curve_is_named_a_loop(tmp_path: Path) -> None:
    loop = tmp_path / "curve.csv"
    loop.symlink_to(loop.name)
    with pytest.raises(InputFileError, match="symbolic link loop"):
        read_curve(loop)


def test_a_symlink_loop_in_the_sheet_names_the_loop(tmp_path: Path) -> None:
    sheet = study(tmp_path, "S1,c/loop.csv,0.003,32,50,FI\n")
    (tmp_path / "c" / "loop.csv").symlink_to("loop.csv")
    with pytest.raises(InputFileError, match="symbolic link loop"):
        load_study(sheet)


# ----------------------------------------------------------------------- size limits

def test_a_file_above_the_default_limit_is_refused_before_it_is_read(tmp_path: Path) -> None:
    big = tmp_path / "big.csv"
    with big.open("wb") as fh:  # sparse: 600 MB on paper, nothing on disk
        fh.write(SMALL.encode())
        fh.truncate(600 * 1024 * 1024)
    tracemalloc.start()
    try:
        with pytest.raises(InputFileError, match="more than the 512 MB limit"):
            read_curve(big)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak < 16 * 1024 * 1024  # nothing like the file's 600 MB was read


def test_a_binary_file_is_refused_after_a_bounded_prefix(tmp_path: Path) -> None:
    """100 MB of NUL bytes (a sparse file) under the size limit: refused as binary after
    reading 64 KiB, not 100 MB."""
    sparse = tmp_path / "sparse.csv"
    with sparse.open("wb") as fh:
        fh.truncate(100 * 1024 * 1024)
    tracemalloc.start()
    try:
        with pytest.raises(InputFileError, match="binary"):
            read_curve(sparse)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak < 16 * 1024 * 1024


def test_the_size_limit_is_settable_in_the_manifest(tmp_path: Path) -> None:
    # S1.csv is ~ 400 kB: a limit of 0.1 MB refuses it, naming the file and the setting
    m = study(tmp_path, TWO, "[import]\nmax_file_mb = 0.1")
    with pytest.raises(InputFileError, match=r"S1\.csv.*more than the 0\.1 MB limit.*"
                                             r"max_file_mb"):
        load_study(m)
    m.write_text('[study]\nsheet = "sheet.csv"\n[import]\nmax_file_mb = 5\n')
    assert len(load_study(m)) == 2  # and a generous one reads it


@pytest.mark.parametrize("value", ["-1", "0", '"big"', "true"])
def test_a_bad_limit_setting_is_refused_by_name(tmp_path: Path, value: str) -> None:
    m = study(tmp_path, TWO, f"[import]\nmax_file_mb = {value}")
    with pytest.raises(LigfitError, match=r"\[import\].*max_file_mb.*must be a"):
        load_study(m)


def test_a_row_of_too_many_columns_is_refused(tmp_path: Path) -> None:
    wide = tmp_path / "wide.csv"
    wide.write_text(SMALL + ",".join(["1"] * 20_001) + "\n")
    with pytest.raises(InputFileError, match=r"line 72 has 20001 columns, more than the limit "
                                             r"of 10000"):
        read_curve(wide)


def test_the_column_cap_is_settable(tmp_path: Path) -> None:
    m = study(tmp_path, TWO, "[import]\nmax_columns = 5")  # the sheet has six columns
    with pytest.raises(InputFileError, match=r"sheet\.csv: line 1 has 6 columns, more than "
                                             "the limit of 5"):
        load_study(m)


def test_a_sheet_of_too_many_rows_is_refused(tmp_path: Path) -> None:
    rows = "".join(f"X{i},c/S1.csv,0.003,32,50,FI\n" for i in range(8))
    m = study(tmp_path, rows, "[import]\nmax_rows = 5")
    with pytest.raises(InputFileError, match="more than 5 rows"):
        load_study(m)


def test_an_xlsx_zip_bomb_is_refused_before_it_is_unpacked(tmp_path: Path) -> None:
    """A 'workbook' whose sheet part unpacks to 8 MB from a few kB, with a 1 MB limit (the
    default 512 MB limit works the same on a 2 GiB bomb)."""
    bomb = tmp_path / "c" / "bomb.xlsx"
    bomb.parent.mkdir()
    with zipfile.ZipFile(bomb, "w", zipfile.ZIP_DEFLATED) as zf:
        zf.writestr("[Content_Types].xml", "<Types/>")
        zf.writestr("xl/worksheets/sheet1.xml", b" " * (8 * 1024 * 1024))
    assert bomb.stat().st_size < 100_000
    m = study(tmp_path, "S1,c/bomb.xlsx,0.003,32,50,FI\n", "[import]\nmax_file_mb = 1")
    with pytest.raises(InputFileError, match="unpack to 8 MB, more than the 1 MB limit"):
        load_study(m)


def test_predict_points_are_capped(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exc:  # an argument error, before any work
        main(["predict", str(FIT_V0), "--strain-rate", "0.01", "--points", "20000000"])
    assert exc.value.code == 2
    assert "must be a whole number in [2, 1000000]" in capsys.readouterr().err


# ----------------------------------------------------------------------- FIT.json

def test_todays_fit_json_still_loads() -> None:
    """The fixtures were written by ligfit fit before format_version existed."""
    d = json.loads(FIT_V0.read_text())
    assert "format_version" not in d
    res = FitResult.from_json(FIT_V0)
    assert res.model.name == d["model"]
    assert res.parameters["alpha"].value == d["parameters"]["alpha"]["value"]
    assert res.settings.fitted_rates_per_s == [0.003, 0.03, 0.3]
    pop = FitResult.from_json(POP_V0)
    assert pop.population["n_specimens"] == 18
    # and what this ligfit writes carries the version and reads back
    again = json.loads(res.to_json())
    assert again["format_version"] == 1
    assert FitResult.from_dict(again).parameters.keys() == res.parameters.keys()


def test_predict_reads_todays_fit_json(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["predict", str(POP_V0), "--strain-rate", "0.03", "--points", "11",
                 "--band", "0.9", "--quiet"]) == 0
    df = pd.read_csv(__import__("io").StringIO(capsys.readouterr().out))
    assert len(df) == 11 and {"force_low_N", "force_high_N"} <= set(df.columns)


def _tamper(d: dict, path: str, value: object) -> dict:
    keys = path.split(".")
    node = d
    for k in keys[:-1]:
        node = node[k]
    node[keys[-1]] = value
    return d


#: tampered field -> (value, text the refusal must hold)
TAMPERED = {
    "parameters": ([], "parameters must be a mapping"),
    "nfev": ("abc", "nfev must be a whole number"),
    "settings.reference_area_mm2": (1e308, "settings.reference_area_mm2 must be within"),
    "settings.max_strain": (50, "settings.max_strain must be within"),
    "settings.rates_per_s": ([], "settings.rates_per_s must not be empty"),
    "curves": ({}, "curves must be a list"),
    "correlation": ([], "correlation must be a mapping"),
    "settings.fixed": ({"alpha": "x"}, "settings.fixed.alpha must be a number"),
    "warnings": ("careful", "warnings must be a list"),
    "specimens": ([1], "specimens[0] must be a mapping"),
    "parameters.alpha.stderr": (-1.0, "parameters.alpha.stderr must not be negative"),
    "format_version": (99, "format_version 99 was written by a newer ligfit"),
}


@pytest.mark.parametrize("field", list(TAMPERED))
def test_a_tampered_fit_json_field_is_refused_by_name(tmp_path: Path, field: str) -> None:
    value, text = TAMPERED[field]
    bad = tmp_path / "fit.json"
    bad.write_text(json.dumps(_tamper(json.loads(FIT_V0.read_text()), field, value)))
    with pytest.raises(InputFileError, match=text.replace("[", r"\[").replace("]", r"\]")):
        FitResult.from_json(bad)


@pytest.mark.parametrize("command", [
    ["predict", "{fit}", "--strain-rate", "0.01"],
    ["predict", "{fit}", "--strain-rate", "0.01", "--band", "0.9"],
    ["export", "opensim", "{fit}", "--strain-rate", "0.01", "--area-mm2", "50",
     "--length-mm", "30", "--out", "{tmp}/x.osim"],
    ["validate", "{fit}", "{sheet}", "--out", "{tmp}/v"],
])
def test_a_population_block_without_its_keys_is_exit_2_in_every_command(
        tmp_path: Path, capsys: pytest.CaptureFixture[str], command: list[str]) -> None:
    d = json.loads(POP_V0.read_text())
    d["population"] = {"method": "x", "n_specimens": 18}
    bad = tmp_path / "fit.json"
    bad.write_text(json.dumps(d))
    sheet = study(tmp_path, TWO)
    args = [a.format(fit=bad, tmp=tmp_path, sheet=sheet) for a in command]
    assert main(args) == 2
    err = capsys.readouterr().err
    assert "population.distribution must be text" in err and "Traceback" not in err
    assert not (tmp_path / "x.osim").exists() and not (tmp_path / "v").exists()


def test_a_5000_digit_integer_is_refused_not_a_crash(tmp_path: Path,
                                                     capsys: pytest.CaptureFixture[str]) -> None:
    text = FIT_V0.read_text()
    bad = tmp_path / "fit.json"
    bad.write_text(text.replace('"nfev": 32', '"nfev": ' + "7" * 5000))
    assert '"nfev": 777' in bad.read_text()
    assert main(["predict", str(bad), "--strain-rate", "0.01"]) == 2
    assert "holds a number ligfit cannot read" in capsys.readouterr().err


def test_a_huge_integer_that_parses_is_refused_by_field(tmp_path: Path) -> None:
    text = FIT_V0.read_text()
    bad = tmp_path / "fit.json"
    bad.write_text(text.replace('"nfev": 32', '"nfev": ' + "7" * 400))
    with pytest.raises(InputFileError, match="nfev must be a whole number from 0 to 1e15; "
                                             "found a whole number of 400 digits"):
        FitResult.from_json(bad)


def test_an_array_100000_deep_is_refused_not_a_crash(tmp_path: Path,
                                                     capsys: pytest.CaptureFixture[str]) -> None:
    d = json.loads(FIT_V0.read_text())
    text = json.dumps(d).replace('"warnings": [', '"warnings": [' + "[" * 100_000 + "]" * 100_000
                                 + ", ", 1)
    bad = tmp_path / "fit.json"
    bad.write_text(text)
    assert main(["predict", str(bad), "--strain-rate", "0.01"]) == 2
    assert "nested too deep" in capsys.readouterr().err


def test_a_non_finite_area_in_json_is_refused(tmp_path: Path) -> None:
    text = FIT_V0.read_text()
    bad = tmp_path / "fit.json"
    area = json.loads(text)["settings"]["reference_area_mm2"]
    bad.write_text(text.replace(f'"reference_area_mm2": {area!r}', '"reference_area_mm2": 1e309'))
    with pytest.raises(InputFileError, match="settings.reference_area_mm2 must be a finite"):
        FitResult.from_json(bad)


def test_a_fifo_as_fit_json_is_refused_promptly(tmp_path: Path,
                                                capsys: pytest.CaptureFixture[str]) -> None:
    fifo = tmp_path / "fit.json"
    os.mkfifo(fifo)
    assert main(["predict", str(fifo), "--strain-rate", "0.01"]) == 2
    assert "named pipe" in capsys.readouterr().err


@pytest.mark.skipif(not Path("/dev/zero").exists(), reason="no /dev/zero")
def test_dev_zero_as_fit_json_is_refused_promptly(capsys: pytest.CaptureFixture[str]) -> None:
    from ligfit.io.fitfile import read_fit_json  # old code: no such module (/dev/zero: endless)

    with pytest.raises(InputFileError, match="character device"):
        read_fit_json("/dev/zero")
    assert main(["export", "opensim", "/dev/zero", "--strain-rate", "0.01", "--area-mm2", "50",
                 "--length-mm", "30", "--out", os.devnull]) == 2
    assert "character device" in capsys.readouterr().err


# ----------------------------------------------------------------------- statistics

def test_exact_mann_whitney_matches_scipy_exact_at_moderate_n() -> None:
    """The product-formula distribution against scipy's exact null distribution (untied)."""
    from scipy.stats import mannwhitneyu

    from ligfit.stats import mann_whitney

    rng = np.random.default_rng(30)
    for n1, n2 in ((7, 9), (40, 55), (3, 120)):
        a, b = rng.normal(0, 1, n1), rng.normal(0.4, 1, n2)
        ours = mann_whitney(a, b, "exact")
        ref = mannwhitneyu(a, b, method="exact").pvalue
        assert ours["method"] == "exact"
        assert ours["p"] == pytest.approx(ref, rel=1e-9)


def test_large_groups_get_the_asymptotic_test_and_say_so() -> None:
    from ligfit.stats import EXACT_MAX_COST, group_statistics, mann_whitney

    rng = np.random.default_rng(2)
    n = 150  # 150 * 150 * 150 > EXACT_MAX_COST
    assert n**3 > EXACT_MAX_COST
    a, b = rng.normal(0, 1, n), rng.normal(0.3, 1, n)
    r = mann_whitney(a, b, "exact")
    assert r["method"] == "asymptotic"
    assert r["p"] == pytest.approx(2 * 0.5 * math.erfc(abs(r["z"]) / math.sqrt(2)), rel=1e-12)
    df = pd.DataFrame({"g": ["A"] * n + ["B"] * n, "failure_force_N": np.r_[a, b] + 10})
    _, _, pw = group_statistics(df, "g", ["failure_force_N"], mwu="exact")
    assert pw["method"].iloc[0].startswith("asymptotic")
    assert "exact not computed" in pw["method"].iloc[0]
    assert "exact p not computed" in pw["note"].iloc[0]


def test_statistics_of_2000_specimens_are_fast_and_linear_in_memory() -> None:
    import time

    from ligfit.stats import group_statistics

    rng = np.random.default_rng(3)
    n = 2000
    df = pd.DataFrame({"g": np.repeat(["0.003", "0.03", "0.3"], [667, 667, 666]),
                       **{f"p{i}_N": rng.normal(100, 10, n) for i in range(8)}})
    tracemalloc.start()
    t = time.perf_counter()
    try:
        _, kw, pw = group_statistics(df, "g", mwu="exact")
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert time.perf_counter() - t < 10  # minutes on the old exact distribution
    assert peak < 50 * 1024 * 1024  # 3.7 GB on the old exact distribution
    assert len(pw) == 8 * 3 and pw["method"].str.startswith("asymptotic").all()


# ----------------------------------------------------------------------- robust points

def _s1() -> tuple[np.ndarray, np.ndarray]:
    df = pd.read_csv(DEMO_CURVES / "S1.csv", comment="#")
    return df["elongation_mm"].to_numpy(), df["force_N"].to_numpy()


def test_a_one_sample_dropout_does_not_move_the_load_bearing_zero() -> None:
    x, F = _s1()
    clean = analyze_curve(x, F, 32.0, 50.0, AnalysisSettings())
    k = int(np.argmin(np.abs(F[: clean.failure_index] - 0.5 * clean.failure_force_N)))
    F1 = F.copy()
    F1[k] = 0.0  # one sample of a dropped-out load cell, half-way up the ramp
    hit = analyze_curve(x, F1, 32.0, 50.0, AnalysisSettings())
    assert hit.zero_offset_mm == clean.zero_offset_mm
    assert hit.failure_elongation_mm == clean.failure_elongation_mm
    assert hit.failure_strain == clean.failure_strain
    assert any("signal dropout" in w and f"{x[k]:.4g} mm" in w for w in hit.warnings)


def test_a_longer_dropout_that_moves_the_zero_is_named() -> None:
    x, F = _s1()
    clean = analyze_curve(x, F, 32.0, 50.0, AnalysisSettings())
    k = int(np.argmin(np.abs(F[: clean.failure_index] - 0.5 * clean.failure_force_N)))
    F8 = F.copy()
    F8[k:k + 8] = 0.0
    hit = analyze_curve(x, F8, 32.0, 50.0, AnalysisSettings())
    assert hit.zero_offset_mm > x[k]  # moved past it, as the rule says ...
    assert any("fell below the zero threshold" in w and "for 8 samples" in w
               for w in hit.warnings)  # ... and said


# ----------------------------------------------------------------------- ids and numbers

# a trailing space, a leading no-break space, a full-width X
@pytest.mark.parametrize("second", ["X1 ", "\u00a0X1", "\uff381"])
def test_ids_that_read_the_same_are_refused_with_both_rows(tmp_path: Path, second: str) -> None:
    sheet = study(tmp_path, f"X1,c/S1.csv,0.003,32,50,FI\n{second},c/S2.csv,0.003,30,72,TI\n")
    with pytest.raises(InputFileError, match="row 2 and row 3: specimen id 'X1' appears more "
                                             "than once"):
        load_study(sheet)


@pytest.mark.parametrize("area", ["inf", "1e309", "-inf"])
def test_an_infinite_area_is_not_finite_not_missing(tmp_path: Path, area: str) -> None:
    sheet = study(tmp_path, f"S1,c/S1.csv,0.003,32,{area},FI\n")
    with pytest.raises(InputFileError, match="not a finite number") as exc:
        load_study(sheet)
    assert "missing" not in str(exc.value)


def test_a_fifo_as_sheet_is_named(tmp_path: Path) -> None:
    fifo = tmp_path / "sheet.csv"
    os.mkfifo(fifo)
    assert stat.S_ISFIFO(fifo.stat().st_mode)
    with pytest.raises(InputFileError, match="named pipe"):
        load_study(fifo)


def test_a_fifo_as_stats_table_is_named(tmp_path: Path,
                                        capsys: pytest.CaptureFixture[str]) -> None:
    fifo = tmp_path / "properties.csv"
    os.mkfifo(fifo)
    assert main(["stats", str(fifo), "--group-by", "g", "--out", str(tmp_path / "o")]) == 2
    assert "named pipe" in capsys.readouterr().err
    assert not (tmp_path / "o").exists()
