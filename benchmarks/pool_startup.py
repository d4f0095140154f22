"""``n_jobs=8`` on 4 series against serial and an empty process pool's start-up (issue 25).

Issue 25 asks that ``n_jobs=8`` on 4 series start at most 4 worker processes
and cost at most the serial time plus an empty pool's start-up.  For 4 noisy
series (``sin`` of four amplitudes plus 1e-3 noise) of ``--points`` samples at
one shared irregular x, fitted with the defaults (``h="auto"``) through
``third_derivative(DataFrame, n_jobs=...)``, this measures (median of
``--repeat``):

* **serial**: ``n_jobs=None``, in this process;
* **cold**: ``n_jobs=8`` with no pool alive (loky's workers are shut down before
  each call): the start-up, the workers' import of sph3learn and the fits;
* **warm**: ``n_jobs=8`` again at once, on the pool the cold call left;
* **empty**: an empty loky pool's start-up, the same worker count
  (:func:`sph3learn.batch.worker_count`) running one no-op task each from no
  pool alive; **empty + import**: the same, each task importing sph3learn.

The bound is ``serial + empty``; the worker count is the loky processes this
process has after the call (resource trackers left out), against
``min(4, cores)``.  Run: ``python benchmarks/pool_startup.py [--points 300 3000
30000] [--repeat 5]``.
"""

from __future__ import annotations

import argparse
import os
import statistics
import time
import warnings
from collections.abc import Callable
from typing import Any

import numpy as np
import pandas as pd
from joblib import Parallel, delayed
from joblib.externals.loky import get_reusable_executor

from sph3learn import Sph3learnWarning, batch, third_derivative

SERIES, JOBS = 4, 8


def frame(points: int, seed: int = 0) -> pd.DataFrame:
    """4 noisy sines on one sorted irregular x (the DataFrame's index)."""
    rng = np.random.default_rng(seed)
    x = np.sort(rng.uniform(0.0, 6.0, points))
    amp = np.arange(1, SERIES + 1)[None, :]
    Y = amp * np.sin(x)[:, None] + 1e-3 * rng.standard_normal((points, SERIES))
    return pd.DataFrame(Y, index=x, columns=list("abcd")[:SERIES])


def children(word: str = "loky") -> list[int]:
    """This process's child processes whose command line holds ``word`` (trackers left out)."""
    me, found = os.getpid(), []
    for entry in os.listdir("/proc"):
        if not entry.isdigit():
            continue
        try:
            with open(f"/proc/{entry}/stat") as fh:
                parent = int(fh.read().rsplit(")", 1)[1].split()[1])
            with open(f"/proc/{entry}/cmdline", "rb") as fh:
                command = fh.read().replace(b"\0", b" ").decode(errors="replace")
        except (OSError, ValueError, IndexError):
            continue
        if parent == me and word in command and "resource_tracker" not in command:
            found.append(int(entry))
    return found


def no_pool() -> None:
    """Shut loky's reusable pool down and wait until its workers are gone."""
    get_reusable_executor().shutdown(wait=True, kill_workers=True)
    for _ in range(200):
        if not children():
            return
        time.sleep(0.01)


def seconds(func: Callable[[], Any]) -> tuple[float, Any]:
    t0 = time.perf_counter()
    out = func()
    return time.perf_counter() - t0, out


def _import_sph3learn(i: int) -> int:
    import sph3learn.batch  # noqa: F401 - the import is the work

    return i


def empty_pool(workers: int, imports: bool) -> float:
    """Seconds for ``workers`` fresh loky workers to run one no-op task each."""
    no_pool()
    task = _import_sph3learn if imports else abs
    elapsed, _ = seconds(
        lambda: Parallel(n_jobs=workers, backend="loky")(delayed(task)(i) for i in range(workers))
    )
    return elapsed


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--points", type=int, nargs="+", default=[300, 3000, 30000])
    parser.add_argument("--repeat", type=int, default=5)
    args = parser.parse_args()
    warnings.simplefilter("ignore", Sph3learnWarning)
    workers = batch.worker_count(JOBS, SERIES)
    print(
        f"cores available: {batch.available_cores()}; n_jobs={JOBS} on {SERIES} series -> "
        f"worker_count {workers}; load before: " + "/".join(f"{v:.2f}" for v in os.getloadavg())
    )
    empty = statistics.median(empty_pool(workers, False) for _ in range(args.repeat))
    imported = statistics.median(empty_pool(workers, True) for _ in range(args.repeat))
    print(f"empty pool start-up: {empty:.3f} s; empty + import sph3learn: {imported:.3f} s")
    print(
        "| points per series | serial s | n_jobs=8 cold s | n_jobs=8 warm s | bound serial+empty s "
        "| cold/bound | warm/bound | loky workers seen (max) | equal to serial |"
    )
    print("|---|---|---|---|---|---|---|---|---|")
    for points in args.points:
        df = frame(points)
        serial_times, cold_times, warm_times, seen = [], [], [], []
        equal = True
        for _ in range(args.repeat):
            t, ref = seconds(lambda: third_derivative(df))  # noqa: B023 - called at once
            serial_times.append(t)
            no_pool()
            t, cold = seconds(lambda: third_derivative(df, n_jobs=JOBS))  # noqa: B023
            cold_times.append(t)
            seen.append(len(children()))
            t, warm = seconds(lambda: third_derivative(df, n_jobs=JOBS))  # noqa: B023
            warm_times.append(t)
            seen.append(len(children()))
            equal &= np.array_equal(cold.to_numpy(), ref.to_numpy())
            equal &= np.array_equal(warm.to_numpy(), ref.to_numpy())
        serial = statistics.median(serial_times)
        cold_s, warm_s = statistics.median(cold_times), statistics.median(warm_times)
        bound = serial + empty
        print(
            f"| {points} | {serial:.3f} | {cold_s:.3f} | {warm_s:.3f} | {bound:.3f} | "
            f"{cold_s / bound:.2f} | {warm_s / bound:.2f} | {max(seen)} | {equal} |"
        )
    no_pool()
    print("load after: " + "/".join(f"{v:.2f}" for v in os.getloadavg()))


if __name__ == "__main__":
    main()
