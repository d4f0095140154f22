"""Query-parallel evaluation: split the queries over threads, join the results.

Every estimate of the corrected scheme depends on its own query only (the
anchored evaluation on its lattice and the N-D neighbourhood fits are
batch-independent) up to rounding: in 1-D the last digits depend on the
other queries of the call (each batch of anchors is padded to its widest
window).  So the queries are cut into chunks fixed by the queries alone
(:func:`query_chunks`), and one thread or many evaluate the same chunks: the
same bits for any ``n_jobs``.  NumPy, LAPACK and ``cKDTree`` release the GIL
in the batched work, so threads share the particles without copying them.
Below :data:`MIN_QUERIES_PER_JOB` queries per chunk the split does not pay
(measured: docs/measurements.md).

The fits run with one BLAS thread (:func:`one_blas_thread`); the limit is
reference-counted, so that threads calling the estimator at once keep it
until the last of them leaves (:class:`BlasLimit`).
"""

from __future__ import annotations

import dataclasses
import functools
import os
import threading
from collections.abc import Callable, Iterator
from concurrent.futures import ThreadPoolExecutor
from contextlib import contextmanager
from typing import Any, TypeVar

import numpy as np
from joblib import cpu_count, effective_n_jobs
from numpy.typing import NDArray

R = TypeVar("R")


MIN_QUERIES_PER_JOB = 20_000
"""Fewest queries per chunk (:func:`query_chunks`), and so per thread, for which
splitting pays: thread start-up against the shared work (measured:
docs/measurements.md)."""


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


def query_chunks(count: int) -> int:
    """Chunks a call on ``count`` queries is evaluated in, whatever the thread count.

    ``count // MIN_QUERIES_PER_JOB`` (one below ``2 MIN_QUERIES_PER_JOB``, which
    no thread count splits): the layout is fixed by the queries alone, so one
    thread and ``n_jobs`` threads compute the same chunks and give the same bits.

    Parameters
    ----------
    count : int
        Number of queries.

    Returns
    -------
    int
        At least 1.

    Examples
    --------
    >>> query_chunks(39_999), query_chunks(40_000), query_chunks(200_000)
    (1, 2, 10)
    """
    return max(1, count // MIN_QUERIES_PER_JOB)


def available_cores() -> int:
    """Cores this process may run on (affinity and cgroup quotas, as joblib counts them)."""
    return max(1, int(cpu_count()))


def map_queries(
    evaluate: Callable[[NDArray[np.float64]], R],
    queries: NDArray[np.float64],
    n_jobs: int,
) -> R:
    """``evaluate(queries)``, computed on contiguous chunks in up to ``n_jobs`` threads.

    The queries are split in the order of their first coordinate, so that each
    chunk covers one stretch (or slab) of the data and anchored fits are not
    repeated across chunks.  The chunks are :func:`query_chunks`'s whatever
    ``n_jobs`` is (a 1-D chunk's anchors are fitted in batches padded to the
    batch's widest window, so its last digits depend on the chunk): ``n_jobs=1``
    evaluates them in turn and gives the same bits as any thread count.  The
    threads are ``min(n_jobs, chunks, available_cores())``.

    Parameters
    ----------
    evaluate : callable
        Maps an array of queries (first axis) to an array or a dataclass of
        arrays (or ``None`` fields) whose first axis follows the queries, such
        as :class:`~sph3learn.local.estimate.LocalEstimate`.  Called from
        worker threads: it must not change shared state.
    queries : ndarray (Q,) or (Q, d)
        Query positions.
    n_jobs : int
        Resolved thread count (:func:`resolve_n_jobs`).

    Returns
    -------
    object
        What ``evaluate`` returns, its rows in the order of ``queries``.
    """
    count = query_chunks(len(queries))
    if count <= 1:
        return evaluate(queries)
    order = None
    key = queries if queries.ndim == 1 else queries[:, 0]
    if np.any(key[1:] < key[:-1]):
        # any fixed order serves (the same queries, the same chunks): the default sort is
        # 4x faster than a stable one (1e6 queries: 0.034 s, 0.14 s)
        order = np.argsort(key)
        queries = queries[order]
    chunks = np.array_split(queries, count)
    workers = min(n_jobs, count, available_cores())
    if workers <= 1:
        return _join([evaluate(chunk) for chunk in chunks], order)

    def run(chunk: NDArray[np.float64]) -> R:
        with one_blas_thread():  # a per-thread BLAS count is the worker's own
            return evaluate(chunk)

    with ThreadPoolExecutor(max_workers=workers) as pool:
        parts = list(pool.map(run, chunks))
    return _join(parts, order)


def _per_thread(library: Any) -> bool:
    """Whether ``library``'s thread count is per calling thread: OpenBLAS built on OpenMP
    (``openblas_set_num_threads`` sets the caller's OpenMP ``nthreads-var``)."""
    layer = getattr(library, "threading_layer", None)
    return getattr(library, "internal_api", None) == "openblas" and layer == "openmp"


def _limit(libraries: list[Any]) -> list[tuple[Any, int]]:
    """Set every library to one thread; return ``(library, previous count)`` pairs."""
    saved = [(lib, lib.get_num_threads()) for lib in libraries]
    _set(saved, 1)
    return saved


def _set(saved: list[tuple[Any, int]], count: int | None = None) -> None:
    """Set each library to ``count`` (``None``: its saved count), then let go of the
    controlling-thread claim threadpoolctl >= 3.8 takes for OpenBLAS (pthreads): the
    thread that restores a count may not be the one that set it."""
    for lib, previous in saved:
        n = previous if count is None else count
        if n is not None:
            lib.set_num_threads(n)
        release = getattr(type(lib), "clear_controlling_thread", None)
        if release is not None:
            release()  # only clears a claim of the calling thread


class BlasLimit:
    """One BLAS thread while any thread runs inside; the previous counts after the last.

    A process-wide thread count (OpenBLAS on pthreads, MKL, BLIS) is one value
    for every thread, so it is reference-counted under a lock: the first thread
    in sets it to 1 and the last one out restores what it found, so no thread
    runs with the count another has restored (threadpoolctl's ``limit``,
    entered per call, restores it when its own caller leaves).  A per-thread
    count (OpenBLAS on OpenMP) is counted per thread.  Nested entries cost a
    lock and a counter.  While any thread is inside, BLAS calls made outside
    sph3learn by other threads of the process are limited too.

    Parameters
    ----------
    libraries : list
        threadpoolctl library controllers (``ThreadpoolController().select(
        user_api="blas").lib_controllers``): objects with ``get_num_threads()``
        and ``set_num_threads(n)``.

    Examples
    --------
    >>> class Lib:
    ...     internal_api, count = "mkl", 4
    ...     def get_num_threads(self): return self.count
    ...     def set_num_threads(self, n): self.count = n
    >>> lib = Lib()
    >>> limit = BlasLimit([lib])
    >>> limit.enter(); limit.enter(); limit.exit(); lib.count
    1
    >>> limit.exit(); lib.count
    4
    """

    def __init__(self, libraries: list[Any]) -> None:
        self._shared = [lib for lib in libraries if not _per_thread(lib)]
        self._own = [lib for lib in libraries if _per_thread(lib)]
        self._lock = threading.Lock()
        self._depth = 0
        self._saved: list[tuple[Any, int]] = []
        self._local = threading.local()

    @property
    def depth(self) -> int:
        """Threads (with nesting) inside the process-wide limit now."""
        return self._depth

    def enter(self) -> None:
        """Count the calling thread in; the first one in sets the limit."""
        if self._shared:
            with self._lock:
                if self._depth == 0:
                    self._saved = _limit(self._shared)
                self._depth += 1
        if self._own:
            try:
                local = self._local
                depth = getattr(local, "depth", 0)
                if depth == 0:
                    local.saved = _limit(self._own)
                local.depth = depth + 1
            except BaseException:
                self._leave_shared()
                raise

    def exit(self) -> None:
        """Count the calling thread out; the last one out restores the saved counts."""
        try:
            if self._own:
                local = self._local
                local.depth -= 1
                if local.depth == 0:
                    saved, local.saved = local.saved, []
                    _set(saved)
        finally:
            self._leave_shared()

    def _leave_shared(self) -> None:
        if self._shared:
            with self._lock:
                self._depth -= 1
                if self._depth == 0:
                    saved, self._saved = self._saved, []
                    _set(saved)

    def _after_fork(self) -> None:
        """In a forked child: a fresh lock (a thread of the parent may have held it)."""
        self._lock = threading.Lock()


_LIMIT: BlasLimit | None = None
_LIMIT_LOCK = threading.Lock()


def blas_limit() -> BlasLimit:
    """The process's :class:`BlasLimit`, over the BLAS libraries loaded at its first use."""
    global _LIMIT
    if _LIMIT is None:
        with _LIMIT_LOCK:
            if _LIMIT is None:
                from threadpoolctl import ThreadpoolController

                libraries = ThreadpoolController().select(user_api="blas").lib_controllers
                _LIMIT = BlasLimit(list(libraries))
    return _LIMIT


def _reset_after_fork() -> None:
    if _LIMIT is not None:
        _LIMIT._after_fork()


if hasattr(os, "register_at_fork"):
    os.register_at_fork(after_in_child=_reset_after_fork)


@contextmanager
def one_blas_thread() -> Iterator[None]:
    """Run the block with BLAS (OpenBLAS, MKL, ...) limited to one thread.

    The local fits are batches of small matrices, for which a threaded BLAS
    only adds synchronisation; when the machine is busy (other processes,
    ``n_jobs`` threads or worker processes) its spinning threads slow the fits
    down many times (measured: docs/measurements.md).  The parallelism of
    sph3learn is its own: ``n_jobs`` threads over query chunks.  The limit is
    process-wide while any thread is inside such a block (nested or from
    several threads at once) and is restored when the last one leaves
    (:class:`BlasLimit`).
    """
    limit = blas_limit()
    limit.enter()
    try:
        yield
    finally:
        limit.exit()


def single_blas_thread(method: Callable[..., R]) -> Callable[..., R]:
    """Decorate ``method`` to run inside :func:`one_blas_thread`."""

    @functools.wraps(method)
    def wrapper(*args: Any, **kwargs: Any) -> R:
        limit = _LIMIT if _LIMIT is not None else blas_limit()
        limit.enter()
        try:
            return method(*args, **kwargs)
        finally:
            limit.exit()

    return wrapper
