"""n_jobs: query-parallel predictions equal serial ones bit for bit (the chunks are fixed by
the queries alone, whatever the thread count)."""

import threading

import numpy as np
import pytest

from sph3learn import ThirdDerivativeEstimator, parallel
from sph3learn.local.estimate import LocalEstimate
from sph3learn.parallel import MIN_QUERIES_PER_JOB, map_queries, query_chunks, resolve_n_jobs


def test_resolve_n_jobs():
    assert resolve_n_jobs(None) == 1 and resolve_n_jobs(1) == 1 and resolve_n_jobs(-1) >= 1
    for bad in (0, 1.5, "2"):
        with pytest.raises(ValueError, match="n_jobs must be None or a non-zero integer"):
            resolve_n_jobs(bad)


def test_map_queries_restores_the_order_and_joins_fields():
    q = np.random.default_rng(0).uniform(0, 1, 2 * MIN_QUERIES_PER_JOB + 7)
    seen = []

    def evaluate(chunk):
        seen.append(len(chunk))
        assert np.all(np.diff(chunk) >= 0)  # 1-D chunks are sorted stretches
        return LocalEstimate(chunk * 2.0, None)

    out = map_queries(evaluate, q, 2)
    assert sorted(seen) == [MIN_QUERIES_PER_JOB + 3, MIN_QUERIES_PER_JOB + 4]
    np.testing.assert_array_equal(out.values, 2.0 * q)
    assert out.weight_norm is None
    assert map_queries(lambda c: c + 1.0, q[:100], 2).shape == (100,)  # too few: serial


@pytest.mark.parametrize("cores", [1, 2, 16])
def test_chunks_are_fixed_by_the_queries_and_threads_bounded(monkeypatch, cores):
    monkeypatch.setattr(parallel, "available_cores", lambda: cores)
    q = np.linspace(0.0, 1.0, 5 * MIN_QUERIES_PER_JOB + 3)
    assert query_chunks(len(q)) == 5
    layouts = {}
    for jobs in (1, 2, 3, 8):
        seen, threads, lock = [], set(), threading.Lock()

        def evaluate(chunk, seen=seen, threads=threads, lock=lock):
            with lock:
                seen.append((float(chunk[0]), len(chunk)))
                threads.add(threading.get_ident())
            return chunk * 2.0

        np.testing.assert_array_equal(map_queries(evaluate, q, jobs), 2.0 * q)
        layouts[jobs] = sorted(seen)
        assert len(threads) <= min(jobs, 5, cores)
        if min(jobs, cores) == 1:
            assert threads == {threading.get_ident()}  # no pool: in the calling thread
    assert len({tuple(layout) for layout in layouts.values()}) == 1  # the same chunks
    assert [n for _, n in layouts[1]] == [MIN_QUERIES_PER_JOB + 1] * 3 + [MIN_QUERIES_PER_JOB] * 2


def test_1d_predict_and_std_identical_with_two_threads():
    rng = np.random.default_rng(1)
    x = rng.uniform(0, 1, 60_000)
    y = np.sin(2 * np.pi * x) + 1e-4 * rng.normal(size=x.size)
    q = rng.uniform(0, 1, 3 * MIN_QUERIES_PER_JOB)  # unsorted
    setting = dict(h=0.05, degree=6)  # a fixed setting (the defaults: tests/test_threads.py)
    serial = ThirdDerivativeEstimator(**setting).fit(x, y).predict(q, return_std=True)
    threads = ThirdDerivativeEstimator(n_jobs=2, **setting).fit(x, y).predict(q, return_std=True)
    # one thread and two evaluate the same three chunks (query_chunks): the same bits.
    # Each chunk pads its anchors' windows to its own width, so a layout that followed
    # n_jobs differed in the last digits (2.4e-12 of the largest estimate, NumPy 2.4)
    for a, b in zip(serial, threads):
        np.testing.assert_array_equal(a, b)


def test_nd_partials_identical_with_two_threads():
    rng = np.random.default_rng(2)
    X = rng.uniform(0, 1, (3000, 2))
    q = rng.uniform(0.1, 0.9, (2 * MIN_QUERIES_PER_JOB + 10, 2))
    f = np.sin(2 * X[:, 0]) * np.cos(3 * X[:, 1])
    a = ThirdDerivativeEstimator(degree=4).fit(X, f).predict_partials(q)
    b = ThirdDerivativeEstimator(degree=4, n_jobs=2).fit(X, f).predict_partials(q)
    np.testing.assert_array_equal(a, b)
