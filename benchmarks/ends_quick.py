"""The noisy study's accuracy at the ends and in the interior, in about 20 s.

Usage::

    python benchmarks/ends_quick.py [-v] [--big]

The white-noise cases of ``examples/noisy_study.py`` (its five base problems,
uniform and i.i.d. x, n = 200 and 1000, plus 1e4 with ``--big``, its three noise
levels; the same draws) scored per region, ends ``x < 0.05`` or ``x > 0.95``, by
the study's measure (mean |err| over the region / mean |f'''| over the interior):
the defaults against the best fixed (h, degree) in hindsight for that region
(14 h from 8/n to 0.5, degrees 4-10), and the share of the region inside
``+-1.96 std``.  No peers: a quick check of a change to the local choice before
the full study (``-v`` prints every case).
"""

from __future__ import annotations

import sys
import time
import warnings
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "examples"))
import noisy_study as study  # noqa: E402

from sph3learn import ThirdDerivativeEstimator  # noqa: E402
from sph3learn.local.window1d import corrected_1d  # noqa: E402

MAX_POINTS = 300
"""Scored points per region (a random subset above)."""


def score_case(case: tuple[str, str, int, float]) -> tuple[tuple, dict[str, tuple]]:
    """``{region: (auto error, best fixed error, coverage)}`` of one case."""
    name, layout, n, rel = case
    key = [list(study.PROBLEMS).index(name), study.LAYOUTS.index(layout), n]
    rng = np.random.default_rng([20240501, *key, study.SIGMAS.index(rel)])
    x, y, _ = study.sample(name, layout, n, rel, "white", rng)
    f3, denom = study.PROBLEMS[name][1], study.f3_scale(name)
    ends = (x < 0.05) | (x > 0.95)
    regions = {"interior": np.flatnonzero(~ends), "ends": np.flatnonzero(ends)}
    out = {}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        est = ThirdDerivativeEstimator().fit(x, y[:, 0])
        for region, ix in regions.items():
            if len(ix) > MAX_POINTS:
                ix = np.sort(rng.choice(ix, MAX_POINTS, replace=False))
            q, truth = x[ix], f3(x[ix])
            value, std = est.predict(q, return_std=True)
            best = np.inf
            for degree in study.DEGREES:
                for h in np.geomspace(8.0 / n, 0.5, 14):
                    try:
                        fixed = corrected_1d(x, y, q, h, degree).values[:, 0, 0]
                    except ValueError:
                        continue
                    best = min(best, float(np.mean(np.abs(fixed - truth)) / denom))
            error = float(np.mean(np.abs(value - truth)) / denom)
            out[region] = (error, best, float(np.mean(np.abs(value - truth) <= 1.96 * std)))
    return case, out


def main() -> None:
    sizes = [200, 1000] + ([10_000] if "--big" in sys.argv else [])
    cases = [
        (p, layout, n, rel)
        for p in study.BASE
        for layout in ("uniform", "iid")
        for n in sizes
        for rel in study.SIGMAS
    ]
    t0 = time.perf_counter()
    with ProcessPoolExecutor(2) as pool:
        results = list(pool.map(score_case, cases))
    for region in study.REGIONS:
        ratio = np.array([o[region][0] / o[region][1] for _, o in results])
        cover = np.array([o[region][2] for _, o in results])
        print(
            f"{region}: auto / best fixed median {np.median(ratio):.2f}, worst {ratio.max():.1f} "
            f"({int((ratio > 3).sum())} above 3); coverage median {np.median(cover):.2f}"
        )
    if "-v" in sys.argv:
        for case, o in results:
            cells = " ".join(f"{r}: {o[r][0] / o[r][1]:.2f} / {o[r][2]:.2f}" for r in o)
            print(case, cells)
    print(f"{len(cases)} cases, {time.perf_counter() - t0:.0f} s")


if __name__ == "__main__":
    main()
