"""What the uncertainty costs: ``predict_interval`` against ``predict``, and the fit's probes.

Usage::

    python benchmarks/interval_cost.py

Noisy sin 2 pi x (sigma = 1e-3) on a grid and on i.i.d. points, n = 1e3 and 1e5,
the defaults; queries at every particle.  Prints, per case (best of 3): fit,
``predict``, ``predict(return_std=True)``, ``predict_interval``, the share of the
fit spent in the probe fits of :func:`sph3learn.schemes.diagnostics.diagnose`, and
the heteroscedastic case (per-particle noise: explicit weights).
"""

from __future__ import annotations

import time
import warnings
from functools import partial

import numpy as np

from sph3learn import ThirdDerivativeEstimator
from sph3learn.schemes.diagnostics import diagnose


def best_of(fn, repeat: int = 3) -> float:
    """The fastest of ``repeat`` calls, in seconds."""
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def main() -> None:
    warnings.simplefilter("ignore")
    rng = np.random.default_rng(0)
    print("| case | fit | predict | predict + std | predict_interval | probes in fit |")
    print("|---|---|---|---|---|---|")
    for n in (1000, 100_000):
        for layout in ("grid", "iid", "hetero"):
            x = np.linspace(0, 1, n) if layout == "grid" else np.sort(rng.uniform(0, 1, n))
            sd = 1e-3 * (10 ** (x - 0.5) if layout == "hetero" else 1.0)
            y = np.sin(2 * np.pi * x) + sd * rng.standard_normal(n)
            est = ThirdDerivativeEstimator()
            t_fit = best_of(partial(est.fit, x, y), 1 if n > 1000 else 3)
            t_pred = best_of(partial(est.predict, x))
            t_std = best_of(partial(est.predict, x, return_std=True))
            t_int = best_of(partial(est.predict_interval, x))
            t_probe = best_of(partial(diagnose, est.scheme_, True))
            print(f"| {layout}, n = {n:.0e} | {t_fit:.3f} s | {t_pred:.3f} s | {t_std:.3f} s | "
                  f"{t_int:.3f} s ({t_int / t_pred:.1f}x) | {t_probe:.3f} s "
                  f"({t_probe / t_fit:.0%}) |")  # fmt: skip


if __name__ == "__main__":
    main()
