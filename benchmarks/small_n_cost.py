"""Cost of ``h="auto"`` against a fixed fit on short noisy 1-D series.

For ``n`` in (300, 1000), on a uniform grid and on sorted i.i.d. uniform
positions, ``SERIES`` noisy series ``sin(2 pi x + phase) + N(0, 1e-3)`` are
fitted and predicted at their own positions, once with the defaults
(``h="auto"``) and once with the setting ``h="auto"`` chose (``h_``,
``degree_``).  Prints milliseconds per series (best of ``REPEATS`` passes), wall
clock and process CPU time (steadier on a shared machine), and the auto / fixed
ratio.

Usage::

    python benchmarks/small_n_cost.py [--series 20] [--repeats 3]

To compare two versions of the package, run it with ``PYTHONPATH`` pointing at
each source tree in turn.
"""

from __future__ import annotations

import argparse
import time
import warnings

import numpy as np

import sph3learn
from sph3learn import ThirdDerivativeEstimator

SERIES = 20
REPEATS = 3
NOISE = 1e-3


def series(n: int, grid: bool, count: int, seed: int = 0) -> tuple[np.ndarray, list[np.ndarray]]:
    """Positions and ``count`` noisy series on them.

    Parameters
    ----------
    n : int
        Samples per series.
    grid : bool
        Uniform grid (else sorted i.i.d. uniform positions).
    count : int
        Number of series.
    seed : int
        Random seed.

    Returns
    -------
    x : ndarray (n,)
    ys : list of ndarray (n,)
    """
    rng = np.random.default_rng(seed)
    x = np.linspace(0.0, 1.0, n) if grid else np.sort(rng.uniform(0.0, 1.0, n))
    phases = rng.uniform(0.0, 2 * np.pi, count)
    return x, [np.sin(2 * np.pi * x + p) + rng.normal(0.0, NOISE, n) for p in phases]


def per_series_ms(
    x: np.ndarray, ys: list[np.ndarray], repeats: int, **params: object
) -> tuple[float, float]:
    """Best-of-``repeats`` milliseconds of one fit + predict, per series: wall and CPU.

    Parameters
    ----------
    x : ndarray (n,)
        Positions.
    ys : list of ndarray (n,)
        Series.
    repeats : int
        Passes over the series.
    **params
        Estimator parameters.

    Returns
    -------
    wall, cpu : float
    """
    ThirdDerivativeEstimator(**params).fit(x, ys[0]).predict(x)  # warm up
    wall = cpu = np.inf
    for _ in range(repeats):
        start, start_cpu = time.perf_counter(), time.process_time()
        for y in ys:
            ThirdDerivativeEstimator(**params).fit(x, y).predict(x)
        wall = min(wall, (time.perf_counter() - start) / len(ys))
        cpu = min(cpu, (time.process_time() - start_cpu) / len(ys))
    return 1e3 * wall, 1e3 * cpu


def main() -> None:
    """Print the table."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--series", type=int, default=SERIES)
    parser.add_argument("--repeats", type=int, default=REPEATS)
    args = parser.parse_args()
    warnings.simplefilter("ignore")
    print(f"sph3learn from {sph3learn.__file__}")
    head = f"{'case':10s} {'auto ms':>9s} {'fixed ms':>9s} {'ratio':>7s}"
    print(head + "   (CPU: auto, fixed, ratio)")
    for n in (300, 1000):
        for grid in (True, False):
            x, ys = series(n, grid, args.series)
            chosen = ThirdDerivativeEstimator().fit(x, ys[0])
            fixed = {"h": float(np.median(chosen.h_)), "degree": int(np.max(chosen.degree_))}
            auto, auto_cpu = per_series_ms(x, ys, args.repeats)
            fix, fix_cpu = per_series_ms(x, ys, args.repeats, **fixed)
            name = f"{'grid' if grid else 'iid'}{n}"
            print(
                f"{name:10s} {auto:9.1f} {fix:9.2f} {auto / fix:7.1f}   "
                f"({auto_cpu:.1f}, {fix_cpu:.2f}, {auto_cpu / fix_cpu:.1f})"
            )


if __name__ == "__main__":
    main()

# One run on the development machine (2 cores, shared, load average about 4), 20
# series, best of 3, wall-clock ms per series (fit + predict).  "before" is the
# tree at 31443e7; "after" is that tree with the small-n changes (c6cb743, b856df6,
# 9f41fb5, 9b08363, dc50299) applied, so that both exclude the concurrent estimator
# work.  The results are unchanged to rounding (tests/test_ladder_speed.py).
#
#   case       auto before  auto after  fixed  ratio before  ratio after
#   grid300        127-160          44    3.2         41-43           13
#   iid300         141-167       54-61    2.5         48-54           23
#   grid1000       240-320      97-102    4.2         49-58        21-25
#   iid1000        276-310     153-156    4.1         64-75           37
