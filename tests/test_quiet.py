"""``--quiet`` means one line or none: every command that has it prints at most one line on
standard error (the first warning and how many more, or the error), and on standard output
only the data asked for (a CSV without --out) or, for ``plan``, its one-line result.

The SYNTHETIC tiny study (tests/tiny_study.py); a QLV fit gives several warnings (too few
specimens for its parameters), which --quiet says in one line.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from .conftest import run_cli
from .tiny_study import write_tiny_study

pytestmark = pytest.mark.slow  # ten commands run twice, three QLV fits (~40 s)


@pytest.fixture(scope="module")
def lab(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    d = tmp_path_factory.mktemp("quiet")
    study = write_tiny_study(d, n=25)
    pfit = d / "pfit.json"
    code, _, err = run_cli("fit", str(study), "--starts", "1", "--population", "--out",
                           str(pfit), "--quiet")
    assert code == 0, err
    props = d / "props.csv"
    assert run_cli("properties", str(study), "--out", str(props), "--quiet")[0] == 0
    return {"study": study, "pfit": pfit, "props": props, "d": d}


COMMANDS = {
    "fit-qlv": ["fit", "{study}", "--model", "qlv", "--starts", "1", "--out", "{d}/q.json"],
    "fit-population": ["fit", "{study}", "--starts", "1", "--population", "--out",
                       "{d}/p.json"],
    "properties": ["properties", "{study}", "--out", "{d}/p.csv"],
    "predict": ["predict", "{pfit}", "--strain-rate", "0.05", "--band", "0.9", "--points",
                "21", "--out", "{d}/c.csv"],
    "validate": ["validate", "{pfit}", "{study}", "--out", "{d}/val"],
    "export": ["export", "opensim", "{pfit}", "--strain-rate", "0.05", "--area-mm2", "50",
               "--length-mm", "30", "--out", "{d}/m.osim"],
    "plan": ["plan", "{pfit}", "--rates", "0.01,0.1", "--strain", "0.1", "--draws", "100"],
    "review": ["review", "{study}", "--out", "{d}/rev"],
    "stats": ["stats", "{props}", "--group-by", "strain_rate_per_s", "--no-figures",
              "--out", "{d}/st"],
}


@pytest.mark.parametrize("name", list(COMMANDS))
def test_quiet_is_one_line_or_none(lab: dict[str, Path], name: str) -> None:
    argv = [a.format(**{k: str(v) for k, v in lab.items()}) for a in COMMANDS[name]]
    code, out, err = run_cli(*argv, "--quiet")
    assert code == 0, err
    assert len(err.strip().splitlines()) <= 1, err
    assert len(out.strip().splitlines()) <= 1, out
    if name in ("fit-qlv", "plan"):  # the loud run says more: the quiet one held it back
        loud = run_cli(*argv)
        assert loud[0] == 0
        assert len((loud[1] + loud[2]).strip().splitlines()) > 1


def test_plan_quiet_gives_its_result_in_one_line(lab: dict[str, Path]) -> None:
    code, out, err = run_cli("plan", str(lab["pfit"]), "--rates", "0.01,0.1", "--strain",
                             "0.1", "--draws", "100", "--quiet")
    assert code == 0, err
    assert out.startswith("plan: ") and "specimens per rate" in out and "power 0.8" in out
    loud = run_cli("plan", str(lab["pfit"]), "--rates", "0.01,0.1", "--strain", "0.1",
                   "--draws", "100")[1]
    n = out.split("plan: ")[1].split(" ")[0]
    assert f"independent design: {n} specimens per rate" in loud or n == "more"


def test_the_warnings_a_quiet_run_holds_are_counted(lab: dict[str, Path]) -> None:
    argv = ["fit", str(lab["study"]), "--model", "qlv", "--starts", "1", "--out",
            str(lab["d"] / "q2.json")]
    loud = [ln for ln in run_cli(*argv)[2].splitlines() if "warning:" in ln]
    err = run_cli(*argv, "--quiet")[2]
    if len(loud) > 1:
        assert err.strip() == f"{loud[0]} (and {len(loud) - 1} more warning" \
            f"{'s' if len(loud) > 2 else ''}: run without --quiet to see them)"


def test_a_sized_computation_announces_its_size_unless_quiet(lab: dict[str, Path]) -> None:
    argv = ["plan", str(lab["pfit"]), "--rates", "0.01,0.1", "--strain", "0.1", "--draws",
            "150"]
    assert "plan: 150 simulated studies" in run_cli(*argv)[2]
    assert "simulated studies" not in run_cli(*argv, "--quiet")[2]
    code, _, err = run_cli("predict", str(lab["pfit"]), "--strain-rate", "0.05", "--points",
                           "31", "--out", str(lab["d"] / "c31.csv"))
    assert code == 0 and "predict: 31 samples (--points)" in err
