"""The contract matrix: every registered model × every fit mode × every consumer of FIT.json.

Generated from the registries (``ligfit.models.REGISTRY``, ``ligfit.core.constants.FIT_MODES``):
a model or mode added later is in the matrix without editing this file.  Each cell fits the
SYNTHETIC tiny study (tests/tiny_study.py) once (cached per module) and runs one consumer
through the CLI in this process.  A cell either works — its output checked against what it
must be (the curve the API predicts, intervals holding their value, a parseable .osim) — or
is refused with exit 2 and one of the sentences of :data:`REFUSALS` / :data:`FIT_REFUSALS`,
which the test asserts.  Exit 1 (an internal error) or an unlisted message fails the cell.
"""

from __future__ import annotations

import csv
import json
import math
import re
import xml.etree.ElementTree as ET
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from ligfit.core.constants import FIT_MODES
from ligfit.models import REGISTRY

from .conftest import run_cli
from .tiny_study import write_tiny_study

pytestmark = pytest.mark.slow  # 20 fits of a few seconds each (cached per module)

#: fits that cannot be made, in words (exit 2): a population fit of a model without
#: per-specimen scale parameters; a qlv-fung fit whose spectrum limits meet
FIT_REFUSALS = (
    r"a population fit \(--population, \[fit\] population = true\) of \S+ is not possible: "
    r"ligfit declares no per-specimen scale parameter for it",
    r"qlv-fung: tau1_s must be below tau2_s; .* \(in a fit: the data do not separate the "
    r"spectrum's two limits",
)
#: consumers that refuse a fit they cannot use, in words (exit 2)
REFUSALS: dict[str, tuple[str, ...]] = {
    "band": (r"--band needs a population fit \(ligfit fit --population\)",
             r"the population band does not hold the fit's own curve .*: its draws are ruled "
             r"by .*, which the data do not determine"),
    "plan": (r"needs a population fit", r"population fit \(ligfit fit --population\)",
             r"ligfit plan needs a model whose per-specimen scale parameters enter the stress "
             r"linearly and without memory"),
}

RATE = "0.05"


@pytest.fixture(scope="module")
def study(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return write_tiny_study(tmp_path_factory.mktemp("matrix"), n=25)


@pytest.fixture(scope="module")
def history(study: Path) -> Path:
    """A SYNTHETIC ramp-and-hold: 3 mm in 6 s, held to 12 s."""
    t = np.linspace(0.0, 12.0, 61)
    x = np.minimum(t / 6.0, 1.0) * 3.0
    p = study.parent / "history.csv"
    p.write_text("time_s,elongation_mm\n" + "".join(f"{a:.4f},{b:.4f}\n"
                                                     for a, b in zip(t, x, strict=True)))
    return p


@pytest.fixture(scope="module")
def fits(study: Path) -> Callable[[str, str], tuple[int, str, Path]]:
    """(exit code, stderr, FIT.json) of a model in a mode, fitted at first use."""
    cache: dict[tuple[str, str], tuple[int, str, Path]] = {}

    def get(model: str, mode: str) -> tuple[int, str, Path]:
        if (model, mode) not in cache:
            out = study.parent / f"fit-{model}-{mode}.json"
            code, _, err = run_cli("fit", str(study), "--model", model, *FIT_MODES[mode],
                                   "--starts", "1", "--out", str(out), "--quiet")
            cache[model, mode] = (code, err, out)
        return cache[model, mode]
    return get


def _rows(text: str) -> list[dict[str, str]]:
    return list(csv.DictReader(line for line in text.splitlines() if line.strip()))


def _predict(fit: Path, tmp: Path, study: Path, history: Path) -> tuple[int, str, str, Any]:
    code, out, err = run_cli("predict", str(fit), "--strain-rate", RATE, "--points", "21",
                             "--quiet")

    def check() -> None:
        from ligfit.fitting import FitResult

        rows = _rows(out)
        assert len(rows) == 21
        from ligfit.predict.forecast import predict

        res = FitResult.from_json(fit)
        pred = predict(res, float(RATE), n=21)
        force = np.array([float(r["force_N"]) for r in rows])
        assert np.allclose(force, pred.force_N, rtol=1e-6, atol=1e-9)
    return code, out, err, check


def _history(fit: Path, tmp: Path, study: Path, history: Path) -> tuple[int, str, str, Any]:
    code, out, err = run_cli("predict", str(fit), "--history", str(history), "--quiet")

    def check() -> None:
        rows = _rows(out)
        assert len(rows) == 61
        f = np.array([float(r["force_N"]) for r in rows])
        assert np.isfinite(f).all()
        assert f[30] > f[0]  # the ramp loads the ligament
    return code, out, err, check


def _validate(fit: Path, tmp: Path, study: Path, history: Path) -> tuple[int, str, str, Any]:
    out_dir = tmp / "validation"
    code, out, err = run_cli("validate", str(fit), str(study), "--out", str(out_dir),
                             "--quiet")

    def check() -> None:
        rows = list(csv.DictReader((out_dir / "validation.csv").open()))
        assert rows
        nrmse = [float(r["nrmse"]) for r in rows if r.get("nrmse")]
        assert nrmse and all(math.isfinite(v) and v >= 0 for v in nrmse)
    return code, out, err, check


def _export(fit: Path, tmp: Path, study: Path, history: Path) -> tuple[int, str, str, Any]:
    osim = tmp / "model.osim"
    code, out, err = run_cli("export", "opensim", str(fit), "--strain-rate", RATE,
                             "--area-mm2", "50", "--length-mm", "30", "--out", str(osim),
                             "--quiet")

    def check() -> None:
        root = ET.parse(osim).getroot()
        assert root.tag == "OpenSimDocument"
    return code, out, err, check


def _band(fit: Path, tmp: Path, study: Path, history: Path) -> tuple[int, str, str, Any]:
    code, out, err = run_cli("predict", str(fit), "--strain-rate", RATE, "--points", "11",
                             "--band", "0.9", "--quiet")

    def check() -> None:
        rows = _rows(out)[1:]  # the first sample is the unloaded origin
        lo, f, hi = (np.array([float(r[k]) for r in rows])
                     for k in ("force_low_N", "force_N", "force_high_N"))
        assert (lo <= f * (1 + 1e-9)).all() and (f <= hi * (1 + 1e-9)).all()
    return code, out, err, check


def _plan(fit: Path, tmp: Path, study: Path, history: Path) -> tuple[int, str, str, Any]:
    table = tmp / "plan.csv"
    code, out, err = run_cli("plan", str(fit), "--rates", "0.01,0.1", "--strain", "0.1",
                             "--draws", "100", "--out", str(table), "--quiet")

    def check() -> None:
        rows = list(csv.DictReader(table.open()))
        assert rows
        power = [float(r["power"]) for r in rows]
        assert all(0.0 <= p <= 1.0 for p in power)
    return code, out, err, check


def _from_json(fit: Path, tmp: Path, study: Path, history: Path) -> tuple[int, str, str, Any]:
    from ligfit.fitting import FitResult

    res = FitResult.from_json(fit)
    d = json.loads(fit.read_text())

    def check() -> None:
        assert res.model.name == d["model"]
        assert {k: p.value for k, p in res.parameters.items()} == \
            {k: p["value"] for k, p in d["parameters"].items()}
        again = json.loads(res.to_json())
        assert again["parameters"] == d["parameters"]
    return 0, "", "", check


def _report(fit: Path, tmp: Path, study: Path, history: Path) -> tuple[int, str, str, Any]:
    from ligfit.fitting import FitResult
    from ligfit.report.text import fit_report

    res = FitResult.from_json(fit)
    text = fit_report(res)

    def check() -> None:
        assert res.model.name in text
        for name in res.parameters:
            assert re.search(rf"\b{re.escape(name)}\b", text), name
    return 0, "", "", check


CONSUMERS: dict[str, Callable[..., tuple[int, str, str, Any]]] = {
    "predict": _predict, "predict-history": _history, "validate": _validate,
    "export-opensim": _export, "band": _band, "plan": _plan, "from_json": _from_json,
    "report": _report}

CELLS = [(m, mode, c) for m in sorted(REGISTRY) for mode in FIT_MODES for c in CONSUMERS]


@pytest.mark.parametrize(("model", "mode", "consumer"), CELLS,
                         ids=[f"{m}-{mode}-{c}" for m, mode, c in CELLS])
def test_contract(model: str, mode: str, consumer: str, fits: Any, study: Path,
                  history: Path, tmp_path: Path) -> None:
    code, err, fit = fits(model, mode)
    if code != 0:  # the fit itself cannot be made: refused in words, nothing written
        assert code == 2, err
        assert any(re.search(p, err) for p in FIT_REFUSALS), err
        assert not fit.exists()
        return
    code, out, err, check = CONSUMERS[consumer](fit, tmp_path, study, history)
    if code == 0:
        check()
        return
    assert code == 2, err
    assert err.startswith("ligfit: error: ") and len(err.strip().splitlines()) == 1, err
    assert any(re.search(p, err) for p in REFUSALS.get(consumer, ())), err
