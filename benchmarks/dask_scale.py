"""sph3learn.dask at scale: wall time, peak RSS per worker, 1 vs 2 workers.

Cases (each on a fresh ``distributed.LocalCluster`` of ``w`` worker processes,
one thread each):

* ``1d``: ``n`` sorted i.i.d. uniform particles on [0, 1] and ``sin 2 pi x``,
  written to a zarr store under ``--tmp`` in chunks (``x`` from exponential
  spacings, chunk by chunk: no process ever holds all of them); f''' at every
  particle with the defaults (``h="auto"`` chosen on the middle 2e6) is
  written back to zarr;
* ``3d``: ``n`` i.i.d. uniform points in the unit cube, ``f = sin 2x cos 3y + z^2``,
  written to Parquet; :func:`sph3learn.dask.fit_predict_frame` (degree 3,
  ``K`` nearest) writes f_xxx back to Parquet;
* ``equal``: the 1e6 1-D case against the in-memory estimator.

Peak RSS: every worker process (and the driver) is sampled with psutil every
50 ms by a thread of the driver.  Results go to ``benchmarks/results/dask_scale.json``.

Usage::

    python benchmarks/dask_scale.py --case 1d --n 1e7 --workers 1 2
    python benchmarks/dask_scale.py --case 1d --n 1e8 --workers 2
    python benchmarks/dask_scale.py --case 3d --n 1e6 --workers 1 2
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import threading
import time
from pathlib import Path

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")  # one core per worker process: the scaling is dask's

import numpy as np  # noqa: E402
import psutil  # noqa: E402

RESULTS = Path(__file__).resolve().parent / "results" / "dask_scale.json"
CHUNK_1D = 1_000_000
CHUNK_3D = 500_000


class PeakRSS:
    """Largest RSS of each sampled process, polled by a daemon thread."""

    def __init__(self, pids: dict[str, int], every: float = 0.05) -> None:
        self.procs = {name: psutil.Process(pid) for name, pid in pids.items()}
        self.peak = dict.fromkeys(pids, 0)
        self.every = every
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)

    def _run(self) -> None:
        while not self._stop.is_set():
            for name, proc in self.procs.items():
                try:
                    self.peak[name] = max(self.peak[name], proc.memory_info().rss)
                except psutil.Error:
                    pass
            time.sleep(self.every)

    def __enter__(self) -> PeakRSS:
        self._thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self._stop.set()
        self._thread.join()


def _spacings(i: int, size: int, seed: int) -> np.ndarray:
    return np.random.default_rng([seed, i]).exponential(size=size)


def _x_chunk(i: int, size: int, seed: int, offset: float, total: float) -> np.ndarray:
    return (offset + np.cumsum(_spacings(i, size, seed))) / total


def write_1d(path: Path, n: int, seed: int = 0) -> None:
    """Sorted i.i.d. uniform x (order statistics from exponential spacings) and sin 2 pi x."""
    import dask
    import dask.array as da

    sizes = [min(CHUNK_1D, n - s) for s in range(0, n, CHUNK_1D)]
    sums = dask.compute(*[dask.delayed(lambda i, m: _spacings(i, m, seed).sum())(i, m)
                          for i, m in enumerate(sizes)])  # fmt: skip
    total = float(np.sum(sums)) + float(np.random.default_rng([seed, 2**31]).exponential())
    offsets = np.concatenate([[0.0], np.cumsum(sums)[:-1]])
    x = da.concatenate([
        da.from_delayed(dask.delayed(_x_chunk)(i, m, seed, offsets[i], total), (m,), float)
        for i, m in enumerate(sizes)
    ])  # fmt: skip
    x = x.rechunk(CHUNK_1D)
    y = da.sin(2 * np.pi * x)
    da.to_zarr(x, str(path / "x"), overwrite=True)
    da.to_zarr(y, str(path / "y"), overwrite=True)


def write_3d(path: Path, n: int, seed: int = 0) -> None:
    """i.i.d. uniform points in the unit cube, f = sin 2x cos 3y + z^2, as Parquet."""
    import dask
    import dask.dataframe as dd
    import pandas as pd

    def part(i: int, m: int) -> pd.DataFrame:
        X = np.random.default_rng([seed, i]).uniform(0.0, 1.0, (m, 3))
        f = np.sin(2 * X[:, 0]) * np.cos(3 * X[:, 1]) + X[:, 2] ** 2
        return pd.DataFrame({"x": X[:, 0], "y": X[:, 1], "z": X[:, 2], "f": f})

    sizes = [min(CHUNK_3D, n - s) for s in range(0, n, CHUNK_3D)]
    meta = part(0, 1).iloc[:0]
    df = dd.from_delayed([dask.delayed(part)(i, m) for i, m in enumerate(sizes)], meta=meta)
    df.to_parquet(str(path), write_index=False, overwrite=True)


def run_1d(client, path: Path, out: Path) -> dict:
    import dask.array as da

    from sph3learn.dask import SortedSeriesEstimator

    x = da.from_zarr(str(path / "x"))
    y = da.from_zarr(str(path / "y"))
    t0 = time.perf_counter()
    est = SortedSeriesEstimator().fit(x, y)
    t_fit = time.perf_counter() - t0
    d3 = est.predict()
    da.to_zarr(d3, str(out), overwrite=True)
    t_all = time.perf_counter() - t0
    check = da.from_zarr(str(out))
    mid = check[len(check) // 2 : len(check) // 2 + 1000].compute()
    xm = x[len(check) // 2 : len(check) // 2 + 1000].compute()
    err = float(np.max(np.abs(mid + (2 * np.pi) ** 3 * np.cos(2 * np.pi * xm))) / (2 * np.pi) ** 3)
    return {
        "fit_s": t_fit, "wall_s": t_all, "h": float(est.estimator_.h_),
        "degree": int(est.estimator_.degree_), "halo": est.halo_, "chunks": len(x.chunks[0]),
        "rel_err_mid": err, "nan_out": int(da.isnan(check).sum().compute()),
    }  # fmt: skip


def run_3d(client, path: Path, out: Path) -> dict:
    import dask.dataframe as dd

    from sph3learn.dask import PointCloudEstimator

    df = dd.read_parquet(str(path))
    t0 = time.perf_counter()
    both = df[["x", "y", "z", "f"]].to_dask_array(lengths=True)
    est = PointCloudEstimator(degree=3).fit(both[:, :3], both[:, 3])
    t_fit = time.perf_counter() - t0
    res = dd.from_dask_array(est.predict(), columns="d3f", index=df.index)
    res.to_frame().to_parquet(str(out), overwrite=True)
    t_all = time.perf_counter() - t0
    back = dd.read_parquet(str(out))["d3f"]
    return {
        "fit_s": t_fit, "wall_s": t_all, "rows_out": int(back.count().compute()),
        "cells": list(est.cells_), "halo": est.halo_, "K": int(est.estimator_.neighbours_),
    }  # fmt: skip


def run_equal(client, n: int) -> dict:
    import dask.array as da

    from sph3learn import ThirdDerivativeEstimator
    from sph3learn.dask import SortedSeriesEstimator

    x = np.sort(np.random.default_rng(0).uniform(0.0, 1.0, n))
    y = np.sin(2 * np.pi * x)
    out = {}
    for label, params in (("fixed_h", {"h": 0.002}), ("defaults", {})):
        ref = ThirdDerivativeEstimator(**params).fit(x, y)
        r = ref.predict(x)
        est = SortedSeriesEstimator(**params).fit(da.from_array(x, chunks=n // 8), y)
        d = est.predict().compute()
        q = np.concatenate([est.first_[1:], est.first_[1:] - 0.99 * est.halo_])
        dq = est.predict(q).compute()
        out[label] = {
            "rel_all": float(np.max(np.abs(d - r)) / np.max(np.abs(r))),
            "rel_edges": float(np.max(np.abs(dq - ref.predict(q))) / np.max(np.abs(r))),
            "h": float(ref.h_),
        }
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--case", choices=["1d", "3d", "equal"], required=True)
    ap.add_argument("--n", type=float, default=1e6)
    ap.add_argument("--workers", type=int, nargs="+", default=[2])
    ap.add_argument("--tmp", default="/tmp/sph3learn_dask_bench")
    ap.add_argument("--keep", action="store_true", help="keep the data files")
    ap.add_argument(
        "--no-trim", action="store_true",
        help="workers without distributed's MALLOC_TRIM_THRESHOLD_=65536 (glibc's default)",
    )  # fmt: skip
    args = ap.parse_args()
    import dask
    from distributed import Client, LocalCluster

    if args.no_trim:  # distributed sets it for workers; glibc's dynamic threshold is faster here
        key = "distributed.nanny.pre-spawn-environ.MALLOC_TRIM_THRESHOLD_"
        dask.config.set({key: str(2**40)})

    n = int(args.n)
    tmp = Path(args.tmp)
    tmp.mkdir(parents=True, exist_ok=True)
    data, out = tmp / f"{args.case}_{n}", tmp / f"{args.case}_{n}_d3"
    records = []
    try:
        if args.case != "equal":
            with LocalCluster(n_workers=2, threads_per_worker=1, dashboard_address=None) as c:
                with Client(c):
                    t0 = time.perf_counter()
                    (write_1d if args.case == "1d" else write_3d)(data, n)
                    print(f"wrote {args.case} n={n:.0e} in {time.perf_counter() - t0:.1f} s")
        for w in args.workers:
            with LocalCluster(
                n_workers=w, threads_per_worker=1, processes=True, dashboard_address=None,
                memory_limit=0,
            ) as cluster, Client(cluster) as client:  # fmt: skip
                pids = {f"worker{i}": pid for i, pid in enumerate(client.run(os.getpid).values())}
                pids["driver"] = os.getpid()
                with PeakRSS(pids) as rss:
                    if args.case == "1d":
                        rec = run_1d(client, data, out)
                    elif args.case == "3d":
                        rec = run_3d(client, data, out)
                    else:
                        rec = run_equal(client, n)
                rec.update(case=args.case, n=n, workers=w, load=os.getloadavg()[0])
                rec["malloc_trim_65536"] = not args.no_trim
                rec["peak_rss_mb"] = {k: v / 2**20 for k, v in rss.peak.items()}
                print(json.dumps(rec))
                records.append(rec)
    finally:
        if not args.keep:
            shutil.rmtree(data, ignore_errors=True)
            shutil.rmtree(out, ignore_errors=True)
    old = json.loads(RESULTS.read_text()) if RESULTS.exists() else []
    RESULTS.parent.mkdir(parents=True, exist_ok=True)
    RESULTS.write_text(json.dumps(old + records, indent=1))


if __name__ == "__main__":
    main()
