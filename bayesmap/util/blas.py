"""Keep BLAS single-threaded around the many small matrix operations of a fit.

Every matrix bayesmap factors per sample is small (at most a few hundred rows).  BLAS
threads cannot help there, and on a busy machine OpenBLAS's spinning threads slow the
per-sample solves by 10-30x (measured on the project's 2-core machine).  The limit is
applied only inside bayesmap's own loops and lifted afterwards; a thread count the user
set through the usual environment variables is respected.
"""

from __future__ import annotations

import os
from collections.abc import Iterator
from contextlib import contextmanager

_USER_VARS = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS", "BLIS_NUM_THREADS")


@contextmanager
def small_matrix_blas() -> Iterator[None]:
    """Context manager: BLAS limited to one thread unless the user chose a count."""
    if any(v in os.environ for v in _USER_VARS):
        yield
        return
    from threadpoolctl import threadpool_limits

    with threadpool_limits(limits=1, user_api="blas"):
        yield
