"""Limit BLAS/LAPACK (OpenBLAS, MKL, BLIS) to one thread while ligfit computes.

ligfit's linear algebra works on tall, thin matrices (a few thousand residuals by
2–10 parameters).  For those, a second OpenBLAS thread costs far more in
start-up and synchronisation than it saves, and on a busy machine it waits for a
free core: a 2400×6 SVD took 12 ms with two threads against 0.13 ms with one
(issue 13).  The command line runs every command inside :func:`blas_limit_for_command`;
call :func:`single_blas_thread` from Python around your own loops of fits.
"""

from __future__ import annotations

import contextlib
import os
import sys
from collections.abc import Iterator

#: Variables OpenBLAS, MKL and BLIS read once, when the library is loaded.
BLAS_THREAD_VARIABLES = ("OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "BLIS_NUM_THREADS")


@contextlib.contextmanager
def single_blas_thread() -> Iterator[None]:
    """Context manager: BLAS and LAPACK use one thread inside the ``with`` block.

    The previous limits are restored on exit.  numpy and scipy's linear algebra are
    imported first, because :mod:`threadpoolctl` can only limit libraries already
    loaded.  OpenMP pools (used by none of ligfit's code) are left alone.

    Examples
    --------
    >>> import ligfit
    >>> with ligfit.single_blas_thread():
    ...     pass  # fits, bootstraps, ...
    """
    import numpy  # noqa: F401  (loads numpy's BLAS)
    import scipy.linalg  # noqa: F401  (loads scipy's own BLAS, if its wheel bundles one)
    from threadpoolctl import threadpool_limits

    with threadpool_limits(limits=1, user_api="blas"):
        yield


@contextlib.contextmanager
def blas_limit_for_command() -> Iterator[None]:
    """:func:`single_blas_thread` for a command-line run, without importing numpy first.

    When no numerical library is loaded yet (a fresh ``ligfit`` process), the limit is set
    through :data:`BLAS_THREAD_VARIABLES`, which the BLAS libraries read when they load, so a
    command that fails early (bad arguments) loads nothing; a value the user set is kept.
    The variables are restored on exit.  Otherwise it is :func:`single_blas_thread`.
    """
    if "numpy" in sys.modules or "scipy" in sys.modules:
        with single_blas_thread():
            yield
        return
    saved = {k: os.environ.get(k) for k in BLAS_THREAD_VARIABLES}
    for k in BLAS_THREAD_VARIABLES:
        os.environ.setdefault(k, "1")
    try:
        yield
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v
