"""Query-parallel predictions (``sph3learn/parallel.py``): serial against ``n_jobs=-1``.

Re-measures the numbers docs/measurements.md cites for ``map_queries`` and
``MIN_QUERIES_PER_JOB`` now that the chunks are fixed by the query count
(``query_chunks``): the serial time with those chunks, the serial time as one
call (the layout before, ``query_chunks`` forced to 1), ``n_jobs=-1``, and
whether ``n_jobs=-1`` gives serial's bits.

Cases (fit once, predict at all points unless stated):

* 1e6 i.i.d. 1-D particles, exact sin 2 pi x, defaults;
* 1e5 i.i.d. 1-D particles, same (the ``MIN_QUERIES_PER_JOB`` case: 1e5 queries);
* 1e5 2-D points, sin(2x) cos(3y), defaults;
* 2000 noisy scattered 1-D points (sin 3x, sigma 1e-3), defaults, 2e5 queries.

Best of ``--repeat`` (default 3) after one warm-up call.  Run:
``python benchmarks/query_split.py``.
"""

from __future__ import annotations

import argparse
import os
import time
import warnings
from collections.abc import Callable

import numpy as np

from sph3learn import ThirdDerivativeEstimator, parallel


def best(
    call: Callable[[np.ndarray], np.ndarray], q: np.ndarray, repeat: int
) -> tuple[float, np.ndarray]:
    """The fastest of ``repeat`` timed ``call(q)`` (after one warm-up) and the last result."""
    out = call(q)
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = call(q)
        times.append(time.perf_counter() - t0)
    return min(times), out


def cases(rng: np.random.Generator):
    x = rng.uniform(0, 1, 1_000_000)
    yield "1e6 i.i.d. 1-D, exact, defaults", x, np.sin(2 * np.pi * x), x
    x = rng.uniform(0, 1, 100_000)
    yield "1e5 i.i.d. 1-D, exact, defaults", x, np.sin(2 * np.pi * x), x
    X = rng.uniform(0, 1, (100_000, 2))
    yield "1e5 2-D, defaults", X, np.sin(2 * X[:, 0]) * np.cos(3 * X[:, 1]), X
    x = np.sort(rng.uniform(0, 6, 2000))
    y = np.sin(3 * x) + 1e-3 * rng.normal(size=x.size)
    yield "2e3 noisy 1-D, defaults, 2e5 queries", x, y, rng.uniform(x[0], x[-1], 200_000)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()
    warnings.simplefilter("ignore")
    print(f"cores available: {parallel.available_cores()}; load before: {os.getloadavg()}")
    print(
        "| case | serial (chunks) s | serial (one call) s | n_jobs=-1 s | speed-up "
        "| n_jobs=-1 == serial | max rel. diff one call vs chunks |"
    )
    print("|---|---|---|---|---|---|---|")
    chunks = parallel.query_chunks
    for name, X, y, q in cases(np.random.default_rng(0)):
        serial = ThirdDerivativeEstimator().fit(X, y)
        split = ThirdDerivativeEstimator(n_jobs=-1).fit(X, y)
        predict = serial.predict if np.ndim(X) == 1 else serial.predict_partials
        predict_split = split.predict if np.ndim(X) == 1 else split.predict_partials
        t_serial, a = best(predict, q, args.repeat)
        t_split, b = best(predict_split, q, args.repeat)
        parallel.query_chunks = lambda count: 1  # the layout before: one call
        try:
            t_one, c = best(predict, q, args.repeat)
        finally:
            parallel.query_chunks = chunks
        rel = float(np.max(np.abs(c - a)) / np.max(np.abs(a)))
        print(
            f"| {name} | {t_serial:.3f} | {t_one:.3f} | {t_split:.3f} | "
            f"{t_serial / t_split:.2f}x | {np.array_equal(a, b)} | {rel:.1e} |"
        )
    print(f"load after: {os.getloadavg()}")


if __name__ == "__main__":
    main()
