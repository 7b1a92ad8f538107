from __future__ import annotations

import os
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parent.parent
FIXTURES = Path(__file__).parent / "fixtures"
VENDOR = FIXTURES / "vendor-samples"  # real exports copied unchanged with their licences
PUBLISHED = ROOT / "src" / "ligfit" / "data"


def fixture_curve() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The known curve every fixture in tests/fixtures encodes (see its README)."""
    t = np.round(np.arange(0, 30, 0.5), 3)
    x = np.round(0.1 * t, 5)
    F = np.where(x < 1.0, 50 * x**2, 100 * x - 50)
    F[-5:] = F[-6] * 0.05
    return t, x, F


def run_cli(*args: str, cwd: Path | None = None) -> tuple[int, str, str]:
    """Run ``ligfit ARGS`` in this process (``ligfit.cli.main``) and return (exit code,
    stdout, stderr).

    In-process: the command's own code, messages and exit code, without a fresh interpreter's
    1 s of imports per call.  Figures are drawn here, not in the helper process
    (``LIGFIT_JOBS=1`` unless the test sets it; tests/test_parallel.py proves the helper
    gives the same files).  What only a fresh process shows (exit codes of the installed
    command, signals, start-up imports, the helper) is run with :func:`run_cli_process`.
    """
    import contextlib
    import io

    from ligfit.cli import main

    out, err = io.StringIO(), io.StringIO()
    saved = {k: os.environ.get(k) for k in ("MPLBACKEND", "LIGFIT_JOBS")}
    here = os.getcwd()
    try:
        os.environ.setdefault("MPLBACKEND", "Agg")
        os.environ.setdefault("LIGFIT_JOBS", "1")  # a test may set its own
        if cwd is not None:
            os.chdir(cwd)
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            try:
                code = main(list(args))
            except SystemExit as exc:  # argparse: --help, --version, a usage error
                code = exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 2)
    finally:
        os.chdir(here)
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v
    return code, out.getvalue(), err.getvalue()


def run_cli_process(*args: str, cwd: Path | None = None) -> tuple[int, str, str]:
    """Run the installed CLI as a user would (a fresh interpreter, ``python -m ligfit``)."""
    import subprocess

    p = subprocess.run([sys.executable, "-m", "ligfit", *args], capture_output=True, text=True,
                       cwd=cwd, env={**os.environ, "MPLBACKEND": "Agg"}, timeout=600)
    return p.returncode, p.stdout, p.stderr


@pytest.fixture(scope="session")
def demo_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The demo pipeline's output (figures in PNG, SVG and PDF), run once per test session
    through the CLI."""
    out = tmp_path_factory.mktemp("demo") / "out"
    code, _, err = run_cli_process("demo", "--out", str(out), "--quiet", "--figures",
                                   "png,svg,pdf")
    assert code == 0, err
    return out


@pytest.fixture(scope="session")
def demo_analysis() -> object:
    """The demo's AnalysisOutput (ligfit.pipeline.run on the bundled SYNTHETIC study),
    computed once per test session."""
    from ligfit.core.threads import single_blas_thread
    from ligfit.datasets.demo import demo_study_path
    from ligfit.pipeline import run

    with single_blas_thread():
        return run(demo_study_path())
