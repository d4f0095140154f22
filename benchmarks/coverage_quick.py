"""Pooled coverage and length of ``predict_interval`` against nprobust's RBC intervals.

Usage::

    python benchmarks/coverage_quick.py [--draws N] [--np-draws M] [-v]

The Gaussian white-noise cases of ``examples/noisy_study.py`` (its five base
problems, uniform and i.i.d. x, n = 200 and 1000, its three noise levels) and its
heteroscedastic case (sd rising 10x across [0, 1], scored on each half), each
drawn ``--draws`` times (default 20).  Per case and region (interior
0.05 <= x <= 0.95, ends, or the two halves of the heteroscedastic case): the
pooled share of scored points whose truth lies inside the nominal 95% interval,
for ``predict_interval`` (bias-corrected, :mod:`sph3learn.schemes.intervals`) and
for ``predict(return_std=True)``'s variance-only ``+-1.96 std``; and, on the
first ``--np-draws`` draws (default 4) at 14 points (8 interior, 6 at the ends),
the median ratio of our interval's length to nprobust's robust bias-corrected
one (``lprobust(p=4, deriv=3, bwselect="mse-dpi")``, ``tau.bc +- 1.96 se.rb``) and
nprobust's own coverage there.  Without nprobust the length columns are skipped.
"""

from __future__ import annotations

import argparse
import sys
import time
import warnings
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "examples"))
import noisy_study as study  # noqa: E402

from sph3learn import ThirdDerivativeEstimator  # noqa: E402

Z = 1.959963984540054
MAX_POINTS = 300
"""Scored points per draw and region (a random subset above)."""


def regions(x: np.ndarray, kind: str) -> dict[str, np.ndarray]:
    """Boolean masks of the scored regions."""
    if kind == "hetero":
        return {"quiet half": x < 0.5, "noisy half": x >= 0.5}
    ends = (x < 0.05) | (x > 0.95)
    return {"interior": ~ends, "ends": ends}


def nprobust_rbc(x: np.ndarray, y: np.ndarray, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """nprobust's RBC interval ``(centre, half-width)`` at ``points``."""
    from nprobust import lprobust

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        res = lprobust(y, x, eval=points, p=4, deriv=3, bwselect="mse-dpi")
    table = np.asarray(res.Estimate, dtype=float)
    return table[:, 5], Z * table[:, 7]


def run_case(args: tuple) -> tuple[tuple, dict]:
    """Pooled coverage (ours, variance-only) and the length ratio to nprobust, per region."""
    (name, layout, n, rel, kind), draws, np_draws = args
    f3 = study.PROBLEMS[name][1]
    acc: dict[str, dict[str, list]] = {}
    try:
        import nprobust  # noqa: F401

        have_np = True
    except ImportError:
        have_np = False
    for d in range(draws):
        rng = np.random.default_rng(
            [31, d, n, study.SIGMAS.index(rel), len(name), len(layout), len(kind)]
        )
        x, y, _ = study.sample(name, layout, n, rel, kind, rng)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            est = ThirdDerivativeEstimator().fit(x, y[:, 0])
            masks = regions(x, kind)
            pick = np.concatenate(
                [
                    np.sort(
                        rng.choice(np.flatnonzero(m), min(MAX_POINTS, int(m.sum())), replace=False)
                    )
                    for m in masks.values()
                ]
            )
            q = x[pick]
            lo, hi = est.predict_interval(q)
            value, std = est.predict(q, return_std=True)
        truth = f3(q)
        for reg, m in regions(q, kind).items():
            a = acc.setdefault(reg, {"ours": [], "var": [], "len": [], "np": [], "width": []})
            a["ours"] += list((truth[m] >= lo[m]) & (truth[m] <= hi[m]))
            a["var"] += list(np.abs(value[m] - truth[m]) <= Z * std[m])
            a["width"] += list((hi[m] - lo[m]) / (2 * Z * std[m]))
        if have_np and d < np_draws:
            parts = [
                np.quantile(x[m], np.linspace(0.02, 0.98, 8 if len(masks) == 2 and i == 0 else 6))
                for i, m in enumerate(masks.values())
            ]
            pts = x[np.clip(np.searchsorted(x, np.concatenate(parts)), 0, n - 1)]
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                lo, hi = est.predict_interval(pts)
            c, half = nprobust_rbc(x, y[:, 0], pts)
            t = f3(pts)
            for reg, m in regions(pts, kind).items():
                acc[reg]["len"] += list((hi[m] - lo[m]) / (2 * half[m]))
                acc[reg]["np"] += list(np.abs(c[m] - t[m]) <= half[m])
    out = {}
    for reg, a in acc.items():
        out[reg] = {
            k: (float(np.median(v)) if k in ("len", "width") else float(np.mean(v)))
            if v
            else np.nan
            for k, v in a.items()
        }
    return (name, layout, n, rel, kind), out


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--draws", type=int, default=20)
    ap.add_argument("--np-draws", type=int, default=4)
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("-v", action="store_true")
    a = ap.parse_args()
    cases = [
        (p, lay, n, rel, "white")
        for p in study.BASE
        for lay in ("uniform", "iid")
        for n in (200, 1000)
        for rel in study.SIGMAS
    ]
    cases += [("sin", lay, n, 1e-3, "hetero") for lay in ("uniform", "iid") for n in (200, 1000)]
    t0 = time.perf_counter()
    with ProcessPoolExecutor(a.jobs) as pool:
        results = list(pool.map(run_case, [(c, a.draws, a.np_draws) for c in cases]))
    print(
        "| region | cases | coverage median | min | in [0.90, 0.98] | variance-only median "
        "| length / nprobust RBC median | max | nprobust coverage median |"
    )
    print("|---|---|---|---|---|---|---|---|---|")
    for reg in ("interior", "ends", "quiet half", "noisy half"):
        rows = [o[reg] for _, o in results if reg in o]
        if not rows:
            continue
        cov = np.array([r["ours"] for r in rows])
        var = np.array([r["var"] for r in rows])
        ln = np.array([r["len"] for r in rows])
        npc = np.array([r["np"] for r in rows])
        print(
            f"| {reg} | {len(rows)} | {np.median(cov):.3f} | {cov.min():.3f} | "
            f"{int(((cov >= 0.9) & (cov <= 0.98)).sum())} | {np.median(var):.3f} | "
            f"{np.nanmedian(ln):.2f} | {np.nanmax(ln):.2f} | {np.nanmedian(npc):.2f} |"
        )
    if a.v:
        for case, o in results:
            print(
                case,
                " ".join(
                    f"{r}: {v['ours']:.3f} (var {v['var']:.2f}, len/np {v['len']:.2f}, "
                    f"np {v['np']:.2f}, x{v['width']:.1f})"
                    for r, v in o.items()
                ),
            )
    print(f"{len(cases)} cases x {a.draws} draws, {time.perf_counter() - t0:.0f} s")


if __name__ == "__main__":
    main()
