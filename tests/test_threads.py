"""Threads: the BLAS limit is held until the last thread leaves; threads give serial's bits."""

from __future__ import annotations

import threading

import numpy as np
import pytest
from threadpoolctl import threadpool_info

from sph3learn import parallel
from sph3learn.parallel import BlasLimit, blas_limit, map_queries, single_blas_thread


def blas_counts() -> list[int]:
    """The thread counts of the BLAS libraries loaded, as threadpoolctl reads them now."""
    return sorted({int(i["num_threads"]) for i in threadpool_info() if i["user_api"] == "blas"})


@pytest.fixture
def two_blas_threads():
    """BLAS at two threads or more (a machine whose default is one would prove nothing)."""
    limit = blas_limit()
    libraries = limit._shared + limit._own
    if not libraries:
        pytest.skip("no BLAS library that threadpoolctl controls")
    before = [(lib, lib.get_num_threads()) for lib in libraries]
    parallel._set([(lib, max(2, n)) for lib, n in before])
    counts = blas_counts()
    if min(counts) < 2:
        parallel._set(before)
        pytest.skip("BLAS refuses a second thread here")
    yield counts
    parallel._set(before)


def test_the_limit_holds_until_the_last_thread_leaves(two_blas_threads):
    # A enters, B enters, A leaves while B is still inside: threadpoolctl's limit per
    # call restored A's count under B (B ran with 2 threads) and B's exit then restored
    # the 1 it had found, leaving the process at one BLAS thread for good
    a_in, b_in, a_out = threading.Event(), threading.Event(), threading.Event()
    seen: dict[str, list[int]] = {}

    @single_blas_thread
    def first() -> None:
        a_in.set()
        b_in.wait()
        seen["A inside"] = blas_counts()

    @single_blas_thread
    def second() -> None:
        b_in.set()
        a_out.wait()
        seen["B inside, A gone"] = blas_counts()

    def run_a() -> None:
        first()
        a_out.set()

    def run_b() -> None:
        a_in.wait()
        second()

    threads = [threading.Thread(target=run_a), threading.Thread(target=run_b)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert seen == {"A inside": [1], "B inside, A gone": [1]}
    assert blas_counts() == two_blas_threads  # the last one out restored the count
    assert blas_limit().depth == 0


def test_nested_calls_and_errors_restore_once(two_blas_threads):
    inside: list[list[int]] = []

    @single_blas_thread
    def inner() -> None:
        inside.append(blas_counts())

    @single_blas_thread
    def outer() -> None:
        inner()
        inside.append(blas_counts())  # the inner exit did not restore
        raise RuntimeError("boom")

    with pytest.raises(RuntimeError, match="boom"):
        outer()
    assert inside == [[1], [1]]
    assert blas_counts() == two_blas_threads
    assert blas_limit().depth == 0


class PerThreadLibrary:
    """A stand-in for OpenBLAS on OpenMP: each thread has its own count (default 4)."""

    internal_api, threading_layer = "openblas", "openmp"

    def __init__(self) -> None:
        self._local = threading.local()

    def get_num_threads(self) -> int:
        return getattr(self._local, "count", 4)

    def set_num_threads(self, n: int) -> None:
        self._local.count = n


class SharedLibrary:
    """A stand-in for a process-wide count (MKL, BLIS, OpenBLAS on pthreads)."""

    internal_api, threading_layer = "mkl", "intel"

    def __init__(self) -> None:
        self.count, self.calls = 4, 0

    def get_num_threads(self) -> int:
        return self.count

    def set_num_threads(self, n: int) -> None:
        self.count, self.calls = n, self.calls + 1


def test_per_thread_counts_are_limited_in_every_worker(monkeypatch):
    own, shared = PerThreadLibrary(), SharedLibrary()
    monkeypatch.setattr(parallel, "_LIMIT", BlasLimit([own, shared]))
    seen: list[tuple[int, int]] = []
    lock = threading.Lock()

    def evaluate(chunk):
        with lock:
            seen.append((own.get_num_threads(), shared.count))
        return chunk * 2.0

    q = np.linspace(0.0, 1.0, 3 * parallel.MIN_QUERIES_PER_JOB)

    @single_blas_thread
    def predict():
        return map_queries(evaluate, q, 3)

    np.testing.assert_array_equal(predict(), 2.0 * q)
    assert seen == [(1, 1)] * 3  # each worker thread set its own count; the shared one held
    assert (own.get_num_threads(), shared.count) == (4, 4)
    assert shared.calls == 2  # set once by the first in, restored once by the last out
