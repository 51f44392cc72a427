"""BLAS thread control for small dense problems.

Measured on this project's 2-core machine (NUMERICS.md, "BLAS threads"): for the
80..400-state matrices of the design pipeline, multithreaded OpenBLAS is 2-3x slower
than one thread (thread start-up and contention dominate), and far slower when other
processes share the cores. :func:`blas_threads` limits every BLAS library loaded in the
process (numpy's and scipy's, and slycot's own, which it loads first) for the duration
of a block.

threadpoolctl limits the libraries loaded when the block starts: one loaded inside it
keeps its default threads. slycot's wheels carry an OpenBLAS of their own, and the LQR
imports slycot on first use, inside the design's block: its Riccati solver then ran on
two threads, 0.02 s alone but 0.09 s beside a busy second core (the figure worker's
imports of ``phsdesign design``). So the block loads slycot (when installed) before it
limits.
"""

from __future__ import annotations

import contextlib

#: Below this matrix order a single BLAS thread is faster (measured, see module doc).
SINGLE_THREAD_BELOW = 1000


@contextlib.contextmanager
def blas_threads(n: int | None = None, limit: int | None = None):
    """Limit BLAS to ``limit`` threads (default: 1 when ``n`` < SINGLE_THREAD_BELOW).

    With ``n`` >= SINGLE_THREAD_BELOW and no ``limit``, nothing is changed.
    """
    if limit is None:
        if n is not None and n >= SINGLE_THREAD_BELOW:
            yield
            return
        limit = 1
    from threadpoolctl import threadpool_limits

    _load_blas_libraries()
    with threadpool_limits(limits=limit, user_api="blas"):
        yield


def _load_blas_libraries():
    """Import the optional modules that bring a BLAS of their own (slycot), so that a
    limit set now covers them (module docstring)."""
    try:
        import slycot  # noqa: F401
    except ImportError:
        pass
