"""A second process for the independent parts of an analysis (issue 13).

``ligfit analyze`` and ``ligfit demo`` do several pieces of work that do not depend on one
another: the main fit, the paper-mode fit, the comparison models' fits and their
leave-one-rate-out refits, the summary figures and one QA figure per specimen.  Run one
after another they keep one core busy; :class:`Helper` hands some of them to one helper
process so that a two-core machine finishes in about half the time.

The helper changes where a result is computed, never what it is: every task is a pure
function of its arguments, computed by the same code with one BLAS thread in either process,
so an analysis with a helper writes byte-identical files to one without (a test checks it).

Rules:

* The helper is a *spawned* process (not forked: a fork of a process with BLAS or tqdm
  threads can deadlock), started before the parent imports its numerical libraries, so that
  its own start-up runs on the other core while the parent reads the study.
* A task whose helper fails for any reason — a broken process, an unpicklable argument, or
  an error raised by the task itself — is computed again in the calling process, so that a
  genuine error is raised there, with its own type and message, exactly as without a helper.
* Warnings a task raises in the helper are raised again in the caller when its result is
  collected.
* A task the helper has not begun when the caller asks for its result is taken back and
  computed by the caller, which would otherwise wait idle: work given as several small
  tasks (the QA figures) is so shared between the two cores as it goes.
* ``LIGFIT_JOBS=1`` (or a machine with one core) runs every task in the calling process.
"""

from __future__ import annotations

import collections
import os
import threading
import time
import warnings
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from typing import Any

#: Modules the helper imports while it starts, beside the caller's own imports.
HELPER_MODULES = ("ligfit.fitting", "ligfit.fitting.validation", "ligfit.output.figures")
#: Environment variable: ``1`` turns the helper off; ``2`` or more (the default on a
#: machine with two or more cores) turns one helper on.
JOBS_VARIABLE = "LIGFIT_JOBS"
#: Studies with more samples than this (rows of all curves) are not sent to the helper:
#: copying them would cost more memory and time than the helper saves.
MAX_SHARED_SAMPLES = 2_000_000


def jobs_setting() -> int:
    """Processes an analysis may use: ``LIGFIT_JOBS`` if set (1 or 2), else 2 on a machine
    with at least two cores, else 1."""
    text = os.environ.get(JOBS_VARIABLE, "").strip()
    if text:
        try:
            n = int(text)
        except ValueError:
            from .errors import LigfitError

            raise LigfitError(f"{JOBS_VARIABLE} must be a whole number (1 = no helper "
                              f"process, 2 = one helper); found '{text}'") from None
        return max(1, n)
    return 2 if (os.cpu_count() or 1) >= 2 else 1


def _orphan_watch() -> None:
    """End the helper when its parent has gone (killed with SIGKILL, say: the helper would
    otherwise wait for work for ever).  Waits on the parent's sentinel, which the operating
    system signals when the parent ends: no polling, no race at start-up, POSIX and
    Windows alike."""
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
    its helper), never called by the library or by ``ligfit.cli.main()`` from Python: an
    object frozen is never collected, even once it is garbage (each run would leak what
    was alive, garbage included, when it began)."""
    import gc

    gc.freeze()


def _start(modules: Sequence[str]) -> None:
    """The helper's initialiser: ignore Ctrl-C (the terminal sends it to the whole process
    group; the parent handles it and kills the helper), watch for the parent's end and
    import ``modules``."""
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
              filters: list[Any]) -> tuple[Any, list[tuple[type[Warning], str]]]:
    """Run ``fn`` in the helper with one BLAS thread and the caller's warning filters;
    return its value and the warnings those filters let through."""
    from .threads import single_blas_thread

    with warnings.catch_warnings(record=True) as caught, single_blas_thread():
        warnings.filters[:] = filters  # type: ignore[index]  # a list at run time
        value = fn(*args, **kwargs)
    return value, [(w.category, str(w.message)) for w in caught]


def _filters() -> list[Any]:
    """The caller's warning filters that the helper can rebuild: a filter on a warning class
    defined in ``__main__`` (a notebook, ``python -c``) is left out, since the helper cannot
    import it (and none of its code raises it)."""
    return [f for f in warnings.filters
            if getattr(f[2], "__module__", "") not in ("__main__", "__mp_main__")]


def _wait(future: Any) -> None:
    """Until ``future`` is done, whatever its outcome (the task's owner reads it)."""
    try:
        future.result()
    except BaseException:  # noqa: BLE001, S110 - its owner sees the same error
        pass


class Task:
    """A piece of work given to a :class:`Helper`; :meth:`result` returns its value."""

    def __init__(self, fn: Callable[..., Any], args: tuple[Any, ...], kwargs: dict[str, Any],
                 helper: Helper | None = None) -> None:
        self._fn, self._args, self._kwargs = fn, args, kwargs
        self._future: Any = None  # set by the feeder thread when the helper takes it
        self._helper = helper
        self._filters = _filters() if helper is not None else []

    def result(self, take_back: bool = True) -> Any:
        """The task's value: from the helper, or computed here if the helper has none or
        failed.  ``take_back``: a task the helper has not begun is computed here at once,
        rather than after the helper's earlier tasks (the caller's core is free: the two
        so share the work); ``False`` waits for the helper."""
        if self._helper is not None and self._helper._take(self, take_back):
            return self._fn(*self._args, **self._kwargs)
        if self._future is not None:
            try:
                value, caught = self._future.result()
            except Exception:  # noqa: BLE001 - recomputed here, where a real error is raised
                pass
            else:
                for category, message in caught:
                    warnings.warn(message, category, stacklevel=2)
                return value
        return self._fn(*self._args, **self._kwargs)


class Helper:
    """One helper process, or none (every task then runs when its result is asked for).

    Use :func:`helper` to make one.  :meth:`submit` has the signature of
    :meth:`concurrent.futures.Executor.submit`, but returns a :class:`Task`.  Tasks wait in
    a queue of this process and go to the helper one at a time, when it has finished the
    one before (and, first, its start-up): so every task it has not begun can still be
    taken back by :meth:`Task.result`.
    """

    def __init__(self, executor: Any = None, ready: Any = None) -> None:
        self._executor = executor
        self._ready = ready  # the future of the start-up task, if any
        self._queue: collections.deque[Task] = collections.deque()
        self._cond = threading.Condition()
        self._feeder: threading.Thread | None = None

    @property
    def active(self) -> bool:
        """Whether a helper process takes tasks."""
        return self._executor is not None

    def submit(self, fn: Callable[..., Any], *args: Any, **kwargs: Any) -> Task:
        """Queue ``fn(*args, **kwargs)`` for the helper (``fn`` a module-level function)."""
        if self._executor is None:
            return Task(fn, args, kwargs)
        task = Task(fn, args, kwargs, helper=self)
        with self._cond:
            self._queue.append(task)
            if self._feeder is None:
                self._feeder = threading.Thread(target=self._feed, daemon=True,
                                                name="ligfit-helper-feeder")
                self._feeder.start()
            self._cond.notify()
        return task

    def gather(self, tasks: Sequence[Task]) -> list[Any]:
        """The results of ``tasks``, in their order, collected from the last: each one the
        helper has not begun is computed here, so the two processes share the list.

        If any task fails, the error of the first failing task in the list is raised, as a
        caller running them in order would see it; this list's tasks still queued are
        withdrawn from the helper first.  Without a helper process they run in order, and
        the first error is raised at once.
        """
        if self._executor is None:
            return [t.result() for t in tasks]
        results: dict[int, Any] = {}
        errors: dict[int, Exception] = {}
        try:
            for k in range(len(tasks) - 1, -1, -1):
                try:
                    results[k] = tasks[k].result()
                except Exception as exc:  # noqa: BLE001 - raised below, in list order
                    errors[k] = exc
                    self.discard(tasks)
        except BaseException:  # Ctrl-C: nothing more for the helper from this list
            self.discard(tasks)
            raise
        if errors:
            raise errors[min(errors)]
        return [results[k] for k in range(len(tasks))]

    def discard(self, tasks: Sequence[Task]) -> None:
        """Withdraw those of ``tasks`` that still wait for the helper (their
        :meth:`Task.result` then computes them here)."""
        with self._cond:
            for t in tasks:
                if t in self._queue:
                    self._queue.remove(t)
            self._cond.notify_all()

    def _take(self, task: Task, take_back: bool) -> bool:
        """Whether ``task`` is to be computed here: taken back from the queue (when
        ``take_back``), else wait until the feeder has given it to the helper."""
        with self._cond:
            while task in self._queue:
                if take_back or self._executor is None:
                    self._queue.remove(task)
                    return True
                self._cond.wait()
        return False

    def _feed(self) -> None:
        """Feeder thread: hand queued tasks to the helper one at a time."""
        if self._ready is not None:
            _wait(self._ready)
        while True:
            with self._cond:
                while not self._queue and self._executor is not None:
                    self._cond.wait()
                ex = self._executor
                if ex is None:
                    return
                task = self._queue.popleft()
                try:
                    task._future = ex.submit(_captured, task._fn, task._args, task._kwargs,
                                             task._filters)
                except Exception:  # noqa: BLE001 - a broken or shut-down helper: compute here
                    task._future = None
                self._cond.notify_all()
            if task._future is not None:
                _wait(task._future)

    def close(self, kill: bool = False) -> None:
        """Stop the helper; ``kill`` ends it at once, with any task still running.  Tasks
        still queued are computed here when their result is asked for."""
        with self._cond:
            ex, self._executor = self._executor, None
            self._cond.notify_all()
        if ex is None:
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
            # the executor's own thread may reap it first (then join returns while this
            # process has not yet seen the exit status): wait until it has
            until = time.monotonic() + 2.0
            while p.is_alive() and time.monotonic() < until:
                time.sleep(0.005)


@contextmanager
def helper(jobs: int | None = None) -> Iterator[Helper]:
    """A :class:`Helper` for the duration of a ``with`` block (none when ``jobs`` = 1).

    The process is started at once (its imports overlap the caller's work) and killed at
    the end of the block, however it ends (it holds nothing worth keeping).
    """
    import multiprocessing

    if getattr(multiprocessing.current_process(), "_inheriting", False):
        from .errors import LigfitError

        # a script without a main guard, re-run by the helper process as it starts
        raise LigfitError("a script that runs an analysis with a helper process must keep "
                          "its main code under 'if __name__ == \"__main__\":' (the helper "
                          "imports the script as it starts); add the guard, or set "
                          "LIGFIT_JOBS=1")
    jobs = jobs_setting() if jobs is None else jobs
    h = Helper()
    if jobs >= 2:
        try:
            from concurrent.futures import ProcessPoolExecutor

            ex = ProcessPoolExecutor(max_workers=1,
                                     mp_context=multiprocessing.get_context("spawn"),
                                     initializer=_start, initargs=(HELPER_MODULES,))
            ready = ex.submit(_ready)  # starts the process now, not at the first real task
            h = Helper(ex, ready)
        except Exception:  # noqa: BLE001 - no helper process here: every task runs serially
            h = Helper()
    try:
        yield h
    finally:
        h.close(kill=True)  # 0.3 s sooner than a clean shutdown of a process with matplotlib


def shareable(study: Any) -> bool:
    """Whether a study is small enough to copy to the helper (:data:`MAX_SHARED_SAMPLES`)."""
    n = 0
    for sp in getattr(study, "specimens", ()):
        n += len(sp.curve.force_N)
    return n <= MAX_SHARED_SAMPLES
