"""``bandwidth_.expected_error`` against the actual error, on exact data.

Usage::

    python benchmarks/expected_error.py

The exact-data problems of :mod:`problems` (four functions, grid and random x,
n = 1e2, 1e3, 1e4) and the issues' exact reproducers (arctanh near its singular
end, 20 samples per period, two blocks with a gap, a fine-then-coarse grid).  For
each: ``expected_error`` with ``h="auto"``, and the actual error measured the way it
is defined, the 90% quantile of ``|f''' error|`` over the same 48 evenly spread
particles, and, for reference, over all particles.  Issue 14 asks for a ratio within
3x.
"""

from __future__ import annotations

import sys
import time
import warnings
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from problems import FUNCTIONS, Problem, make_data  # noqa: E402

from sph3learn import ThirdDerivativeEstimator  # noqa: E402
from sph3learn.schemes.diagnostics import ERROR_PROBES, ERROR_QUANTILE  # noqa: E402


def reproducers() -> list[tuple[str, np.ndarray, np.ndarray, np.ndarray]]:
    """The issues' exact-data cases: name, x, f, f'''."""

    def f3_atanh(t: np.ndarray) -> np.ndarray:
        return (2 + 6 * t * t) / (1 - t * t) ** 3

    out = []
    for n in (200, 1000, 5000):
        x = np.linspace(0.1, 0.98, n)
        out.append((f"arctanh/grid/{n}", x, np.arctanh(x), f3_atanh(x)))
    x = np.linspace(0, 1, 2000)
    w = 2 * np.pi * 100
    out.append(("sin(2 pi 100 x)/grid/2000", x, np.sin(w * x), -(w**3) * np.cos(w * x)))
    x = np.concatenate([np.linspace(0, 1, 500), np.linspace(101, 102, 500)])
    out.append(("sin, two blocks, gap 100", x, np.sin(x), -np.cos(x)))
    x = np.concatenate([np.linspace(0, 0.2, 400, endpoint=False), np.linspace(0.2, 1, 200)])
    u = x / 0.2
    out.append(
        (
            "fine-then-coarse exp(-u^2)",
            x,
            np.exp(-u * u),
            (-8 * u**3 + 12 * u) * np.exp(-u * u) / 0.2**3,
        )
    )
    return out


def main() -> None:
    cases = []
    for func in FUNCTIONS:
        for layout in ("grid", "random"):
            for n in (100, 1000, 10_000):
                d = make_data(Problem(func, 0.0, layout, n))
                cases.append((f"{func}/{layout}/{n}", d.x, d.f, d.true3))
    cases += reproducers()
    t0 = time.perf_counter()
    ratios = []
    print("| case | expected_error | actual (48 probes) | ratio | actual (all) | ratio |")
    print("|---|---|---|---|---|---|")
    for name, x, f, f3 in cases:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            est = ThirdDerivativeEstimator().fit(x, f)
            err = np.abs(est.predict(x) - f3)
        idx = np.unique(np.linspace(0, len(x) - 1, ERROR_PROBES).round().astype(np.intp))
        expected = est.bandwidth_.expected_error
        at_probes = float(np.quantile(err[idx], ERROR_QUANTILE, method="higher"))
        overall = float(np.quantile(err, ERROR_QUANTILE))
        ratios.append(expected / at_probes)
        print(f"| {name} | {expected:.2e} | {at_probes:.2e} | {expected / at_probes:.2f} | "
              f"{overall:.2e} | {expected / overall:.2f} |")  # fmt: skip
    r = np.array(ratios)
    within = int(np.sum((r >= 1 / 3) & (r <= 3)))
    print(f"\nwithin 3x: {within} of {len(r)}; below 1/3 (under-estimates): "
          f"{int(np.sum(r < 1 / 3))}; {time.perf_counter() - t0:.0f} s")  # fmt: skip


if __name__ == "__main__":
    main()
