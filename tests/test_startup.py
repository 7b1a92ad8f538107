"""Start-up: `ligfit --version` / `--help` and `import ligfit` load no numerical library;
the lazy public names still resolve; the CLI runs its commands with BLAS on one thread."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

SRC = str(Path(__file__).resolve().parents[1] / "src")
HEAVY = ("numpy", "scipy", "pandas", "matplotlib")


def _run(code: str) -> subprocess.CompletedProcess[str]:
    env = {**os.environ, "PYTHONPATH": SRC}
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          env=env, check=False, timeout=120)


@pytest.mark.parametrize("argv", [["--version"], ["--help"], ["fit", "--help"]])
def test_version_and_help_import_no_numerical_library(argv: list[str]) -> None:
    code = ("import sys\nfrom ligfit.cli import main\n"
            f"try:\n    main({argv!r})\nexcept SystemExit as e:\n    assert e.code == 0, e.code\n"
            f"print(sorted(m for m in {HEAVY!r} if m in sys.modules))\n")
    r = _run(code)
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip().splitlines()[-1] == "[]", r.stdout


def test_python_m_ligfit_version_importtime_has_no_numpy() -> None:
    env = {**os.environ, "PYTHONPATH": SRC}
    r = subprocess.run([sys.executable, "-X", "importtime", "-m", "ligfit", "--version"],
                       capture_output=True, text=True, env=env, check=False, timeout=120)
    assert r.returncode == 0
    assert r.stdout.strip() == "ligfit 0.1.0"
    imported = {line.split("|")[-1].strip() for line in r.stderr.splitlines() if "|" in line}
    assert "ligfit.cli" in imported  # the import log is what we think it is
    assert not imported & set(HEAVY), sorted(imported & set(HEAVY))


@pytest.mark.slow
def test_every_public_name_is_importable_and_lazy() -> None:
    import ligfit

    code = ("import sys, ligfit\nassert 'numpy' not in sys.modules\n"
            "names = [n for n in ligfit.__all__ if getattr(ligfit, n) is None]\n"
            "from ligfit import DeVitaSlaughter, fit, simulate\n"
            "import ligfit.models.loading as s\n"
            "assert s is simulate and callable(simulate), s\n"
            "print(names, 'numpy' in sys.modules)\n")
    r = _run(code)
    assert r.returncode == 0, r.stderr
    assert r.stdout.split() == ["[]", "True"]
    assert set(ligfit.__all__) <= set(dir(ligfit))
    with pytest.raises(AttributeError):
        _ = ligfit.no_such_name  # type: ignore[attr-defined]


def test_single_blas_thread_limits_and_restores() -> None:
    threadpoolctl = pytest.importorskip("threadpoolctl")
    import scipy.linalg  # noqa: F401  (both BLAS copies loaded before counting)

    import ligfit

    before = [i["num_threads"] for i in threadpoolctl.threadpool_info()
              if i["user_api"] == "blas"]
    with ligfit.single_blas_thread():
        inside = [i["num_threads"] for i in threadpoolctl.threadpool_info()
                  if i["user_api"] == "blas"]
    after = [i["num_threads"] for i in threadpoolctl.threadpool_info()
             if i["user_api"] == "blas"]
    assert inside and all(n == 1 for n in inside)
    assert after == before


def test_cli_model_names_are_the_registered_models() -> None:
    from ligfit.cli import MODEL_NAMES
    from ligfit.models import REGISTRY

    assert sorted(MODEL_NAMES) == sorted(REGISTRY)


def test_command_blas_limit_reaches_libraries_loaded_later() -> None:
    # a fresh process: the limit is set before numpy/scipy load their BLAS, and the user's
    # own OPENBLAS_NUM_THREADS is restored afterwards
    code = ("import os, sys\nos.environ.pop('OPENBLAS_NUM_THREADS', None)\n"
            "from ligfit.core.threads import blas_limit_for_command\n"
            "with blas_limit_for_command():\n"
            "    assert 'numpy' not in sys.modules\n"
            "    import numpy, scipy.linalg, threadpoolctl\n"
            "    n = [i['num_threads'] for i in threadpoolctl.threadpool_info()\n"
            "         if i['user_api'] == 'blas']\n"
            "print(n, os.environ.get('OPENBLAS_NUM_THREADS'))\n")
    r = _run(code)
    assert r.returncode == 0, r.stderr
    counts, env = r.stdout.rsplit(" ", 1)
    assert env.strip() == "None"
    assert counts.startswith("[1") and set(counts.strip("[]").split(", ")) == {"1"}, counts


@pytest.mark.slow
def test_an_analysis_of_ordinary_curves_imports_neither_scipy_stats_nor_signal() -> None:
    # importing scipy.stats (scipy.signal loads it too) costs 0.33-0.4 s per process, a
    # tenth of `ligfit demo`: ligfit.stats.distributions, the direct/numpy Savitzky-Golay path and
    # the exact fast path of cycle_tops keep the demo clear of both
    code = ("import sys\nfrom ligfit.datasets.demo import demo_study_path\n"
            "from ligfit.pipeline import run\nfrom ligfit.output.write import analysis_files\n"
            "analysis_files(run(demo_study_path()))\n"
            "print(sorted(m for m in ('scipy.stats', 'scipy.signal') if m in sys.modules))\n")
    r = _run(code)
    assert r.returncode == 0, r.stderr[-2000:]
    assert r.stdout.strip().splitlines()[-1] == "[]", r.stdout
