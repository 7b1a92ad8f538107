"""The worker pool of every command that computes (ligfit.core.parallel, issue 39): the same
files, results, errors and warnings for every ``--jobs``, one BLAS thread per worker."""

from __future__ import annotations

import io
import os
import subprocess
import sys
import warnings
from concurrent.futures.process import BrokenProcessPool
from pathlib import Path

import numpy as np
import pytest

from ligfit.core.errors import ExtrapolationWarning, InputFileError, LigfitError
from ligfit.core.parallel import Pool, current, jobs_setting, pool, usable_cores

from .conftest import run_cli


def raise_input_error(path: str) -> None:
    """A task that fails as bad input does (an error whose __init__ takes three arguments,
    so that it cannot be rebuilt from its message alone)."""
    raise InputFileError(path, "the force column holds text", "fix row 3")


def warn_and_return(x: float) -> float:
    warnings.warn(f"rate {x:g} 1/s is outside the fitted rates", ExtrapolationWarning,
                  stacklevel=1)
    return 2 * x


def process_id(_: object = None) -> int:
    return os.getpid()


def pid_after(seconds: float) -> int:
    import time

    time.sleep(seconds)
    return os.getpid()


def blas_threads(_: object = None) -> list[int]:
    """The thread count of every BLAS library loaded where the task runs."""
    import numpy  # noqa: F401
    from threadpoolctl import threadpool_info

    return [d["num_threads"] for d in threadpool_info() if d.get("user_api") == "blas"]


def square(x: int) -> int:
    return x * x


def fail_if_odd(k: int) -> int:
    if k % 2:
        raise ValueError(f"task {k} failed")
    return k


def _compare_folders(a: Path, b: Path) -> int:
    """Assert two output folders hold the same files, byte for byte (ligfit-outputs.json,
    which records the folder, the command line and the time, aside); how many compared."""
    fa = sorted(f.relative_to(a) for f in a.rglob("*") if f.is_file())
    fb = sorted(f.relative_to(b) for f in b.rglob("*") if f.is_file())
    assert fa == fb
    n = 0
    for rel in fa:
        if rel.name == "ligfit-outputs.json":
            continue
        assert (a / rel).read_bytes() == (b / rel).read_bytes(), rel
        n += 1
    return n


def _ligfit(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "ligfit", *args], capture_output=True,
                          text=True, env={**os.environ, "MPLBACKEND": "Agg"}, timeout=900,
                          check=False)


# --- the guarantees, task by task ----------------------------------------------------------

def test_tasks_run_in_other_processes_and_come_back_in_order() -> None:
    with pool(jobs=3) as p:
        assert p.active and p.workers == 2 and p.kind == "processes"
        assert p.submit(process_id).result(take_back=False) != os.getpid()
        # 40 tasks: whichever process computes each, the list is in task order
        assert p.map(square, range(40)) == [k * k for k in range(40)]


def test_every_worker_computes_with_one_blas_thread() -> None:
    with pool(jobs=2) as p:
        threads = p.submit(blas_threads).result(take_back=False)
    assert threads and set(threads) == {1}


def test_an_error_in_a_worker_is_raised_in_the_caller_with_its_type_and_message() -> None:
    with pool(jobs=2) as p:
        task = p.submit(raise_input_error, "curves/S3.csv")
        with pytest.raises(InputFileError) as exc:
            task.result(take_back=False)
    assert str(exc.value) == "curves/S3.csv: the force column holds text; fix row 3"


def test_warnings_of_a_worker_reach_the_caller() -> None:
    with pool(jobs=2) as p:
        task = p.submit(warn_and_return, 10.0)
        with pytest.warns(ExtrapolationWarning, match="rate 10 1/s is outside"):
            assert task.result(take_back=False) == 20.0


def test_gathered_warnings_come_in_task_order_as_with_one_job() -> None:
    xs = [1.0, 2.0, 3.0, 4.0, 5.0, 6.0]
    for jobs in (1, 3):
        with pool(jobs=jobs) as p, warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            assert p.map(warn_and_return, xs) == [2 * x for x in xs]
        assert [str(w.message).split()[1] for w in caught] == ["1", "2", "3", "4", "5", "6"]


def test_gather_raises_the_first_error_in_list_order() -> None:
    # as a caller running the tasks in order would see it, though gather works from the end
    with pool(jobs=2) as p:
        assert p.gather([p.submit(fail_if_odd, k) for k in (0, 2, 4, 6)]) == [0, 2, 4, 6]
        with pytest.raises(ValueError, match="task 3 failed"):
            p.gather([p.submit(fail_if_odd, k) for k in (0, 2, 3, 4, 5)])
    with pytest.raises(ValueError, match="task 3 failed"):
        Pool().map(fail_if_odd, [0, 3, 5])


class _BrokenFuture:
    def result(self) -> None:
        raise BrokenProcessPool("the worker died")

    def cancel(self) -> bool:
        return False


class _BrokenExecutor:
    submitted = 0

    def submit(self, *a: object, **k: object) -> _BrokenFuture:
        self.submitted += 1
        return _BrokenFuture()

    def shutdown(self, *a: object, **k: object) -> None:
        pass


def test_a_broken_worker_is_replaced_by_computing_in_the_caller() -> None:
    ex = _BrokenExecutor()
    p = Pool(ex, workers=1, kind="processes")
    try:
        assert p.submit(process_id).result(take_back=False) == os.getpid()
        assert ex.submitted == 1
    finally:
        p.close()
    assert Pool().submit(divmod, 7, 2).result() == (3, 1)  # no workers at all


@pytest.mark.slow
def test_a_task_no_worker_has_begun_is_taken_back_by_the_caller() -> None:
    import time

    with pool(jobs=2) as p:
        busy = p.submit(pid_after, 1.5)
        fillers = [p.submit(pid_after, 0.5) for _ in range(3)]  # the call queue's slots
        queued = p.submit(process_id)
        time.sleep(0.3)
        t = time.perf_counter()
        assert queued.result() == os.getpid()  # not begun: computed here, at once
        assert time.perf_counter() - t < 0.5
        assert busy.result() != os.getpid()  # begun in the worker: its value from there
        del fillers


def test_a_step_finds_the_pool_of_its_run() -> None:
    assert not current().active
    with pool(jobs=2) as p:
        assert current() is p
        with pool(jobs=1) as inner:
            assert current() is inner
        assert current() is p
    assert not current().active


@pytest.mark.slow
def test_workers_end_with_the_block() -> None:
    with pool(jobs=3) as p:
        procs = list(getattr(p._executor, "_processes", {}).values())
        p.submit(process_id).result(take_back=False)
    assert len(procs) == 2 and all(not q.is_alive() for q in procs)


# --- how many ---------------------------------------------------------------------------------

def test_jobs_setting(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv("LIGFIT_JOBS", raising=False)
    if hasattr(os, "sched_getaffinity"):
        assert usable_cores() == len(os.sched_getaffinity(0))
    assert jobs_setting() == usable_cores()
    monkeypatch.setenv("LIGFIT_JOBS", "6")
    assert jobs_setting() == 6
    assert jobs_setting(3) == 3  # --jobs / [run] jobs win over the variable
    monkeypatch.setenv("LIGFIT_JOBS", "1")
    with pool() as p:
        assert not p.active
    for bad in ("two", "0", "-3", "100000"):
        monkeypatch.setenv("LIGFIT_JOBS", bad)
        with pytest.raises(LigfitError, match=r"LIGFIT_JOBS must be a whole number in \[1, "):
            jobs_setting()


def test_cli_refuses_a_bad_jobs_setting(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("LIGFIT_JOBS", "two")
    code, _, err = run_cli("demo", "--out", str(tmp_path / "o"), "--quiet")
    assert code == 2
    assert "LIGFIT_JOBS must be a whole number" in err and "Traceback" not in err
    assert not (tmp_path / "o").exists()
    code, _, err = run_cli("demo", "--out", str(tmp_path / "o"), "--jobs", "0")
    assert code == 2 and "--jobs" in err and "[1, 1024]" in err
    assert not (tmp_path / "o").exists()


def test_a_bad_run_section_is_refused_before_any_work(tmp_path: Path) -> None:
    (tmp_path / "s.csv").write_text("specimen,file,strain_rate_per_s,length_mm,area_mm2\n")
    m = tmp_path / "study.toml"
    m.write_text('[study]\nsheet = "s.csv"\n[run]\njobs = 0\n')
    code, _, err = run_cli("analyze", str(m), "--out", str(tmp_path / "o"))
    assert code == 2 and "[run]" in err and "jobs = 0" in err, err
    m.write_text('[study]\nsheet = "s.csv"\n[run]\nscheduler = "localhost"\n')
    code, _, err = run_cli("analyze", str(m), "--out", str(tmp_path / "o"))
    assert code == 2 and "scheduler" in err and "tcp://" in err, err
    assert not (tmp_path / "o").exists()


# --- progress -------------------------------------------------------------------------------

def slow_square(x: int) -> int:
    import time

    time.sleep(0.3)
    return x * x


def test_a_long_step_draws_a_progress_bar_on_a_terminal_only(
        monkeypatch: pytest.MonkeyPatch) -> None:
    import ligfit.core.progress as progress

    err = io.StringIO()
    monkeypatch.setattr(sys, "stderr", err)
    monkeypatch.setattr(progress, "terminal", lambda: True)
    assert Pool(progress=True).map(slow_square, range(5), desc="squares") == [0, 1, 4, 9, 16]
    assert "squares" in err.getvalue()  # past PROGRESS_DELAY_S: a bar
    err.truncate(0)
    Pool(progress=False).map(slow_square, range(5), desc="squares")  # --quiet
    monkeypatch.setattr(progress, "terminal", lambda: False)
    Pool(progress=True).map(slow_square, range(5), desc="squares")  # a pipe or a log file
    assert err.getvalue() == ""


def test_without_tqdm_a_long_step_runs_without_a_bar(monkeypatch: pytest.MonkeyPatch) -> None:
    import ligfit.core.progress as progress

    err = io.StringIO()
    monkeypatch.setattr(sys, "stderr", err)
    monkeypatch.setattr(progress, "terminal", lambda: True)
    monkeypatch.setitem(sys.modules, "tqdm", None)  # "import tqdm" raises ImportError
    assert progress.bar(total=5, desc="squares") is None
    assert Pool(progress=True).map(slow_square, range(5), desc="squares") == [0, 1, 4, 9, 16]
    assert err.getvalue() == ""


# --- whole computations: the same for every number of workers --------------------------------

def test_plan_is_the_same_for_every_number_of_workers(monkeypatch: pytest.MonkeyPatch) -> None:
    from ligfit.predict.plan import simulated_power

    plan_module = sys.modules["ligfit.predict.plan"]  # (ligfit.predict.plan: the function)

    basis = np.array([[1.0, 1.3]])
    mu, cov = np.zeros(1), np.array([[0.09]])
    kw = {"design": "independent", "n": 6, "draws": 3500, "seed": 4, "within_log_sd": 0.1}
    alone = simulated_power(basis, mu, cov, **kw)  # no pool: in this process
    monkeypatch.setattr(plan_module, "POOL_MIN_VALUES", 0)  # this small a call, shared
    with pool(jobs=3, lazy=True) as p:
        shared = simulated_power(basis, mu, cov, **kw)
        assert p.workers == 2  # the workers took part
    assert shared == alone and 0 < alone < 1


def test_a_lazy_pool_starts_its_workers_only_for_work_that_repays_them() -> None:
    from ligfit.predict.plan import simulated_power

    basis = np.array([[1.0, 1.3]])
    mu, cov = np.zeros(1), np.array([[0.09]])
    with pool(jobs=3, lazy=True) as p:
        assert p.active and p.workers == 0 and p.kind == "serial"
        # 3500 draws x 2 rates x 6 specimens x 1 term: far below POOL_MIN_VALUES
        simulated_power(basis, mu, cov, design="independent", n=6, draws=3500, seed=4)
        assert p.workers == 0  # plan did its small simulation alone
        assert p.submit(process_id).result(take_back=False) != os.getpid()
        assert p.workers == 2 and p.kind == "processes"


@pytest.mark.slow
def test_bootstrap_is_the_same_for_every_number_of_workers() -> None:
    from ligfit.core.settings import FitSettings
    from ligfit.datasets.demo import demo_study_path
    from ligfit.fitting import fit_study
    from ligfit.io import load_study

    st = load_study(demo_study_path())
    fs = FitSettings(bootstrap=24, seed=3, starts=1)
    one = fit_study(st, fs, workers=1)
    with pool(jobs=2):
        two = fit_study(st, fs)  # the run's pool
    four = fit_study(st, fs, workers=4)  # a pool of its own
    for r in (two, four):
        for n, p in one.parameters.items():
            assert r.parameters[n].bootstrap_ci95 == p.bootstrap_ci95, n
            assert r.parameters[n].bootstrap_stderr == p.bootstrap_stderr, n


@pytest.mark.slow
def test_demo_files_are_identical_for_1_2_and_4_jobs(demo_dir: Path, tmp_path: Path) -> None:
    # demo_dir ran with the default (every usable core); run it with 1, 2 and 4
    for jobs in ("1", "2", "4"):
        out = tmp_path / f"jobs{jobs}"
        p = _ligfit("demo", "--out", str(out), "--quiet", "--figures", "png,svg,pdf",
                    "--jobs", jobs)
        assert p.returncode == 0, p.stderr
        # the tables, fit JSON, report, 24 PNGs and their SVG/PDF
        assert _compare_folders(demo_dir, out) >= 30


def _write_synthetic_study(root: Path, n: int, seed: int = 39) -> Path:
    """A SYNTHETIC study of ``n`` specimens (the demo's curve shape with seeded random
    failure force, elongation and geometry at the demo's three speeds); its manifest."""
    from ligfit.datasets.demo import CROSSHEAD_MM_PER_S, Shape, synth_curve

    rng = np.random.default_rng(seed)
    (root / "curves").mkdir(parents=True)
    rows = ["specimen,file,strain_rate_per_s,length_mm,area_mm2,rupture_site"]
    for i, rate in enumerate(list(CROSSHEAD_MM_PER_S) * (n // 3 + 1)):
        if i == n:
            break
        D = float(rng.uniform(8.0, 16.0))
        shape = Shape(toe_end_mm=D * rng.uniform(0.15, 0.35),
                      yield_start_mm=D * rng.uniform(0.6, 0.8), failure_mm=D,
                      force_N=float(rng.uniform(800.0, 2000.0)))
        t, x, F = synth_curve(shape, CROSSHEAD_MM_PER_S[rate], rng)
        with (root / "curves" / f"S{i + 1}.csv").open("w") as fh:
            fh.write("# SYNTHETIC (tests/test_parallel.py); NOT measured data\n"
                     "time_s,elongation_mm,force_N\n")
            np.savetxt(fh, np.column_stack([t, x, F]), fmt=("%.2f", "%.5f", "%.3f"),
                       delimiter=",")
        rows.append(f"S{i + 1},curves/S{i + 1}.csv,{rate},{rng.uniform(28, 36):.2f},"
                    f"{rng.uniform(40, 90):.2f},{'FI MS TI'.split()[int(rng.integers(3))]}")
    (root / "specimens.csv").write_text("\n".join(rows) + "\n")
    m = root / "study.toml"
    m.write_text('[study]\nsheet = "specimens.csv"\nname = "SYNTHETIC, 200 specimens"\n'
                 "synthetic = true\n")
    return m


@pytest.mark.slow
def test_a_200_specimen_study_gives_identical_files_for_1_2_and_4_jobs(tmp_path: Path) -> None:
    m = _write_synthetic_study(tmp_path / "study", 200)
    outs = []
    for jobs in ("1", "2", "4"):
        outs.append(tmp_path / f"jobs{jobs}")
        p = _ligfit("analyze", str(m), "--out", str(outs[-1]), "--quiet", "--no-xlsx",
                    "--jobs", jobs)
        assert p.returncode == 0, p.stderr
    for o in outs[1:]:
        assert _compare_folders(outs[0], o) >= 200  # 200 QA figures and the rest


# --- a cluster ------------------------------------------------------------------------------

@pytest.mark.slow
def test_a_local_dask_cluster_gives_the_results_of_one_job() -> None:
    distributed = pytest.importorskip("distributed")
    from ligfit.predict.plan import simulated_power

    basis = np.array([[1.0, 1.3]])
    mu, cov = np.zeros(1), np.array([[0.09]])
    kw = {"design": "repeated", "n": 5, "draws": 2500, "seed": 2, "within_log_sd": 0.2}
    alone = simulated_power(basis, mu, cov, **kw)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster, \
            pool(scheduler=cluster.scheduler_address) as p:
        assert p.kind == "dask" and p.workers == 2
        assert simulated_power(basis, mu, cov, **kw) == alone
        assert p.map(square, range(12)) == [k * k for k in range(12)]
        with pytest.warns(ExtrapolationWarning, match="rate 3 1/s"):
            assert p.submit(warn_and_return, 3.0).result() == 6.0
        with pytest.raises(InputFileError, match="the force column holds text"):
            p.submit(raise_input_error, "curves/S3.csv").result()
        workers_pids = set(p.map(process_id, range(8)))
        assert os.getpid() not in workers_pids


def test_an_unreachable_scheduler_is_one_clear_error(tmp_path: Path,
                                                    monkeypatch: pytest.MonkeyPatch) -> None:
    pytest.importorskip("distributed")
    import ligfit.core.parallel as parallel

    monkeypatch.setattr(parallel, "DASK_CONNECT_TIMEOUT_S", 2.0)
    code, _, err = run_cli("demo", "--out", str(tmp_path / "o"), "--scheduler",
                           "tcp://127.0.0.1:9")
    assert code == 2 and "cannot reach a Dask scheduler" in err and "Traceback" not in err
