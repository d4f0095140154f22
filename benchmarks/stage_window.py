"""``FIRST_STAGE_WINDOW`` 2048 against 128 on 60 exact-data cases (docs/measurements.md).

Usage: ``python benchmarks/stage_window.py``.  For each case: the same (h, degree)?
The max relative error of each (where f''' is known), the largest output difference,
and the fit + predict time of each.
"""

from __future__ import annotations

import time

import numpy as np

import sph3learn.selection.exact as exact
from sph3learn import ThirdDerivativeEstimator

TWO_PI = 2 * np.pi
FUNCTIONS = {
    "exp": (np.exp, np.exp),
    "sin2pi": (lambda x: np.sin(TWO_PI * x), lambda x: -(TWO_PI**3) * np.cos(TWO_PI * x)),
    "sin4x": (lambda x: np.sin(4 * x), lambda x: -64 * np.cos(4 * x)),
    "bump": (lambda x: np.exp(-(((x - 0.5) / 0.1) ** 2)), None),
    "runge": (lambda x: 1 / (1 + 25 * (2 * x - 1) ** 2), None),
    "cubic": (lambda x: 1 + 2 * x + 3 * x**2 + 4 * x**3, lambda x: 24 + 0 * x),
}


def run_one(x, y, truth, window):
    exact.FIRST_STAGE_WINDOW = window
    ThirdDerivativeEstimator().fit(x, y).predict(x)  # warm
    t0 = time.perf_counter()
    est = ThirdDerivativeEstimator().fit(x, y)
    out = est.predict(x)
    seconds = time.perf_counter() - t0
    err = np.nan if truth is None else np.max(np.abs(out - truth)) / np.max(np.abs(truth))
    return (float(est.h_), int(est.degree_)), err, seconds, out


def main() -> None:
    rng = np.random.default_rng(0)
    same = total = 0
    for name, (f, d3) in FUNCTIONS.items():
        for n in (51, 201, 1000, 5000, 20000):
            for layout in ("grid", "iid"):
                x = np.linspace(0, 1, n) if layout == "grid" else np.sort(rng.uniform(0, 1, n))
                truth = None if d3 is None else d3(x)
                a = run_one(x, f(x), truth, 2048)
                b = run_one(x, f(x), truth, 128)
                diff = np.max(np.abs(a[3] - b[3])) / np.max(np.abs(a[3]))
                same += a[0] == b[0]
                total += 1
                print(
                    f"{name:7s} {n:6d} {layout:4s} same={a[0] == b[0]} "
                    f"err {a[1]:.2e} {b[1]:.2e} outdiff {diff:.1e} t {a[2]:.3f} -> {b[2]:.3f}"
                )
    print("same choice", same, "of", total)


if __name__ == "__main__":
    main()
