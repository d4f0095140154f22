"""Threads: the BLAS limit is held until the last thread leaves; threads give serial's bits,
under load too (issue 25)."""

from __future__ import annotations

import subprocess
import sys
import threading
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

import numpy as np
import pytest
from threadpoolctl import threadpool_info

from sph3learn import ThirdDerivativeEstimator, parallel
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


# ---------------------------------------------------------------- under load
# Issue 25: "8 user threads sharing one fitted estimator, and predict(n_jobs=8) on 2e5
# queries, each 20 times while two busy processes run, bit-identical to serial every
# time" (predicting from threads differed from serial once in two runs under load).

SPIN = """
import numpy as np
a = np.random.default_rng(0).normal(size=(256, 256))
print("ready", flush=True)
while True:  # BLAS at its own thread count, plus NumPy's element-wise work
    a = np.tanh(a @ a.T * 1e-2)
"""


@contextmanager
def busy_processes(count: int) -> Iterator[list[subprocess.Popen[str]]]:
    """``count`` processes spinning NumPy work for the duration of the block."""
    procs: list[subprocess.Popen[str]] = []
    try:
        for _ in range(count):
            procs.append(
                subprocess.Popen([sys.executable, "-c", SPIN], stdout=subprocess.PIPE, text=True)
            )
        for p in procs:
            assert p.stdout is not None and p.stdout.readline().strip() == "ready"
        yield procs
        assert [p.poll() for p in procs] == [None] * count  # busy until the end
    finally:
        for p in procs:
            p.terminate()
        for p in procs:
            try:
                p.wait(timeout=10)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()


def noisy_scattered(n: int = 3000) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(25)
    x = np.sort(rng.uniform(0.0, 6.0, n))
    return x, np.sin(3.0 * x) + 1e-3 * rng.normal(size=n)


def query_sets(x: np.ndarray, sizes: list[int]) -> list[np.ndarray]:
    """Queries across the data (ends included): unsorted, but every fourth set from the third."""
    rng = np.random.default_rng(7)
    sets = [rng.uniform(x[0], x[-1], size) for size in sizes]
    for q in sets[2::4]:
        q.sort()
    return sets


def hammer(shared, queries, repeats, with_std):
    """Each query set predicted ``repeats`` times in its own thread, all at once, on
    the one ``shared`` estimator; the answers as ``{thread: [answer, ...]}`` and the
    errors raised."""
    answers: dict[int, list[Any]] = {k: [] for k in range(len(queries))}
    errors: list[BaseException] = []
    start = threading.Barrier(len(queries))

    def run(k: int) -> None:
        try:
            start.wait()
            for _ in range(repeats):
                answers[k].append(shared.predict(queries[k], return_std=with_std[k]))
        except BaseException as exc:  # noqa: BLE001 - reported by the test
            errors.append(exc)

    threads = [threading.Thread(target=run, args=(k,)) for k in range(len(queries))]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    return answers, errors


def mismatches(answers, reference) -> list[tuple[int, int]]:
    """``(thread, repeat)`` of every answer that is not serial's, bit for bit."""
    bad = []
    for k, runs in answers.items():
        want = reference[k] if isinstance(reference[k], tuple) else (reference[k],)
        for r, got in enumerate(runs):
            got = got if isinstance(got, tuple) else (got,)
            if not all(np.array_equal(a, b) for a, b in zip(got, want)):
                bad.append((k, r))
    return bad


def check_threads_match_serial(setting, sizes, repeats, jobs, busy, big=None):
    x, y = noisy_scattered()
    queries = query_sets(x, sizes)
    # every other set also asks return_std (the noise, estimated on first use at a fixed h)
    with_std = [k % 2 == 1 for k in range(len(sizes))]
    with busy_processes(busy):
        # the reference: an estimator of its own, serial, asked one query set at a time
        serial = ThirdDerivativeEstimator(**setting).fit(x, y)
        reference = [serial.predict(q, return_std=s) for q, s in zip(queries, with_std)]
        shared = ThirdDerivativeEstimator(n_jobs=jobs, **setting).fit(x, y)
        assert (shared.h_, shared.degree_) == (serial.h_, serial.degree_)
        answers, errors = hammer(shared, queries, repeats, with_std)
        assert errors == []
        assert all(len(runs) == repeats for runs in answers.values())
        assert mismatches(answers, reference) == []
        if big is not None:  # predict(n_jobs=jobs) alone, one query set, repeatedly
            q, want = queries[big], reference[big]
            want = want[0] if isinstance(want, tuple) else want
            assert all(np.array_equal(shared.predict(q), want) for _ in range(repeats))
    assert blas_limit().depth == 0


SETTINGS = [pytest.param({"h": 0.15, "degree": 5}, id="fixed"), pytest.param({}, id="defaults")]


@pytest.mark.filterwarnings("ignore::sph3learn.exceptions.Sph3learnWarning")  # the ends' zone
@pytest.mark.parametrize("setting", SETTINGS)
def test_threads_and_n_jobs_give_serial_bits_under_load_quick(setting):
    # 3 threads, 3 times each, one busy process; 5e4 queries make 2 chunks over threads
    check_threads_match_serial(setting, [5 * 10**4, 700, 3000], repeats=3, jobs=2, busy=1, big=0)


@pytest.mark.slow
@pytest.mark.filterwarnings("ignore::sph3learn.exceptions.Sph3learnWarning")  # the ends' zone
@pytest.mark.parametrize("setting", SETTINGS)
def test_eight_threads_and_n_jobs_8_give_serial_bits_under_load(setting):
    # 8 user threads on one estimator fitted with n_jobs=8, 20 times each: thread 0 asks
    # 2e5 queries (10 chunks over min(8, 10, cores) threads of its own), the others 1 to
    # 45_000 (2 chunks), the small ones with return_std; then predict(n_jobs=8) on the
    # 2e5 queries alone, 20 times
    sizes = [2 * 10**5, 500, 45_000, 64, 20_000, 7, 5_000, 1]
    check_threads_match_serial(setting, sizes, repeats=20, jobs=8, busy=2, big=0)
