"""Acceptance (issue 25): every documented manifest key and every command-line option either
changes what the run records in its outputs or is refused with exit 2.

The keys come from the manifest schema (``ligfit.io.study._MANIFEST_KEYS``, which
ligfit/docs/file-formats.md's table must list, checked here) and the options from
``build_parser()``'s actions: a key or option added without a probe here fails
``test_every_key_has_a_probe`` / ``test_every_option_has_a_probe``.  The probes give a valid
value other than the default; the test compares the outputs with and without it.

The data are a tiny SYNTHETIC study (tests/tiny_study.py).  Figure drawing is replaced by
empty files of the same names (the figures are not what is tested, and matplotlib would
take most of the time); everything else runs as the command line runs it, in-process.
"""

from __future__ import annotations

import argparse
import json
import re
import shutil
from pathlib import Path
from typing import Any

import pytest

from ligfit.cli import build_parser, main
from ligfit.io.manifest import _MANIFEST_KEYS

from .tiny_study import write_tiny_study

ROOT = Path(__file__).resolve().parent.parent

# --- manifest keys --------------------------------------------------------------------------

#: (section, key) -> TOML value text (valid, not the default); "refused:" values must exit 2
KEY_PROBES: dict[tuple[str, str], str] = {
    ("study", "sheet"): '"copy.csv"',
    ("study", "sheet_name"): 'refused:"Sheet1"',  # the sheet is a CSV: no worksheets
    ("study", "name"): '"renamed"',
    ("study", "tissue"): '"MCL"',
    ("study", "synthetic"): "true",
    ("study", "group_by"): '"data"',  # one group, SYNTHETIC
    ("study", "description"): '"a description"',
    ("study", "source"): '"a source"',
    ("study", "validation"): '"../other/study.toml"',
    ("import", "format"): '"canonical"',
    ("import", "encoding"): '"utf-8"',
    ("import", "block"): "1",
    ("import", "sign"): '"none"',
    ("import", "columns"): '{force = "force_N"}',
    ("import", "units"): '{force = "N"}',
    ("import", "delimiter"): '","',
    ("import", "decimal"): '"."',
    ("import", "wide"): 'refused:"force"',  # the sheet's files name no #column
    ("import", "max_file_mb"): "100",
    ("import", "max_columns"): "500",
    ("import", "max_rows"): "100000",
    ("analysis", "zero_force_fraction"): "0.02",
    ("analysis", "zero_force_N"): "2.0",
    ("analysis", "drop_fraction"): "0.3",
    ("analysis", "linear_method"): '"max-slope"',
    ("analysis", "force_band"): "[0.3, 0.7]",
    ("analysis", "window_fraction"): "0.25",
    ("analysis", "smoothing_points"): "3",
    ("analysis", "yield_tolerance"): "0.08",
    ("analysis", "yield_method"): '"offset"',
    ("analysis", "yield_offset"): "0.004",
    ("analysis", "ramp_strains"): "[0.02]",
    ("analysis", "plausible_failure_strain"): "[0.01, 2.0]",
    ("analysis", "plausible_modulus_MPa"): "[1.0, 5000.0]",
    ("analysis", "plausible_failure_stress_MPa"): "[0.1, 200.0]",
    ("analysis", "min_linear_r2"): "0.8",
    ("analysis", "early_failure_fraction"): "0.05",
    ("analysis", "strain_source"): '"crosshead"',
    ("analysis", "modulus_strain_window"): "[0.01, 0.05]",
    ("analysis", "modulus_window_method"): '"chord"',
    ("analysis", "overrides"): '"overrides.csv"',
    ("fit", "max_strain"): "0.2",
    ("fit", "model"): '"exponential"',
    ("fit", "mode"): '"paper"',
    ("fit", "origin"): '"preload:1"',
    ("fit", "intervals"): '"asymptotic"',
    ("fit", "length_mm"): "31.0",
    ("fit", "population"): "true",
    ("fit", "band"): "0.8",
    ("report", "prediction_rates_per_s"): "[0.5]",
    ("report", "literature"): 'refused:"literature.csv"',  # tissue is not ACL: not shown
    ("report", "figures"): '["svg"]',
    # [run]: how, never what: the outputs must stay the same ("same:"), a bad value refused
    ("run", "jobs"): "same:2",
    ("run", "scheduler"): 'refused:"localhost"',  # not an address (tcp://HOST:PORT)
}

#: keys whose probes run together (compatible values); the others run one at a time
GROUPS: dict[str, list[tuple[str, str]]] = {
    "import": [k for k in KEY_PROBES if k[0] == "import" and k[1] != "wide"],
    "analysis": [k for k in KEY_PROBES if k[0] == "analysis"],
    "report": [k for k in KEY_PROBES if k[0] == "report" and k[1] != "literature"],
    "fit": [k for k in KEY_PROBES if k[0] == "fit" and k[1] not in ("mode", "population",
                                                                    "band")],
    "population": [("fit", "population"), ("fit", "band")],  # of devita-slaughter
    "study": [k for k in KEY_PROBES if k[0] == "study" and k[1] != "sheet_name"],
    "mode": [("fit", "mode")],
}


def _documented_keys() -> set[tuple[str, str]]:
    """(section, key) of the manifest-key table of ligfit/docs/file-formats.md."""
    text = (ROOT / "src" / "ligfit" / "docs" / "file-formats.md").read_text(encoding="utf-8")
    rows = re.findall(r"^\|\s*`\[(\w+)\]`\s*\|\s*`(\w+)`\s*\|", text, flags=re.M)
    return set(rows)


def test_the_docs_table_lists_exactly_the_manifest_schema():
    schema = {(s, k) for s, keys in _MANIFEST_KEYS.items() for k in keys}
    assert _documented_keys() == schema


def test_every_key_has_a_probe():
    schema = {(s, k) for s, keys in _MANIFEST_KEYS.items() for k in keys}
    assert set(KEY_PROBES) == schema
    grouped = [k for g in GROUPS.values() for k in g]
    refused = {k for k, v in KEY_PROBES.items() if v.startswith(("refused:", "same:"))}
    assert sorted(grouped) == sorted(schema - refused)


@pytest.fixture
def no_figures(monkeypatch: pytest.MonkeyPatch) -> None:
    """Figures become empty files of the names and formats they would have."""
    from ligfit.output import write

    def stub_tasks(o: Any, formats: Any, helper: Any = None) -> dict[str, bytes]:
        return {f"fit.{f}": b"" for f in formats}

    monkeypatch.setattr(write, "figure_tasks", stub_tasks)
    monkeypatch.setattr(write, "collect_figures", lambda drawing: drawing)
    monkeypatch.setattr(write, "stats_figures",
                        lambda s, formats: {f"stats.{f}": b"" for f in formats})


def _manifest(keys: dict[tuple[str, str], str]) -> str:
    """TOML text of a manifest with ``keys`` (``[study] sheet`` unless a probe gives it)."""
    given = {("study", "sheet"): '"specimens.csv"', **keys}
    text = ""
    for section in _MANIFEST_KEYS:
        lines = [f"{k} = {v}\n" for (s, k), v in given.items() if s == section]
        if lines:
            text += f"[{section}]\n" + "".join(lines)
    return text


def _write_study(folder: Path, keys: dict[tuple[str, str], str]) -> Path:
    path = write_tiny_study(folder)
    path.write_text(_manifest(keys))
    shutil.copy(folder / "specimens.csv", folder / "copy.csv")
    (folder / "overrides.csv").write_text("specimen,linear_start_mm,linear_end_mm,zero_mm,"
                                          "failure_mm,exclude\nS1,,,,,a slipped grip\n")
    (folder / "literature.csv").write_text("study,reference,species,sample_type,"
                                           "strain_rate_per_s\nx,y,human,BLB,0.01\n")
    return path


def _analyze(folder: Path, keys: dict[tuple[str, str], str]) -> tuple[int, dict[str, Any]]:
    """Run ``ligfit analyze`` on a study with ``keys``; what its outputs record."""
    other = folder.parent / "other"
    if not other.exists():
        write_tiny_study(other, rates=(0.02,), per_rate=1)
    study = _write_study(folder, keys)
    out = folder / "out"
    code = main(["analyze", str(study), "--out", str(out), "--quiet", "--no-xlsx"])
    if code:
        return code, {}
    rec = json.loads((out / "ligfit-outputs.json").read_text())
    fit = json.loads((out / "fit.json").read_text())
    props = (out / "properties.csv").read_text()
    return 0, {"settings": rec["settings"], "files": rec["files"], "fit": fit["settings"],
               "model": fit["model"], "population": "population" in fit,
               "properties": props}


def _recorded(obs: dict[str, Any], section: str, key: str) -> Any:
    if key == "overrides":  # applied, not a setting: the specimen it excludes says so
        return [line for line in obs["properties"].splitlines() if line.startswith("S1,")]
    return obs["settings"][section][key]


@pytest.fixture(scope="module")
def baseline(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    from ligfit.output import write

    mp = pytest.MonkeyPatch()
    mp.setattr(write, "figure_tasks", lambda o, formats, helper=None:
               {f"fit.{f}": b"" for f in formats})
    mp.setattr(write, "collect_figures", lambda drawing: drawing)
    try:
        code, obs = _analyze(tmp_path_factory.mktemp("base") / "study", {})
    finally:
        mp.undo()
    assert code == 0
    return obs


@pytest.mark.parametrize("group", list(GROUPS))
def test_every_manifest_key_changes_what_the_outputs_record(group, baseline, tmp_path,
                                                           no_figures):
    keys = {k: KEY_PROBES[k] for k in GROUPS[group]}
    code, obs = _analyze(tmp_path / "study", keys)
    assert code == 0
    for section, key in keys:
        assert _recorded(obs, section, key) != _recorded(baseline, section, key), key
        given = json.loads(KEY_PROBES[section, key].replace("=", ":").replace(
            "{force", '{"force"')) if key not in ("overrides",) else None
        if key == "figures":  # PNG is always written (the report embeds it)
            given = ["png", *given]
        if given is not None and key not in ("sheet", "validation", "literature"):
            assert _recorded(obs, section, key) == given, key
    # the fit's own record (computed by the fit, not echoed from the manifest)
    if group == "fit":
        assert obs["model"] == "exponential"
        assert (obs["fit"]["max_strain"], obs["fit"]["origin"]) == (0.2, "preload:1")
        assert obs["fit"]["intervals"] == "asymptotic"
    if group == "population":
        assert obs["population"]
    if group == "mode":
        assert obs["fit"]["mode"] == "paper"
    if group == "report":
        assert "figures/fit.svg" in obs["files"]


@pytest.mark.parametrize("key", [k for k, v in KEY_PROBES.items() if v.startswith("same:")],
                         ids=lambda k: f"{k[0]}.{k[1]}")
def test_a_key_of_how_not_what_leaves_the_outputs_as_they_were(key, baseline, tmp_path,
                                                               no_figures):
    # [run] jobs: where the run computes (tests/test_parallel.py checks it is used)
    code, obs = _analyze(tmp_path / "study", {key: KEY_PROBES[key].removeprefix("same:")})
    assert code == 0
    assert obs == baseline


@pytest.mark.parametrize("key", [k for k, v in KEY_PROBES.items() if v.startswith("refused:")],
                         ids=lambda k: f"{k[0]}.{k[1]}")
def test_a_key_that_would_be_ignored_is_refused(key, tmp_path, capsys, no_figures):
    code, _ = _analyze(tmp_path / "study", {key: KEY_PROBES[key].removeprefix("refused:")})
    assert code == 2
    assert key[1] in capsys.readouterr().err


@pytest.mark.parametrize("key", sorted(KEY_PROBES), ids=lambda k: f"{k[0]}.{k[1]}")
def test_every_manifest_key_refuses_a_wrong_type_with_exit_2(key, tmp_path, capsys):
    """A table where a number, text or list belongs: one line naming the key, exit 2."""
    bad = "{nested = {x = 1}}" if key[1] not in ("columns", "units") else '"text"'
    study = _write_study(tmp_path / "study", {key: bad})
    assert main(["fit", str(study), "--out", str(tmp_path / "f.json"), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("ligfit: error: ") and err.count("\n") == 1
    assert key[1] in err


# --- command-line options -------------------------------------------------------------------

def _options(parser: argparse.ArgumentParser, path: tuple[str, ...] = ()
             ) -> list[tuple[tuple[str, ...], str]]:
    out = []
    for a in parser._actions:
        if isinstance(a, argparse._SubParsersAction):
            for name, sub in a.choices.items():
                out += _options(sub, (*path, name))
        elif a.option_strings:
            out.append((path, max(a.option_strings, key=len)))
    return out


#: options that print and exit (no run)
INFORMATIONAL = {"--help", "--version"}

#: (command, option) -> the extra arguments of the probe; "print" probes change only what
#: is printed (nothing is written differently), "same" probes change nothing (where the
#: work runs), "refused" probes must exit 2, "allows" and
#: "unlocks" probes turn a refused base run (exit 2) into one that writes its set
OPTION_PROBES: dict[tuple[str, str], list[str]] = {
    ("analyze", "--out"): ["--out", "elsewhere"],
    ("analyze", "--mwu"): ["--mwu", "asymptotic"],
    ("analyze", "--correction"): ["--correction", "holm"],
    ("analyze", "--no-xlsx"): ["--no-xlsx"],
    ("analyze", "--figures"): ["--figures", "svg"],
    ("analyze", "--model"): ["--model", "exponential"],
    ("analyze", "--max-strain"): ["--max-strain", "0.2"],
    ("analyze", "--predict-rates"): ["--predict-rates", "0.5"],
    ("analyze", "--exclude"): ["--exclude", "S1"],
    ("analyze", "--overrides"): ["--overrides", "{study}/overrides.csv"],
    ("analyze", "--quiet"): ["print", "--quiet"],
    ("analyze", "--verbose"): ["print", "--verbose"],
    ("stats", "--group-by"): ["--group-by", "rupture_site"],
    ("stats", "--mwu"): ["--mwu", "asymptotic"],
    ("stats", "--correction"): ["--correction", "holm"],
    ("stats", "--no-xlsx"): ["--no-xlsx"],
    ("stats", "--figures"): ["--figures", "svg"],
    ("stats", "--out"): ["--out", "elsewhere"],
    ("stats", "--no-figures"): ["--no-figures"],
    ("stats", "--label"): ["--label", "0.01=slow"],
    ("stats", "--quiet"): ["print", "--quiet"],
    ("properties", "--out"): ["--out", "other.csv"],
    ("properties", "--exclude"): ["--exclude", "S1"],
    ("properties", "--overrides"): ["--overrides", "{study}/overrides.csv"],
    ("properties", "--quiet"): ["print", "--quiet"],
    ("properties", "--verbose"): ["print", "--verbose"],
    ("review", "--out"): ["--out", "elsewhere"],
    ("review", "--exclude"): ["--exclude", "S1"],
    ("review", "--overrides"): ["--overrides", "{study}/overrides.csv"],
    ("review", "--quiet"): ["print", "--quiet"],
    ("review", "--verbose"): ["print", "--verbose"],
    ("inspect", "--format"): ["--format", "bluehill"],  # reads the canonical layout too
    ("inspect", "--encoding"): ["--encoding", "latin-1"],
    ("inspect", "--sign"): ["--sign", "flip"],
    ("inspect", "--out"): ["--out", "c.csv"],
    ("fit", "--model"): ["--model", "exponential"],
    ("fit", "--max-strain"): ["--max-strain", "0.2"],
    ("fit", "--mode"): ["--mode", "paper"],
    ("fit", "--rate"): ["--rate", "crosshead"],
    ("fit", "--fix"): ["--fix", "beta=2"],
    ("fit", "--bound"): ["--bound", "alpha=0.5:3"],
    ("fit", "--weight"): ["--weight", "S1=2"],
    ("fit", "--origin"): ["--origin", "preload:1"],
    ("fit", "--intervals"): ["--intervals", "profile"],
    ("fit", "--length-mm"): ["refused", "--length-mm", "31"],  # specimen mode: refused
    ("fit", "--starts"): ["--starts", "2"],
    ("fit", "--bootstrap"): ["refused", "--bootstrap", "5"],  # fewer than 20
    ("fit", "--seed"): ["--seed", "3"],  # recorded in settings.options
    ("fit", "--population"): ["--population"],
    ("fit", "--per-specimen"): ["--per-specimen"],
    ("fit", "--out"): ["--out", "g.json"],
    ("fit", "--exclude"): ["--exclude", "S1"],
    ("fit", "--overrides"): ["--overrides", "{study}/overrides.csv"],
    ("fit", "--quiet"): ["print", "--quiet"],
    ("fit", "--verbose"): ["print", "--verbose"],
    ("predict", "--strain-rate"): ["--strain-rate", "0.05"],
    ("predict", "--max-strain"): ["--max-strain", "0.2"],
    ("predict", "--area-mm2"): ["--area-mm2", "60"],
    ("predict", "--length-mm"): ["--length-mm", "40"],
    ("predict", "--history"): ["--history", "{study}/curves/S1.csv"],
    ("predict", "--points"): ["--points", "11"],
    ("predict", "--out"): ["--out", "q.csv"],
    ("predict", "--band"): ["refused", "--band", "0.9"],  # not a population fit
    ("predict", "--quiet"): ["print", "--quiet"],
    ("validate", "--out"): ["--out", "elsewhere"],
    ("validate", "--quiet"): ["print", "--quiet"],
    ("export opensim", "--strain-rate"): ["--strain-rate", "0.05"],
    ("export opensim", "--area-mm2"): ["--area-mm2", "60"],
    ("export opensim", "--length-mm"): ["--length-mm", "40"],
    ("export opensim", "--max-strain"): ["--max-strain", "0.2"],
    ("export opensim", "--forces-only"): ["--forces-only"],
    ("export opensim", "--no-blankevoort"): ["--no-blankevoort"],
    ("export opensim", "--band"): ["refused", "--band", "0.9"],  # not a population fit
    ("export opensim", "--out"): ["--out", "m2.osim"],
    ("export opensim", "--quiet"): ["print", "--quiet"],
    ("export opensim", "--reference-strain"): ["--reference-strain", "0.02"],
    ("export opensim", "--reference-force-N"): ["--reference-force-N", "5"],
    ("analyze", "--force"): ["unlocks", "--force"],
    ("stats", "--force"): ["unlocks", "--force"],
    ("validate", "--force"): ["unlocks", "--force"],
    ("analyze", "--independent"): ["--independent"],  # base: the study with subjects
    ("stats", "--independent"): ["allows", "--independent"],  # else refused: repeats
    ("plan", "--rates"): ["--rates", "0.01,1"],
    ("plan", "--strain"): ["--strain", "0.2"],
    ("plan", "--power"): ["--power", "0.9"],
    ("plan", "--alpha"): ["--alpha", "0.1"],
    ("plan", "--draws"): ["--draws", "200"],
    ("plan", "--seed"): ["--seed", "3"],
    ("plan", "--within-log-sd"): ["--within-log-sd", "0.1"],
    ("plan", "--area-log-sd"): ["--area-log-sd", "0.1"],
    ("plan", "--out"): ["--out", "other.csv"],
    ("plan", "--quiet"): ["print", "--quiet"],
    ("analyze", "--keep-going"): ["allows", "--keep-going"],  # base: a broken curve file
    ("properties", "--keep-going"): ["allows", "--keep-going"],
    ("fit", "--keep-going"): ["allows", "--keep-going"],
    ("review", "--keep-going"): ["allows", "--keep-going"],
    ("inspect", "--manifest"): ["--manifest", "{imanifest}"],
    ("inspect", "--columns"): ["--columns", "force=force_N"],
    ("inspect", "--units"): ["--units", "force=kN"],
    ("inspect", "--block"): ["--block", "1"],
    # where the work runs, never what it computes: the same files ("same"), or refused
    ("analyze", "--jobs"): ["same", "--jobs", "2"],
    ("analyze", "--scheduler"): ["refused", "--scheduler", "localhost"],
    ("fit", "--jobs"): ["same", "--jobs", "2"],
    ("fit", "--scheduler"): ["refused", "--scheduler", "localhost"],
    ("plan", "--jobs"): ["same", "--jobs", "2"],
    ("plan", "--scheduler"): ["refused", "--scheduler", "localhost"],
    ("docs", "--schema"): ["print", "--schema", "fit"],
}

#: probes run on another base: the repeated-measures ones need a subject seen at two rates
PROBE_BASE: dict[tuple[str, str], list[str]] = {
    ("analyze", "--independent"): ["analyze", "{rstudy}/study.toml"],
    ("stats", "--independent"): ["stats", "{rtable}", "--group-by", "strain_rate_per_s"],
    ("analyze", "--keep-going"): ["analyze", "{bstudy}/study.toml"],
    ("properties", "--keep-going"): ["properties", "{bstudy}/study.toml", "--out", "p.csv"],
    ("fit", "--keep-going"): ["fit", "{bstudy}/study.toml", "--starts", "1"],
    ("review", "--keep-going"): ["review", "{bstudy}/study.toml"],
}

#: "unlocks" probes: a file of the set's names that no ligfit-outputs.json lists, in the
#: default output folder, makes the base refuse (exit 2); the option lets the run replace it
FOREIGN = {"analyze": "ligfit-out/fit.json", "stats": "ligfit-stats/dunn.csv",
           "validate": "ligfit-validation/validation.csv"}

#: the base command of each probe (``{study}``, ``{fit}``: files made once per module)
BASE: dict[str, list[str]] = {
    "analyze": ["analyze", "{study}/study.toml"],
    "stats": ["stats", "{table}", "--group-by", "strain_rate_per_s"],
    "properties": ["properties", "{study}/study.toml", "--out", "p.csv"],
    "review": ["review", "{study}/study.toml"],
    "inspect": ["inspect", "{study}/curves/S2.csv"],
    "fit": ["fit", "{study}/study.toml", "--starts", "1"],
    "predict": ["predict", "{fit}", "--strain-rate", "0.01"],
    "validate": ["validate", "{fit}", "{study}/study.toml"],
    "export opensim": ["export", "opensim", "{fit}", "--strain-rate", "0.01", "--area-mm2",
                       "50", "--length-mm", "30", "--out", "m.osim"],
    "plan": ["plan", "{pfit}", "--rates", "0.01,0.1", "--strain", "0.1", "--draws", "100",
             "--out", "plan.csv"],
    "docs": ["docs"],
}


def test_every_option_has_a_probe():
    found = {(" ".join(path), opt) for path, opt in _options(build_parser())
             if opt not in INFORMATIONAL}
    # demo has exactly analyze's options (one builder, pipeline_opts): probed through analyze
    demo = {o for c, o in found if c == "demo"}
    assert demo == {o for c, o in found if c == "analyze"}
    assert found - {(c, o) for c, o in found if c == "demo"} == set(OPTION_PROBES)


@pytest.fixture(scope="module")
def inputs(tmp_path_factory: pytest.TempPathFactory) -> dict[str, str]:
    root = tmp_path_factory.mktemp("inputs")
    study = root / "study"
    write_tiny_study(study)
    (study / "overrides.csv").write_text("specimen,linear_start_mm,linear_end_mm,zero_mm,"
                                         "failure_mm,exclude\nS1,,,,,a slipped grip\n")
    fit = root / "fit.json"
    assert main(["fit", str(study / "study.toml"), "--out", str(fit), "--quiet",
                 "--starts", "1"]) == 0
    table = root / "properties.csv"
    assert main(["properties", str(study / "study.toml"), "--out", str(table),
                 "--quiet"]) == 0
    pfit = root / "pfit.json"
    assert main(["fit", str(study / "study.toml"), "--out", str(pfit), "--quiet",
                 "--starts", "1", "--population"]) == 0
    rstudy = root / "rstudy"  # subjects A and B, each at both rates
    write_tiny_study(rstudy)
    sheet = (rstudy / "specimens.csv").read_text().splitlines()
    (rstudy / "specimens.csv").write_text("\n".join(
        [sheet[0] + ",subject"] + [row + f",{'AB'[i % 2]}" for i, row in
                                   enumerate(sheet[1:])]) + "\n")
    rtable = root / "rproperties.csv"
    assert main(["properties", str(rstudy / "study.toml"), "--out", str(rtable),
                 "--quiet"]) == 0
    bstudy = root / "bstudy"  # S4's curve file holds no numbers
    write_tiny_study(bstudy)
    (bstudy / "curves" / "S4.csv").write_text("not a curve\n")
    imanifest = root / "import.toml"  # [import] settings for inspect --manifest
    imanifest.write_text(f'[study]\nsheet = "{study / "specimens.csv"}"\n'
                         '[import]\nsign = "flip"\n')
    return {"study": str(study), "fit": str(fit), "table": str(table), "pfit": str(pfit),
            "rstudy": str(rstudy), "rtable": str(rtable), "bstudy": str(bstudy),
            "imanifest": str(imanifest)}


def _volatile(name: str, data: bytes) -> bytes:
    """Drop what differs between identical runs (time, the command line itself)."""
    if name.endswith(".json"):
        d = json.loads(data)
        if isinstance(d, dict):
            for k in ("time", "command"):
                d.pop(k, None)
        return json.dumps(d, sort_keys=True).encode()
    return data


_BASE_RUNS: dict[str, tuple[int, dict[str, bytes], str]] = {}


def _run(cwd: Path, argv: list[str], monkeypatch: pytest.MonkeyPatch,
         capsys: pytest.CaptureFixture[str]) -> tuple[int, dict[str, bytes], str, str]:
    """Exit code, the files written (under ``cwd``), standard output and standard error."""
    cwd.mkdir(parents=True, exist_ok=True)
    monkeypatch.chdir(cwd)
    capsys.readouterr()
    try:
        code = main(argv)
    except SystemExit as exc:  # argparse refuses a bad value itself
        code = int(exc.code or 0)
    out, err = capsys.readouterr()
    files = {str(p.relative_to(cwd)): _volatile(p.name, p.read_bytes())
             for p in sorted(cwd.rglob("*")) if p.is_file()}
    return code, files, out, err


@pytest.mark.slow
@pytest.mark.parametrize("probe", sorted(OPTION_PROBES), ids=lambda p: f"{p[0]} {p[1]}")
def test_every_option_changes_the_outputs_or_is_refused(probe, inputs, tmp_path, monkeypatch,
                                                        capsys, no_figures):
    """The outputs are the files written and standard output (properties, predict and
    inspect write there without --out); a ``print`` probe changes only what is printed."""
    command, option = probe
    extra = [x.format(**inputs) for x in OPTION_PROBES[probe]]
    kind = extra.pop(0) if extra[0] in ("print", "refused", "unlocks", "allows", "same") \
        else "files"
    base = [x.format(**inputs) for x in PROBE_BASE.get(probe, BASE[command])]
    if kind == "allows":  # the base is refused; the option makes the same run go through
        code0, _, _, err0 = _run(tmp_path / "base", base, monkeypatch, capsys)
        code1, files1, _, err1 = _run(tmp_path / "probe", base + extra, monkeypatch, capsys)
        assert (code0, code1) == (2, 0), (err0, err1)
        assert files1
        return
    if kind == "unlocks":
        for where in ("base", "probe"):
            foreign = tmp_path / where / FOREIGN[command]
            foreign.parent.mkdir(parents=True)
            foreign.write_text("a file of the user's\n")
        monkeypatch.chdir(tmp_path / "base")
        code0 = main(base)
        monkeypatch.chdir(tmp_path / "probe")
        code1 = main(base + extra)
        err = capsys.readouterr().err
        assert (code0, code1) == (2, 0), err
        assert (tmp_path / "base" / FOREIGN[command]).read_text() == "a file of the user's\n"
        assert (tmp_path / "probe" / FOREIGN[command]).read_text() != "a file of the user's\n"
        return
    key = " ".join(base)
    if key not in _BASE_RUNS:  # each base command runs once per session
        _BASE_RUNS[key] = _run(tmp_path / "base", base, monkeypatch, capsys)
    code0, files0, out0, err0 = _BASE_RUNS[key]
    assert code0 == 0, err0
    if option in base:  # the probe replaces the base's own value
        i = base.index(option)
        base = base[:i] + base[i + 2:]
    code1, files1, out1, err1 = _run(tmp_path / "probe", base + extra, monkeypatch, capsys)
    if kind == "refused":
        assert code1 == 2 and "error: " in err1, err1
        assert err1.count("\n") <= 2 and "Traceback" not in err1
        assert not files1  # nothing half-written
        return
    assert code1 == 0, err1
    if kind == "same":  # how, not what: the same files and the same printout
        assert (files1, out1) == (files0, out0)
    elif kind == "print":
        assert files1 == files0 and (out1, err1) != (out0, err0)
    else:
        assert (files1, out1) != (files0, out0)


# --- every number bounded (issue 37) --------------------------------------------------------

#: options whose text carries numbers that a setting converts (its range applies)
NUMBERS_IN_TEXT = {"--fix": ("fit", "parameters"), "--bound": ("fit", "parameters"),
                   "--weight": ("fit", "weights")}


def _numeric_annotation(annotation: object) -> bool:
    return bool(re.search(r"\b(int|float|ParameterSetting)\b", str(annotation)))


def _bounded(rng: Any) -> bool:
    import math

    return bool(rng.elsewhere) or (math.isfinite(rng.lo) and math.isfinite(rng.hi)
                                   and rng.lo < rng.hi)


def test_every_numeric_setting_declares_a_finite_range():
    from dataclasses import fields

    from ligfit.core.settings import SECTIONS, StatsSettings, ValidationSettings

    missing = []
    for record in (*SECTIONS.values(), StatsSettings, ValidationSettings):
        for f in fields(record):
            if not _numeric_annotation(f.type):
                continue
            rng = getattr(f.metadata.get("conv"), "range", None)
            if rng is None or not _bounded(rng):
                missing.append(f"{record.__name__}.{f.name}")
    assert not missing, f"numeric settings without a finite declared range: {missing}"


def _typed_actions(parser: argparse.ArgumentParser, path: tuple[str, ...] = ()
                   ) -> list[tuple[tuple[str, ...], argparse.Action]]:
    out = []
    for a in parser._actions:
        if isinstance(a, argparse._SubParsersAction):
            for name, sub in a.choices.items():
                out += _typed_actions(sub, (*path, name))
        elif a.option_strings:
            out.append((path, a))
    return out


def test_every_numeric_option_declares_a_finite_range_in_the_settings_layer():
    """An option is numeric when it has a type, or when its probe's value is a number; each
    must take its converter (and range) from ligfit.core.settings.OPTIONS, or carry its numbers
    in text that a ranged setting converts (NUMBERS_IN_TEXT)."""
    from ligfit.core.settings import OPTIONS, field_range
    from ligfit.core.settings import SECTIONS as RECORDS

    bad, used = [], set()
    for path, a in _typed_actions(build_parser()):
        opt = max(a.option_strings, key=len)
        probe = OPTION_PROBES.get((" ".join(path), opt), [])
        numeric_probe = any(re.fullmatch(r"-?[\d.]+(e-?\d+)?(,[\d.]+)*", v) for v in probe[1:])
        if a.type is None and not numeric_probe:
            continue
        if opt in NUMBERS_IN_TEXT:
            section, key = NUMBERS_IN_TEXT[opt]
            rng = field_range(RECORDS[section], key)
            if rng is None or not _bounded(rng):
                bad.append(f"{' '.join(path)} {opt}")
            continue
        rng = getattr(a.type, "range", None)
        if rng is None or opt not in OPTIONS or rng != OPTIONS[opt].range or not _bounded(rng):
            bad.append(f"{' '.join(path)} {opt}")
        used.add(opt)
    assert not bad, f"numeric options without a range declared in ligfit.core.settings: {bad}"
    assert used == set(OPTIONS)  # no declared option left unused


@pytest.mark.parametrize(("where", "argv", "words"), [
    ("manifest", None, ["smoothing_points = 1000000000", "[0, 100000]"]),
    ("option", ["plan", "{fit}", "--rates", "0.01,0.1", "--strain", "0.1", "--draws",
                "1000000000"], ["--draws", "[100, 100000]"]),
    ("option", ["predict", "{fit}", "--strain-rate", "0.1", "--points", "1000000000"],
     ["--points", "[2, 1000000]"]),
    ("option", ["fit", "{study}", "--starts", "1000000000"], ["--starts", "[1, 100]"]),
    ("option", ["fit", "{study}", "--bootstrap", "1000000000"],
     ["--bootstrap", "0 or a whole number in [20, 10000]"]),
])
def test_a_huge_number_is_refused_at_once_naming_its_range(tmp_path, where, argv, words):
    """Before: smoothing_points = 1e9 ended in 'internal error (MemoryError)' and plan
    --draws 1e9 ran until killed.  A fresh process, with a timeout: the refusal must come
    before any computation (the run used to hang)."""
    import subprocess
    import sys

    study = write_tiny_study(tmp_path, n=20)
    fit = tmp_path / "FIT.json"
    fit.write_text("{}")  # never read: the option is refused while the line is parsed
    if where == "manifest":
        study.write_text(study.read_text() + "[analysis]\nsmoothing_points = 1000000000\n")
        argv = ["analyze", "{study}", "--out", str(tmp_path / "out")]
    argv = [a.format(study=study, fit=fit) for a in argv]
    p = subprocess.run([sys.executable, "-m", "ligfit", *argv], capture_output=True,
                       text=True, timeout=120, env={**__import__("os").environ,
                                                    "MPLBACKEND": "Agg"})
    assert p.returncode == 2, p.stderr
    assert all(w in p.stderr for w in words), p.stderr
    assert len(p.stderr.strip().splitlines()) == 1, p.stderr
    assert not (tmp_path / "out").exists()


def test_the_docs_list_every_range_as_the_settings_layer_declares_it():
    from ligfit.core.settings import ranges_markdown

    text = (ROOT / "src" / "ligfit" / "docs" / "file-formats.md").read_text(encoding="utf-8")
    assert ranges_markdown() in text
