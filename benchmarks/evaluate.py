"""Run one (problem, method) case: in process, or in a time-limited subprocess.

A :class:`Scheduler` predicts each case's time from the same method's time at
the previous size (power law, exponent clipped to [1, 2]) and skips the case
with a note when the prediction exceeds the per-case cap or the run's overall
time budget.  Cases predicted to be slow, and every case with n >= 1e6, run in
a subprocess with a hard timeout, so a slow method cannot hang the harness.
"""

from __future__ import annotations

import math
import time
import warnings
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray
from peers import Method, get_method, methods_for
from problems import Data, Problem, make_data
from timing import median_time, run_worker, tracemalloc_peak


def rel_mae(est: NDArray[np.float64], true: NDArray[np.float64], mask: NDArray[np.bool_]) -> float:
    """``mean |est - true| / mean |true|`` over ``mask`` (NaN if empty)."""
    if not mask.any():
        return float("nan")
    return float(np.mean(np.abs(est[mask] - true[mask])) / np.mean(np.abs(true[mask])))


def score(data: Data, est: NDArray[np.float64]) -> dict[str, float]:
    """Relative MAE on interior points and on all points with finite values."""
    est = np.asarray(est, dtype=np.float64).reshape(-1)
    finite = np.isfinite(est)
    return {
        "err_interior": rel_mae(est, data.true3, finite & data.interior),
        "err_all": rel_mae(est, data.true3, finite),
        "coverage": float(finite.mean()),
    }


def methods_of(p: Problem, data: Data) -> list[Method]:
    """Method configurations for a problem."""
    return methods_for(p.n, p.layout, p.noise, p.sigma, data.dx)


def run_inline(data: Data, m: Method, repeats: int, budget: float, mem_below: float) -> dict:
    """Time ``m`` on ``data`` in this process; tracemalloc peak if the call is cheap."""
    with warnings.catch_warnings(), np.errstate(all="ignore"):
        warnings.simplefilter("ignore")
        try:
            med, runs, est = median_time(lambda: m.fn(data.x, data.f, data.x), repeats, budget)
        except Exception as exc:  # a peer failing is a result, not a crash
            return {"status": "error", "note": f"{type(exc).__name__}: {str(exc)[:160]}"}
        row: dict[str, Any] = {"status": "ok", "time": med, "runs": len(runs), **score(data, est)}
        if med <= mem_below:
            row["mem_bytes"] = tracemalloc_peak(lambda: m.fn(data.x, data.f, data.x))
            row["mem_kind"] = "tracemalloc peak"
    return row


def worker_task(p: Problem, method: str, repeats: int, budget: float) -> dict[str, Any]:
    """The JSON task :func:`run_task` understands."""
    return {"problem": p.to_dict(), "method": method, "repeats": repeats, "budget": budget}


def run_task(task: dict[str, Any]) -> dict[str, Any]:
    """Body of the subprocess worker: rebuild the data, run, report RSS."""
    from timing import max_rss_bytes

    p = Problem(**task["problem"])
    data = make_data(p)
    m = get_method(task["method"], p.n, p.layout, p.noise, p.sigma, data.dx)
    before = max_rss_bytes()
    row = run_inline(data, m, task["repeats"], task["budget"], mem_below=-1.0)
    row.update(mem_bytes=max_rss_bytes(), mem_before_bytes=before, mem_kind="ru_maxrss child")
    return row


@dataclass
class Scheduler:
    """Decides, per case, whether to skip it, run it inline or in a subprocess."""

    cap: float
    """Skip a case predicted to take longer than this (s)."""
    sub_above: float
    """Run a case predicted to take longer than this (s) in a subprocess."""
    repeats: int
    repeat_budget: float
    deadline: float = math.inf
    """``time.perf_counter()`` value after which nothing new is started."""
    fast_limit: float = math.inf
    """With ``defer``, cases predicted above this (s) are deferred too."""
    slow_budget: float = math.inf
    """Total seconds the subprocess (slow) cases of a run may use."""
    slow_spent: float = 0.0
    history: dict[tuple[str, str, float], dict[int, float]] = field(default_factory=dict)
    deferred: set[tuple[str, str, float]] = field(default_factory=set)

    def predict(self, key: tuple[str, str, float], n: int) -> float | None:
        """Predicted seconds at ``n`` from earlier sizes, or None if unseen."""
        smaller = sorted((k, t) for k, t in self.history.get(key, {}).items() if k < n)
        if not smaller:
            return None
        n1, t1 = smaller[-1]
        expo = 1.0
        if len(smaller) >= 2:
            n0, t0 = smaller[-2]
            expo = math.log(max(t1, 1e-6) / max(t0, 1e-6)) / math.log(n1 / n0)
        return t1 * (n / n1) ** min(max(expo, 1.0), 2.0)

    def record(self, key: tuple[str, str, float], n: int, t: float) -> None:
        """Store a measured (or lower-bound) time."""
        hist = self.history.setdefault(key, {})
        hist[n] = max(t, hist.get(n, 0.0))

    def run(
        self, p: Problem, data: Data | None, m: Method, memory: bool, defer: bool = False
    ) -> dict[str, Any]:
        """Run one case under the scheduling rules; always returns a row.

        ``memory``: also measure the tracemalloc peak of inline cases.  With
        ``defer``, a case that would go to a subprocess or is predicted above
        ``fast_limit`` (and every larger case of the same method) returns
        ``{"status": "deferred"}`` instead, to be run later without ``defer``.
        """
        key = (m.name, p.layout, p.noise)
        if defer and key in self.deferred:
            return {"status": "deferred"}
        pred = self.predict(key, p.n)
        if pred is not None and pred > self.cap:
            return {"status": "skipped", "note": f"predicted {pred:.0f} s > cap {self.cap:.0f} s"}
        inline = data is not None and p.n < 1_000_000 and (pred or 0.0) <= self.sub_above
        if defer and (not inline or (pred or 0.0) > self.fast_limit):
            self.deferred.add(key)
            return {"status": "deferred", "pred": pred}
        if inline:
            assert data is not None
            left = self.deadline - time.perf_counter()
            if (pred or 0.0) > left or left <= 0:
                return {"status": "skipped", "note": "time budget of the run used up"}
            mem_below = self.sub_above / 4 if memory else -1.0
            row = run_inline(data, m, self.repeats, self.repeat_budget, mem_below)
            row["where"] = "inline"
        else:
            left = min(self.slow_budget - self.slow_spent, self.deadline - time.perf_counter())
            if left < max(5.0, pred or 0.0):
                return {"status": "skipped", "note": "time budget of the run used up"}
            timeout = max(5.0, min(3 * self.cap, left))
            t0 = time.perf_counter()
            row = run_worker(worker_task(p, m.name, self.repeats, self.repeat_budget), timeout)
            row["where"] = "subprocess"
            self.slow_spent += time.perf_counter() - t0
            if row["status"] == "timeout":
                self.record(key, p.n, timeout)
        if row["status"] == "ok":
            self.record(key, p.n, row["time"])
        return row
