"""Limit BLAS/LAPACK (OpenBLAS, MKL, BLIS) to one thread while ligfit computes.

ligfit's linear algebra works on tall, thin matrices (a few thousand residuals by
2–10 parameters).  For those, a second OpenBLAS thread costs far more in
start-up and synchronisation than it saves, and on a busy machine it waits for a
free core: a 2400×6 SVD took 12 ms with two threads against 0.13 ms with one
(issue 13).  The command line runs every command inside
:func:`single_blas_thread`; call it from Python around your own loops of fits.
"""

from __future__ import annotations

import contextlib
from collections.abc import Iterator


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
