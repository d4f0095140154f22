"""Query-parallel evaluation: split the queries over threads, join the results.

Every estimate of the corrected scheme depends on its own query only (the
anchored evaluation on its lattice and the N-D neighbourhood fits are
batch-independent), so splitting the queries changes nothing beyond rounding:
in N-D no digit, in 1-D the last digits (each chunk pads its anchors' windows
to its own width).  NumPy, LAPACK and ``cKDTree`` release the GIL in the
batched work, so threads share the particles without copying them.  Below
:data:`MIN_QUERIES_PER_JOB` queries per thread the split does not pay and the
call runs serially (measured: docs/measurements.md).
"""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Callable, Iterator
from concurrent.futures import ThreadPoolExecutor
from contextlib import contextmanager
from typing import Any, TypeVar

import numpy as np
from joblib import effective_n_jobs
from numpy.typing import NDArray

R = TypeVar("R")


MIN_QUERIES_PER_JOB = 20_000
"""Fewest queries per thread for which splitting pays: thread start-up against the
shared work (measured: docs/measurements.md)."""


def resolve_n_jobs(n_jobs: int | None) -> int:
    """Threads to use, as scikit-learn reads ``n_jobs`` (``None`` -> 1, ``-1`` -> all cores).

    Parameters
    ----------
    n_jobs : int or None
        scikit-learn's ``n_jobs``: ``None`` or a non-zero integer.

    Returns
    -------
    int
        At least 1.

    Raises
    ------
    ValueError
        If ``n_jobs`` is 0 or not an integer.

    Examples
    --------
    >>> resolve_n_jobs(None), resolve_n_jobs(1)
    (1, 1)
    """
    if n_jobs is not None and (not isinstance(n_jobs, (int, np.integer)) or n_jobs == 0):
        raise ValueError(f"n_jobs must be None or a non-zero integer, got {n_jobs!r}")
    return max(1, int(effective_n_jobs(n_jobs)))


def _join(parts: list[Any], order: NDArray[np.intp] | None) -> Any:
    """Concatenate the per-chunk results field by field, undoing the sort ``order``."""

    def join_arrays(arrays: list[Any]) -> Any:
        if arrays[0] is None:
            return None
        out = np.concatenate(arrays, axis=0)
        if order is None:
            return out
        back = np.empty_like(out)
        back[order] = out
        return back

    first = parts[0]
    if dataclasses.is_dataclass(first):
        fields = {
            f.name: join_arrays([getattr(p, f.name) for p in parts])
            for f in dataclasses.fields(first)
        }
        return dataclasses.replace(first, **fields)
    return join_arrays(parts)


def map_queries(
    evaluate: Callable[[NDArray[np.float64]], R],
    queries: NDArray[np.float64],
    n_jobs: int,
) -> R:
    """``evaluate(queries)``, computed on contiguous chunks in ``n_jobs`` threads.

    The queries are split in the order of their first coordinate, so that each
    chunk covers one stretch (or slab) of the data and anchored fits are not
    repeated across chunks.

    Parameters
    ----------
    evaluate : callable
        Maps an array of queries (first axis) to an array or a dataclass of
        arrays (or ``None`` fields) whose first axis follows the queries, such
        as :class:`~sph3learn.local.estimate.LocalEstimate`.
    queries : ndarray (Q,) or (Q, d)
        Query positions.
    n_jobs : int
        Resolved thread count (:func:`resolve_n_jobs`).

    Returns
    -------
    object
        What ``evaluate`` returns, its rows in the order of ``queries``.
    """
    jobs = min(n_jobs, len(queries) // MIN_QUERIES_PER_JOB)
    if jobs <= 1:
        return evaluate(queries)
    order = None
    key = queries if queries.ndim == 1 else queries[:, 0]
    if np.any(key[1:] < key[:-1]):
        order = np.argsort(key, kind="stable")
        queries = queries[order]
    chunks = np.array_split(queries, jobs)
    with ThreadPoolExecutor(max_workers=jobs) as pool:
        parts = list(pool.map(evaluate, chunks))
    return _join(parts, order)


_BLAS: Any = None


@contextmanager
def one_blas_thread() -> Iterator[None]:
    """Run the block with BLAS (OpenBLAS, MKL, ...) limited to one thread.

    The local fits are batches of small matrices, for which a threaded BLAS
    only adds synchronisation; when the machine is busy (other processes,
    ``n_jobs`` threads or worker processes) its spinning threads slow the fits
    down many times (measured: docs/measurements.md).  The parallelism of
    sph3learn is its own: ``n_jobs`` threads over query chunks.  The limit is
    process-wide while the block runs and is restored after it.
    """
    global _BLAS
    if _BLAS is None:
        from threadpoolctl import ThreadpoolController

        _BLAS = ThreadpoolController()
    with _BLAS.limit(limits=1, user_api="blas"):
        yield


def single_blas_thread(method: Callable[..., R]) -> Callable[..., R]:
    """Decorate ``method`` to run inside :func:`one_blas_thread`."""

    @functools.wraps(method)
    def wrapper(*args: Any, **kwargs: Any) -> R:
        with one_blas_thread():
            return method(*args, **kwargs)

    return wrapper
