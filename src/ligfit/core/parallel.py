"""The worker pool of every command that computes (issue 39; issue 13 had one helper).

Much of an analysis is independent pieces of work: the paper-mode fit, the comparison
models' fits and their leave-one-rate-out refits, bootstrap resamples, the summary figures
and one QA figure per specimen, ``plan``'s simulated studies.  :func:`pool` runs them on
``jobs`` processes of this machine — a standard :class:`concurrent.futures.ProcessPoolExecutor`
of ``jobs - 1`` spawned workers, this process being the ``jobs``-th — or, given a Dask
scheduler's address, on that cluster's workers (``distributed.Client``, the optional extra
``ligfit[dask]``).

A pool changes where a result is computed, never what it is: every task is a pure function
of its arguments, computed by the same code with one BLAS thread wherever it runs, and its
result is returned in the order the tasks were given, so every ``--jobs`` gives byte-identical
files (tests/test_parallel.py checks the demo and a SYNTHETIC study with 1, 2 and 4).

Guarantees:

* Workers are *spawned* (never forked: a fork of a process with BLAS or tqdm threads can
  deadlock) and compute each task inside :func:`ligfit.core.threads.single_blas_thread`;
  they inherit the command's ``OPENBLAS_NUM_THREADS=1`` so their BLAS loads with one thread.
* A task that fails in a worker — an error of its own, an unpicklable argument or result, a
  broken worker or an unreachable cluster — is computed again in the calling process, so that
  a genuine error is raised there with its own type, message and traceback, exactly as with
  ``--jobs 1`` (and a broken worker costs time, not the run).
* Warnings a task raises in a worker (under the caller's warning filters) are raised again in
  the caller, in task order, when the results are collected.
* On this machine, a task no worker has begun when the caller collects it is taken back
  (:meth:`concurrent.futures.Future.cancel`) and computed by the caller, which would
  otherwise wait idle; :meth:`Pool.gather` collects from the end, so the workers take the
  list from the front and the caller from the back.
* ``--jobs 1`` (``LIGFIT_JOBS=1``, or a machine with one usable core) runs every task in the
  calling process, in order.
"""

from __future__ import annotations

import os
import time
import warnings
from collections.abc import Callable, Iterable, Iterator, Sequence
from contextlib import contextmanager
from typing import Any

from .settings import MAX_JOBS

#: Modules the local workers import while they start, beside their tasks' own imports.
WORKER_MODULES = ("ligfit.fitting", "ligfit.fitting.validation", "ligfit.output.figures")
#: Environment variable: the number of processes that compute (``--jobs`` wins over it).
JOBS_VARIABLE = "LIGFIT_JOBS"
#: Studies with more samples than this (rows of all curves) are not sent to the workers as a
#: whole: copying them would cost more memory and time than the workers save.
MAX_SHARED_SAMPLES = 2_000_000
#: How long to try to reach a Dask scheduler before saying it cannot be reached (s).
DASK_CONNECT_TIMEOUT_S = 10.0


def usable_cores() -> int:
    """The cores this process may run on (its CPU affinity, which a batch system or
    ``taskset`` may restrict), else the machine's count."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):  # macOS, Windows
        return max(1, os.cpu_count() or 1)


def jobs_setting(jobs: int | None = None) -> int:
    """Processes that compute: ``jobs`` if given (``--jobs``, ``[run] jobs``), else
    ``LIGFIT_JOBS`` if set, else :func:`usable_cores`.

    Raises
    ------
    LigfitError
        ``LIGFIT_JOBS`` is not a whole number in [1, :data:`MAX_JOBS`].
    """
    if jobs is not None:
        return int(jobs)
    text = os.environ.get(JOBS_VARIABLE, "").strip()
    if not text:
        return usable_cores()
    try:
        n = int(text)
    except ValueError:
        n = 0
    if not 1 <= n <= MAX_JOBS:
        from .errors import LigfitError

        raise LigfitError(f"{JOBS_VARIABLE} must be a whole number in [1, {MAX_JOBS}] (the "
                          f"processes that compute; 1 = this one only); found '{text}': set "
                          f"it to e.g. {usable_cores()}, or unset it for every usable core")
    return n


def _orphan_watch() -> None:
    """End a worker when its parent has gone (killed with SIGKILL, say: the worker would
    otherwise wait for work for ever).  Waits on the parent's sentinel, which the operating
    system signals when the parent ends: no polling, POSIX and Windows alike."""
    import multiprocessing

    parent = multiprocessing.parent_process()
    if parent is not None:
        parent.join()
        os._exit(0)


def freeze_imported_objects() -> None:
    """Move every object alive now (after a command's imports: ~130 000 modules, functions
    and classes) out of the garbage collector's reach, so that its full collections traverse
    only what the run itself creates: 0.2 s of full collections in a demo became 0.08 s.
    For ligfit's own processes only (the ``ligfit`` command, which ends with its run, and
    its workers), never called by the library or by ``ligfit.cli.main()`` from Python: an
    object frozen is never collected, even once it is garbage."""
    import gc

    gc.freeze()


def _start(modules: Sequence[str]) -> None:
    """A local worker's initialiser: ignore Ctrl-C (the terminal sends it to the whole
    process group; the parent handles it and ends the workers), watch for the parent's end
    and import ``modules``."""
    import importlib
    import signal
    import threading

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    threading.Thread(target=_orphan_watch, daemon=True, name="ligfit-orphan-watch").start()
    for m in modules:
        mod = importlib.import_module(m)
        if hasattr(mod, "pyplot"):  # ligfit.output.figures: select the Agg backend once
            mod.pyplot()
    freeze_imported_objects()


def _ready() -> bool:
    return True


def _captured(fn: Callable[..., Any], args: tuple[Any, ...], kwargs: dict[str, Any],
              filters: list[Any]) -> tuple[bool, Any, list[tuple[type[Warning], str]]]:
    """Run ``fn`` in a worker with one BLAS thread and the caller's warning filters.

    Returns (ok, value, warnings): ``ok`` False (value None) when ``fn`` raised — the caller
    then computes the task itself and so raises the genuine error; the exception is not sent
    back, since one whose ``__init__`` takes other arguments than its message cannot be
    rebuilt there.
    """
    from .threads import single_blas_thread

    with warnings.catch_warnings(record=True) as caught, single_blas_thread():
        warnings.filters[:] = filters  # type: ignore[index]  # a list at run time
        try:
            value = fn(*args, **kwargs)
        except Exception:  # noqa: BLE001 - recomputed by the caller, which raises it
            return False, None, []
    return True, value, [(w.category, str(w.message)) for w in caught]


def _filters() -> list[Any]:
    """The caller's warning filters a worker can rebuild: a filter on a warning class
    defined in ``__main__`` (a notebook, ``python -c``) is left out, since the worker cannot
    import it (and none of ligfit's code raises it)."""
    return [f for f in warnings.filters
            if getattr(f[2], "__module__", "") not in ("__main__", "__mp_main__")]


class Task:
    """A piece of work given to a :class:`Pool`; :meth:`result` returns its value."""

    def __init__(self, fn: Callable[..., Any], args: tuple[Any, ...], kwargs: dict[str, Any],
                 future: Any = None, take_back: bool = False) -> None:
        self._fn, self._args, self._kwargs = fn, args, kwargs
        self._future = future
        self._can_take_back = take_back

    def taken_back(self) -> bool:
        """Withdraw the task from the pool if no worker has begun it (it is then computed
        here when its result is asked for); whether it was."""
        fut = self._future
        if fut is not None and self._can_take_back and fut.cancel():
            self._future = None
            return True
        return fut is None

    def result(self, take_back: bool = True) -> Any:
        """The task's value: from the worker, or computed here if the pool has none, failed,
        or (``take_back``) had not begun it."""
        if take_back:
            self.taken_back()
        if self._future is not None:
            try:
                ok, value, caught = self._future.result()
            except Exception:  # noqa: BLE001 - a broken worker or cluster: computed here
                ok, value, caught = False, None, []
            if ok:
                for category, message in caught:
                    warnings.warn(message, category, stacklevel=2)
                return value
        return self._fn(*self._args, **self._kwargs)


class Pool:
    """Worker processes of this machine, a Dask cluster, or none.

    Use :func:`pool` to make one.  :meth:`submit` has the signature of
    :meth:`concurrent.futures.Executor.submit` but returns a :class:`Task`; :meth:`gather`
    and :meth:`map` return results in task order.  ``Pool()`` has no workers: every task runs
    in this process when its result is asked for.

    Parameters
    ----------
    executor : Executor or distributed.Client, optional
        What the tasks are submitted to (None: this process only).
    workers : int
        Its workers (for messages and benchmarks).
    kind : {"serial", "processes", "dask"}
        Which of the three it is.
    progress : bool
        Draw a progress bar on standard error for a :meth:`gather` that takes longer than
        :data:`ligfit.core.progress.PROGRESS_DELAY_S`, if standard error is a terminal.
    """

    def __init__(self, executor: Any = None, workers: int = 0, kind: str = "serial",
                 progress: bool = False, pending: int = 0) -> None:
        self._executor = executor
        self.workers = workers if executor is not None else 0
        self.kind = kind if executor is not None else "serial"
        self.progress = progress
        #: local workers to start at the first :meth:`submit` (a lazy pool, :func:`pool`)
        self._pending = pending if executor is None else 0

    @property
    def active(self) -> bool:
        """Whether other processes take tasks (or will, from the first :meth:`submit`)."""
        return self._executor is not None or self._pending > 0

    def _begin(self) -> Any:
        """Start a lazy pool's workers (once); its executor, or None."""
        n, self._pending = self._pending, 0
        if n >= 1 and self._executor is None:
            ex = _local_executor(n)
            if ex is not None:
                self._executor, self.workers, self.kind = ex, n, "processes"
        return self._executor

    def submit(self, fn: Callable[..., Any], *args: Any, **kwargs: Any) -> Task:
        """Give ``fn(*args, **kwargs)`` to the pool (``fn`` a module-level function)."""
        ex = self._executor if self._executor is not None or not self._pending \
            else self._begin()
        if ex is None:
            return Task(fn, args, kwargs)
        try:
            if self.kind == "dask":
                fut = ex.submit(_captured, fn, args, kwargs, _filters(), pure=False)
            else:
                fut = ex.submit(_captured, fn, args, kwargs, _filters())
        except Exception:  # noqa: BLE001 - a broken or shut-down pool: computed here
            fut = None
        return Task(fn, args, kwargs, fut, take_back=self.kind == "processes")

    def map(self, fn: Callable[..., Any], items: Iterable[Any], desc: str = "",
            unit: str = "task") -> list[Any]:
        """``[fn(x) for x in items]`` across the pool, in order (:meth:`gather`)."""
        return self.gather([self.submit(fn, x) for x in items], desc=desc, unit=unit)

    def gather(self, tasks: Sequence[Task], desc: str = "", unit: str = "task") -> list[Any]:
        """The results of ``tasks``, in their order, collected from the last: each one no
        worker has begun is computed here, so this process shares the list.

        If any task fails, the error of the first failing task in the list is raised, as a
        caller running them in order would see it; this list's tasks still waiting are
        withdrawn first.  Warnings are raised again in list order.  ``desc``: the progress
        bar's label (with :attr:`progress`, on a terminal, after
        :data:`ligfit.core.progress.PROGRESS_DELAY_S`).
        """
        bar = self._bar(len(tasks), desc, unit)
        try:
            if self._executor is None:
                out = []
                for t in tasks:
                    out.append(t.result())
                    if bar is not None:
                        bar.update()
                return out
            results: dict[int, Any] = {}
            errors: dict[int, Exception] = {}
            held: dict[int, list[warnings.WarningMessage]] = {}
            try:
                for k in range(len(tasks) - 1, -1, -1):
                    with warnings.catch_warnings(record=True) as caught:  # the caller's filters
                        try:
                            results[k] = tasks[k].result()
                        except Exception as exc:  # noqa: BLE001 - raised below, in order
                            errors[k] = exc
                            self.discard(tasks)
                    held[k] = list(caught)
                    if bar is not None:
                        bar.update()
            except BaseException:  # Ctrl-C: nothing more for the workers from this list
                self.discard(tasks)
                raise
        finally:
            if bar is not None:
                bar.close()
        for k in range(len(tasks)):  # the warnings in task order, as --jobs 1 gives them
            for w in held.get(k, ()):
                warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
            if k in errors:
                raise errors[k]
        return [results[k] for k in range(len(tasks))]

    def discard(self, tasks: Sequence[Task]) -> None:
        """Withdraw those of ``tasks`` no worker has begun."""
        for t in tasks:
            t.taken_back()

    def _bar(self, total: int, desc: str, unit: str) -> Any:
        if not (self.progress and desc and total > 1):
            return None
        from .progress import bar

        return bar(total=total, desc=desc, unit=unit)

    def close(self, kill: bool = False) -> None:
        """Stop the pool; ``kill`` ends local workers at once, with any task still running.
        Tasks not begun are computed here when their result is asked for."""
        ex, self._executor, self._pending = self._executor, None, 0
        if ex is None:
            return
        if self.kind == "dask":
            ex.close()
            return
        procs = list(getattr(ex, "_processes", {}).values()) if kill else []
        manager = getattr(ex, "_executor_manager_thread", None)
        for p in procs:
            p.kill()
        ex.shutdown(wait=not kill, cancel_futures=True)
        if manager is not None:  # it closes the queues once it has seen the process end
            manager.join(timeout=5)
        for p in procs:  # reaped at once: SIGKILL cannot be caught
            p.join(timeout=5)
            until = time.monotonic() + 2.0
            while p.is_alive() and time.monotonic() < until:
                time.sleep(0.005)


def _local_executor(n: int) -> Any:
    """A :class:`~concurrent.futures.ProcessPoolExecutor` of ``n`` spawned workers, started
    now (not at the first real task), or None if this machine cannot start them."""
    import multiprocessing

    try:
        from concurrent.futures import ProcessPoolExecutor

        ex = ProcessPoolExecutor(max_workers=n, mp_context=multiprocessing.get_context("spawn"),
                                 initializer=_start, initargs=(WORKER_MODULES,))
        for _ in range(n):
            ex.submit(_ready)
        return ex
    except Exception:  # noqa: BLE001 - no workers here: every task runs in order
        return None


def _dask_client(address: str) -> Any:
    """A ``distributed.Client`` of the scheduler at ``address``.

    Raises
    ------
    LigfitError
        Dask is not installed, or the scheduler cannot be reached.
    """
    from .errors import LigfitError

    try:
        from distributed import Client
    except ImportError:
        raise LigfitError(f"--scheduler {address}: Dask is not installed here: pip install "
                          "'ligfit[dask]' (and ligfit on every worker), or run without "
                          "--scheduler") from None
    try:
        return Client(address, timeout=DASK_CONNECT_TIMEOUT_S, set_as_default=False)
    except (OSError, TimeoutError, ValueError) as exc:
        raise LigfitError(f"--scheduler {address}: cannot reach a Dask scheduler there "
                          f"({exc}); give its address as tcp://HOST:8786 and check that it "
                          "runs") from None


#: the pools of the ``with pool()`` blocks now open, innermost last (:func:`current`)
_OPEN: list[Pool] = []


def current() -> Pool:
    """The pool of the innermost ``with pool()`` block open in this process (a command's),
    else one without workers: how a step deep inside a run (a bootstrap) finds the run's
    workers without every function between passing them on."""
    return _OPEN[-1] if _OPEN else Pool()


@contextmanager
def pool(jobs: int | None = None, scheduler: str | None = None,
         progress: bool = False, lazy: bool = False) -> Iterator[Pool]:
    """A :class:`Pool` for the duration of a ``with`` block.

    Parameters
    ----------
    jobs : int, optional
        Processes that compute on this machine, this one included (:func:`jobs_setting`;
        1: no workers).
    scheduler : str, optional
        A Dask scheduler's address (``tcp://HOST:8786``): the tasks run on its workers
        instead, and ``jobs`` is not used.
    progress : bool
        Progress bars on a terminal (:class:`Pool`).
    lazy : bool
        Start the local workers at the first task submitted, not at once: for a command
        whose work may be too small to repay a worker's start (``plan``; a worker imports
        numpy and scipy again, about a second of CPU).

    Local workers are started at once (their imports overlap the caller's work; unless
    ``lazy``) and killed at the end of the block, however it ends (they hold nothing worth
    keeping).
    """
    import multiprocessing

    if getattr(multiprocessing.current_process(), "_inheriting", False):
        from .errors import LigfitError

        # a script without a main guard, re-run by a worker process as it starts
        raise LigfitError("a script that runs an analysis with worker processes must keep "
                          "its main code under 'if __name__ == \"__main__\":' (each worker "
                          "imports the script as it starts); add the guard, or set "
                          "LIGFIT_JOBS=1")
    p = Pool(progress=progress)
    if scheduler:
        client = _dask_client(scheduler)
        n = len(client.scheduler_info().get("workers", {}))
        p = Pool(client, workers=n, kind="dask", progress=progress)
    else:
        n = jobs_setting(jobs) - 1
        if n >= 1 and lazy:
            p = Pool(progress=progress, pending=n)
        elif n >= 1:
            ex = _local_executor(n)
            p = Pool(ex, workers=n, kind="processes", progress=progress)
    _OPEN.append(p)
    try:
        yield p
    finally:
        _OPEN.remove(p)
        p.close(kill=True)  # 0.3 s sooner than a clean shutdown of processes with matplotlib


def shareable(study: Any) -> bool:
    """Whether a study is small enough to copy to the workers (:data:`MAX_SHARED_SAMPLES`)."""
    n = 0
    for sp in getattr(study, "specimens", ()):
        n += len(sp.curve.force_N)
    return n <= MAX_SHARED_SAMPLES
