"""Timing and memory helpers.

* Wall time: ``time.perf_counter`` around the whole call; the median of
  repeated runs.
* Memory, in process: the ``tracemalloc`` peak of one extra, untimed run
  (NumPy registers its buffers with tracemalloc, so this is the peak of
  Python + NumPy allocations made by the call).
* Memory, in a subprocess: ``resource.getrusage(RUSAGE_SELF).ru_maxrss`` of the
  child after the call (peak resident size of the whole child, interpreter,
  imports and input data included); the child also reports the value before
  the call, so the increment is visible.
"""

from __future__ import annotations

import json
import resource
import statistics
import subprocess
import sys
import time
import tracemalloc
from collections.abc import Callable
from pathlib import Path
from typing import Any, TypeVar

T = TypeVar("T")
WORKER = Path(__file__).with_name("worker.py")


def median_time(fn: Callable[[], T], repeats: int, budget: float) -> tuple[float, list[float], T]:
    """Median wall time of ``fn()`` over up to ``repeats`` runs.

    Runs at least once; stops repeating once the runs so far took ``budget``
    seconds.  Returns the median, all run times and the last result.
    """
    times: list[float] = []
    result: T
    while True:
        t0 = time.perf_counter()
        result = fn()
        times.append(time.perf_counter() - t0)
        if len(times) >= repeats or sum(times) >= budget:
            break
    return statistics.median(times), times, result


def tracemalloc_peak(fn: Callable[[], object]) -> int:
    """Peak bytes traced by ``tracemalloc`` during one call of ``fn``."""
    tracemalloc.start()
    try:
        fn()
        return tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()


def max_rss_bytes() -> int:
    """Peak resident set size of this process so far (Linux reports KiB)."""
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024


def run_worker(task: dict[str, Any], timeout: float) -> dict[str, Any]:
    """Run ``worker.py`` on ``task`` with a hard time limit.

    Returns the worker's JSON answer, or ``{"status": "timeout"}`` /
    ``{"status": "error", "note": ...}``.  The child inherits the environment
    unchanged (``OPENBLAS_*`` included).
    """
    cmd = [sys.executable, str(WORKER), json.dumps(task)]
    try:
        out = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout, check=False)
    except subprocess.TimeoutExpired as exc:
        partial = exc.stdout.decode() if isinstance(exc.stdout, bytes) else exc.stdout or ""
        last = [ln for ln in partial.splitlines() if ln.startswith("{")]
        res = json.loads(last[-1]) if last else {}
        res.update(status="timeout", note=f"killed after {timeout:.0f} s")
        return res
    lines = [ln for ln in out.stdout.splitlines() if ln.startswith("{")]
    if out.returncode != 0 or not lines:
        tail = (out.stderr.strip().splitlines() or ["no output"])[-1]
        return {"status": "error", "note": f"worker failed: {tail[:200]}"}
    return json.loads(lines[-1])
