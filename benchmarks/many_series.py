"""Many series (issue 15, item 5): a groupby's f''' serially and over ``n_jobs`` processes.

Measures, on ``--series`` noisy trajectories (``sin`` of a random amplitude and
phase plus 1e-3 noise) of ``--points`` samples each at their own irregular x:

* the defaults (``h="auto"``) serially and with ``n_jobs``, wall and CPU time
  (the caller's, and the worker processes' read from ``/proc``), the worker
  start-up and the pickled size of the work, with the load average;
* a fixed ``h`` and degree on one shared regular grid (the cached-weights fast
  path, every group in one sparse product) against a per-group
  ``scipy.signal.savgol_filter`` loop and the per-group
  ``groupby(...).transform(third_derivative)``.

Run: ``python benchmarks/many_series.py [--series 1000] [--points 300] [--jobs 2]
[--repeat 1] [--skip-auto]``; results go to docs/many_series.md by hand.
"""

from __future__ import annotations

import argparse
import os
import pickle
import time
import warnings
from collections.abc import Callable
from typing import Any

import numpy as np
import pandas as pd
from scipy.signal import savgol_filter

from sph3learn import Sph3learnWarning, third_derivative


def trajectories(series: int, points: int, shared: bool, seed: int = 0) -> pd.DataFrame:
    """Long frame ``traj, t, pos``: ``series`` noisy sines, rows grouped by trajectory."""
    rng = np.random.default_rng(seed)
    grid = np.linspace(0.0, 6.0, points)
    t = np.tile(grid, series) if shared else np.sort(rng.uniform(0.0, 6.0, (series, points)))
    t = t.reshape(series, points)
    amp = rng.uniform(0.5, 2.0, (series, 1))
    phase = rng.uniform(0.0, 2 * np.pi, (series, 1))
    pos = amp * np.sin(t + phase) + 1e-3 * rng.standard_normal((series, points))
    return pd.DataFrame(
        {"traj": np.repeat(np.arange(series), points), "t": t.ravel(), "pos": pos.ravel()}
    )


def timed(func: Callable[[], Any]) -> tuple[float, float, Any]:
    """Wall and caller CPU seconds of ``func()``, and its result."""
    cpu, wall = time.process_time(), time.perf_counter()
    out = func()
    return time.perf_counter() - wall, time.process_time() - cpu, out


def worker_cpu() -> dict[int, float]:
    """CPU seconds used so far by each live child of this process (joblib's workers; ``/proc``)."""
    used, me = {}, os.getpid()
    for entry in os.listdir("/proc"):
        if not entry.isdigit():
            continue
        try:
            with open(f"/proc/{entry}/stat") as fh:
                fields = fh.read().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[1]) == me:  # fields[1] is the parent pid
            used[int(entry)] = (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")
    return used


def spent(before: dict[int, float]) -> list[float]:
    """Each child's CPU seconds since ``before`` (largest first)."""
    now = worker_cpu()
    return sorted((now[pid] - before.get(pid, 0.0) for pid in now), reverse=True)


def _spin(seed: int, reps: int = 3000) -> float:
    """Small dense solves in a loop: the machine's parallel ceiling, free of sph3learn."""
    rng = np.random.default_rng(seed)
    A, b, s = rng.standard_normal((12, 12)) + 12 * np.eye(12), rng.standard_normal(12), 0.0
    for _ in range(reps):
        s += float(np.linalg.solve(A, b)[0])
        b = 0.999 * b + 0.001
    return s


def ceiling(jobs: int) -> float:
    """n_jobs / serial wall-time ratio of :func:`_spin` tasks now (0.5 on 2 idle cores)."""
    from joblib import Parallel, delayed

    tasks = range(8 * jobs)
    t0 = time.perf_counter()
    [_spin(i) for i in tasks]
    serial = time.perf_counter() - t0
    t0 = time.perf_counter()
    Parallel(n_jobs=jobs, prefer="processes")(delayed(_spin)(i) for i in tasks)
    return (time.perf_counter() - t0) / serial


def busy() -> float:
    """CPU seconds all processes of the machine have used (``/proc/stat``, idle excluded)."""
    with open("/proc/stat") as fh:
        ticks = [int(v) for v in fh.readline().split()[1:]]
    return (sum(ticks) - ticks[3] - ticks[4]) / os.sysconf("SC_CLK_TCK")  # less idle, iowait


def load() -> str:
    return "/".join(f"{v:.2f}" for v in os.getloadavg())


def auto_case(args: argparse.Namespace) -> None:
    df = trajectories(args.series, args.points, shared=False)
    gb = df.groupby("traj")["pos"]
    from joblib import Parallel, delayed

    t0 = time.perf_counter()
    Parallel(n_jobs=args.jobs, prefer="processes")(delayed(len)(range(i)) for i in range(4))
    start = time.perf_counter() - t0
    t0 = time.perf_counter()
    Parallel(n_jobs=args.jobs, prefer="processes")(delayed(len)(range(i)) for i in range(4))
    rerun = time.perf_counter() - t0
    small = df[df["traj"] < 2 * args.jobs].groupby("traj")["pos"]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", Sph3learnWarning)
        before = worker_cpu()
        t0 = time.perf_counter()
        third_derivative(small, x="t", n_jobs=args.jobs)  # workers import sph3learn
        first = time.perf_counter() - t0
        first_cpu = sum(spent(before))
        t0 = time.perf_counter()
        third_derivative(small, x="t")
        first_serial = time.perf_counter() - t0
    parts = [g for _, g in df.groupby("traj")]
    size = len(pickle.dumps([(g["t"].to_numpy(), g["pos"].to_numpy()) for g in parts]))
    print(f"load before: {load()} (1/5/15 min), {os.cpu_count()} cores")
    print(f"loky worker start-up (first call): {start:.2f} s; warm no-op call: {rerun:.3f} s")
    print(f"pickled x and y of all series: {size / 1e6:.1f} MB")
    print(
        f"first n_jobs call on {2 * args.jobs} series (workers import sph3learn): {first:.2f} s "
        f"wall, {first_cpu:.2f} s workers' CPU; the same serially {first_serial:.2f} s"
    )
    print(
        "| run | serial wall s | serial CPU s | n_jobs wall s | workers' CPU s | ratio "
        "| busiest worker's CPU / serial CPU | ceiling before/after "
        "| other processes' cores, serial/n_jobs | load |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|")
    for r in range(args.repeat):
        pre = ceiling(args.jobs)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", Sph3learnWarning)
            machine = busy()
            s_wall, s_cpu, ref = timed(lambda: third_derivative(gb, x="t"))
            s_others = (busy() - machine - s_cpu) / s_wall
            before, machine = worker_cpu(), busy()
            p_wall, p_cpu, out = timed(lambda: third_derivative(gb, x="t", n_jobs=args.jobs))
            w_cpu = spent(before)
            p_others = (busy() - machine - p_cpu - sum(w_cpu)) / p_wall
        diff = float(np.max(np.abs(out.to_numpy() - ref.to_numpy())))
        assert diff <= 1e-9 * float(np.max(np.abs(ref.to_numpy()))), diff
        print(
            f"| {r + 1} | {s_wall:.1f} | {s_cpu:.1f} | {p_wall:.1f} | "
            f"{' + '.join(f'{c:.1f}' for c in w_cpu if c > 0.05)} (+{p_cpu:.1f} caller) | "
            f"{p_wall / s_wall:.2f} | {w_cpu[0] / s_cpu:.2f} | "
            f"{pre:.2f}/{ceiling(args.jobs):.2f} | {max(s_others, 0):.2f}/{max(p_others, 0):.2f} "
            f"| {load()} |",
            flush=True,
        )
    per = 1e3 * s_wall / args.series
    print(f"max |n_jobs - serial|: {diff:.1e}; serial per series: {per:.0f} ms")


def fast_case(args: argparse.Namespace) -> None:
    df = trajectories(args.series, args.points, shared=True)
    dx = 6.0 / (args.points - 1)
    h, degree = 0.6, 4
    window = 2 * int(round(h / dx)) + 1  # savgol's half-width at h
    values = df["pos"].to_numpy().reshape(args.series, args.points)

    def savgol() -> list[np.ndarray]:
        return [
            savgol_filter(g.to_numpy(), window, degree, deriv=3, delta=dx)
            for _, g in df.groupby("traj")["pos"]
        ]

    def stacked() -> pd.Series:
        return third_derivative(df.groupby("traj")["pos"], x="t", h=h, degree=degree)

    def per_group() -> pd.Series:
        framed = df.set_index("t").groupby("traj")["pos"]
        return framed.transform(third_derivative, h=h, degree=degree)

    print(f"\nfixed h={h}, degree={degree}, shared x; savgol window {window}; load {load()}")
    print("| path | best wall s of 3 |")
    print("|---|---|")
    for name, func in [
        ("third_derivative(groupby, h, degree): one stacked product", stacked),
        ("groupby.transform(third_derivative, h, degree): per group, cached W", per_group),
        ("per-group scipy.signal.savgol_filter loop", savgol),
        ("savgol_filter on the (series, points) array, axis=1", None),
    ]:
        if func is None:

            def func() -> np.ndarray:
                return savgol_filter(values, window, degree, deriv=3, delta=dx, axis=1)

        best = min(timed(func)[0] for _ in range(3))
        print(f"| {name} | {best:.3f} |", flush=True)
    ref = stacked().to_numpy()
    diff = float(np.max(np.abs(ref - per_group().to_numpy())))
    print(f"max |stacked - per group|: {diff:.1e} (estimates of order {np.max(np.abs(ref)):.1f})")


def fixed_irregular_case(args: argparse.Namespace) -> None:
    """Fixed h and degree at each group's own x: one weight matrix per group, over n_jobs."""
    df = trajectories(args.series, args.points, shared=False)
    gb = df.groupby("traj")["pos"]
    small = df[df["traj"] < 2 * args.jobs].groupby("traj")["pos"]
    third_derivative(small, x="t", h=0.6, degree=4, n_jobs=args.jobs)  # warm workers
    pre = ceiling(args.jobs)
    s_wall, s_cpu, ref = timed(lambda: third_derivative(gb, x="t", h=0.6, degree=4))
    p_wall, _, out = timed(lambda: third_derivative(gb, x="t", h=0.6, degree=4, n_jobs=args.jobs))
    assert np.array_equal(out.to_numpy(), ref.to_numpy())
    print(
        f"\nfixed h=0.6, degree=4, each group's own x (a weight matrix per group): serial "
        f"{s_wall:.2f} s, n_jobs={args.jobs} {p_wall:.2f} s, ratio {p_wall / s_wall:.2f}; "
        f"ceiling {pre:.2f}/{ceiling(args.jobs):.2f}; load {load()}"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--series", type=int, default=1000)
    parser.add_argument("--points", type=int, default=300)
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--repeat", type=int, default=1)
    parser.add_argument("--skip-auto", action="store_true")
    parser.add_argument("--skip-fast", action="store_true")
    args = parser.parse_args()
    if not args.skip_auto:
        auto_case(args)
    if not args.skip_fast:
        fast_case(args)
        fixed_irregular_case(args)


if __name__ == "__main__":
    main()
