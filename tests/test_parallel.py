"""The helper process of ``analyze``/``demo`` (ligfit.core.parallel): same files, errors and
warnings as without it."""

from __future__ import annotations

import os
import subprocess
import sys
import warnings
from concurrent.futures.process import BrokenProcessPool
from pathlib import Path

import pytest

from ligfit.core.errors import ExtrapolationWarning, InputFileError, LigfitError
from ligfit.core.parallel import Helper, helper, jobs_setting

from .conftest import run_cli


def raise_input_error(path: str) -> None:
    """A task that fails as bad input does (an error whose __init__ takes three arguments)."""
    raise InputFileError(path, "the force column holds text", "fix row 3")


def warn_and_return(x: float) -> float:
    warnings.warn(f"rate {x:g} 1/s is outside the fitted rates", ExtrapolationWarning,
                  stacklevel=1)
    return 2 * x


def process_id() -> int:
    return os.getpid()


def pid_after(seconds: float) -> int:
    import time

    time.sleep(seconds)
    return os.getpid()


@pytest.mark.slow
def test_demo_files_are_identical_with_and_without_the_helper(demo_dir: Path,
                                                             tmp_path: Path) -> None:
    # demo_dir ran with the helper (the default on this >= 2-core machine); run it without
    out = tmp_path / "serial"
    p = subprocess.run([sys.executable, "-m", "ligfit", "demo", "--out", str(out), "--quiet",
                        "--figures", "png,svg,pdf"], capture_output=True, text=True,
                       env={**os.environ, "LIGFIT_JOBS": "1", "MPLBACKEND": "Agg"},
                       timeout=600, check=False)
    assert p.returncode == 0, p.stderr
    a = sorted(f.relative_to(demo_dir) for f in demo_dir.rglob("*") if f.is_file())
    b = sorted(f.relative_to(out) for f in out.rglob("*") if f.is_file())
    assert a == b
    compared = 0
    for rel in a:
        if rel.name == "ligfit-outputs.json":  # carries the folder and the time
            continue
        assert (demo_dir / rel).read_bytes() == (out / rel).read_bytes(), rel
        compared += 1
    assert compared >= 30  # the tables, fit JSON, report, 24 PNGs and their SVG/PDF


def test_helper_runs_tasks_in_another_process() -> None:
    if (os.cpu_count() or 1) < 2:
        pytest.skip("one core: no helper")
    with helper(jobs=2) as h:
        assert h.active
        assert h.submit(process_id).result(take_back=False) != os.getpid()


@pytest.mark.slow
def test_an_error_in_the_helper_is_raised_in_the_caller_with_its_type() -> None:
    with helper(jobs=2) as h:
        task = h.submit(raise_input_error, "curves/S3.csv")
        with pytest.raises(InputFileError) as exc:
            task.result(take_back=False)
    assert str(exc.value) == "curves/S3.csv: the force column holds text; fix row 3"


def test_warnings_in_the_helper_reach_the_caller() -> None:
    with helper(jobs=2) as h:
        task = h.submit(warn_and_return, 10.0)
        with pytest.warns(ExtrapolationWarning, match="rate 10 1/s is outside"):
            assert task.result(take_back=False) == 20.0


class _BrokenFuture:
    def result(self) -> None:
        raise BrokenProcessPool("the helper died")


class _BrokenExecutor:
    submitted = 0

    def submit(self, *a: object, **k: object) -> _BrokenFuture:
        self.submitted += 1
        return _BrokenFuture()

    def shutdown(self, *a: object, **k: object) -> None:
        pass


def test_a_broken_helper_is_replaced_by_computing_in_the_caller() -> None:
    ex = _BrokenExecutor()
    h = Helper(ex)
    try:  # take_back=False: the task does go to the broken helper, whose future fails
        assert h.submit(process_id).result(take_back=False) == os.getpid()
        assert ex.submitted == 1
    finally:
        h.close()
    assert Helper().submit(divmod, 7, 2).result() == (3, 1)  # no helper at all


def fail_if_odd(k: int) -> int:
    if k % 2:
        raise ValueError(f"task {k} failed")
    return k


def test_gather_returns_in_order_and_raises_the_first_error_in_list_order() -> None:
    # as a caller running the tasks in order would see it, though gather works from the end
    with helper(jobs=2) as h:
        assert h.gather([h.submit(fail_if_odd, k) for k in (0, 2, 4, 6)]) == [0, 2, 4, 6]
        tasks = [h.submit(fail_if_odd, k) for k in (0, 2, 3, 4, 5)]
        with pytest.raises(ValueError, match="task 3 failed"):
            h.gather(tasks)
        assert not h._queue  # nothing of that list is left for the helper


@pytest.mark.slow
def test_figures_are_drawn_under_the_callers_matplotlib_settings_in_both_processes(
        demo_analysis: object) -> None:
    # a notebook's style or rcParams must reach the helper: the same bytes with and without
    import matplotlib

    from ligfit.output.figures import analysis_figures

    if (os.cpu_count() or 1) < 2:
        pytest.skip("one core: no helper")
    with matplotlib.rc_context({"font.size": 13, "lines.linewidth": 2.5}):
        alone = analysis_figures(demo_analysis)  # type: ignore[arg-type]
        with helper(jobs=2) as h:
            shared = analysis_figures(demo_analysis, helper=h)  # type: ignore[arg-type]
    assert list(shared) == list(alone)
    assert all(shared[k] == alone[k] for k in alone), [k for k in alone
                                                       if shared[k] != alone[k]]


@pytest.mark.slow
def test_helper_process_ends_with_the_block() -> None:
    with helper(jobs=2) as h:
        procs = list(getattr(h._executor, "_processes", {}).values())
        h.submit(process_id).result(take_back=False)
    assert procs and all(not p.is_alive() for p in procs)


@pytest.mark.slow
def test_a_task_the_busy_helper_has_not_begun_is_taken_back_by_the_caller() -> None:
    # work sharing: the caller computes a queued task itself instead of waiting idle
    import time

    if (os.cpu_count() or 1) < 2:
        pytest.skip("one core: no helper")
    with helper(jobs=2) as h:
        busy = h.submit(pid_after, 1.5)
        queued = h.submit(process_id)
        while h._queue and h._queue[0] is busy:  # until the helper has taken the first
            time.sleep(0.01)
        t = time.perf_counter()
        assert queued.result() == os.getpid()  # taken back: computed here, at once
        assert time.perf_counter() - t < 1.0
        assert busy.result() != os.getpid()  # begun in the helper: its value from there
        waited = h.submit(process_id)
        assert waited.result(take_back=False) != os.getpid()


def test_jobs_setting(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("LIGFIT_JOBS", "1")
    assert jobs_setting() == 1
    with helper() as h:
        assert not h.active
    monkeypatch.setenv("LIGFIT_JOBS", "two")
    with pytest.raises(LigfitError, match="LIGFIT_JOBS must be a whole number"):
        jobs_setting()


@pytest.mark.slow
def test_cli_refuses_a_bad_jobs_setting(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("LIGFIT_JOBS", "two")
    code, _, err = run_cli("demo", "--out", str(tmp_path / "o"), "--quiet")
    assert code == 2
    assert "LIGFIT_JOBS must be a whole number" in err and "Traceback" not in err
    assert not (tmp_path / "o").exists()


@pytest.mark.slow
def test_helper_ends_when_its_parent_is_killed(tmp_path: Path) -> None:
    import signal
    import time

    if sys.platform == "win32":
        pytest.skip("SIGKILL")
    script = ("import os, sys, time\n"
              "from ligfit.core.parallel import helper\n"
              "with helper(jobs=2) as h:\n"
              "    print(h.submit(os.getpid).result(take_back=False), flush=True)\n"
              "    time.sleep(120)\n")
    p = subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.PIPE, text=True,
                         env={**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)})
    assert p.stdout is not None
    child = int(p.stdout.readline())
    os.kill(p.pid, signal.SIGKILL)
    p.wait()

    def alive(pid: int) -> bool:
        try:
            os.kill(pid, 0)
        except ProcessLookupError:
            return False
        # a zombie is gone for good; only a running helper counts
        stat = Path(f"/proc/{pid}/stat")
        return not (stat.exists() and stat.read_text().split()[2] == "Z")

    deadline = time.monotonic() + 10
    while alive(child) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert not alive(child), "the helper outlived its killed parent"
