"""Error of f''' against the smoothing length h on exact data, for every scheme.

On exact samples the error of a third-derivative estimate has two parts: the
truncation error, which falls like ``h^(p-2)`` (corrected scheme, degree p; at
the data's ends) or ``h^2`` (trapezoid/Simpson/CSPM), and the rounding error,
which rises like ``eps |f| / h^3``.  The sweep shows both, and where
``h="auto"`` of the corrected scheme lands relative to the error minimum.

* corrected: degrees 4, 6, 8 on 201 i.i.d. particles of [0, 1];
* trapezoid / Simpson: a uniform grid of spacing dx, ``h = 2 dx`` / ``4 dx``, dx swept;
* cspm: exact f' and f'' supplied, 201 i.i.d. particles, h swept.

Run:  python examples/stability_sweep.py [--quick]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from sph3learn import ThirdDerivativeEstimator

FUNCTIONS = {
    "exp": (np.exp, np.exp, np.exp, np.exp),
    "sin": (lambda x: np.sin(4 * x), lambda x: 4 * np.cos(4 * x),
            lambda x: -16 * np.sin(4 * x), lambda x: -64 * np.cos(4 * x)),
    "sin2pi": (lambda x: np.sin(2 * np.pi * x), lambda x: 2 * np.pi * np.cos(2 * np.pi * x),
               lambda x: -(2 * np.pi) ** 2 * np.sin(2 * np.pi * x),
               lambda x: -(2 * np.pi) ** 3 * np.cos(2 * np.pi * x)),
    "gauss": (lambda x: np.exp(-((x - 0.5) / 0.2) ** 2),
              lambda x: -2 * ((x - 0.5) / 0.2) / 0.2 * np.exp(-((x - 0.5) / 0.2) ** 2),
              lambda x: (4 * ((x - 0.5) / 0.2) ** 2 - 2) / 0.04 * np.exp(-((x - 0.5) / 0.2) ** 2),
              lambda x: -(8 * ((x - 0.5) / 0.2) ** 3 - 12 * ((x - 0.5) / 0.2)) / 0.008
              * np.exp(-((x - 0.5) / 0.2) ** 2)),
}  # fmt: skip
"""f, f', f'', f''' of each test function."""


def particles(n: int = 201, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return np.sort(np.concatenate([[0.0, 1.0], rng.random(n - 2)]))


def max_error(est: ThirdDerivativeEstimator, q: np.ndarray, exact: np.ndarray) -> float:
    try:
        return float(np.max(np.abs(est.predict(q) - exact)))
    except ValueError:
        return float("nan")


def corrected_sweep(name: str, degree: int | str, h_grid: np.ndarray, n: int = 201):
    """Max error over all particles for each h (fixed degree), corrected scheme."""
    f, _, _, d3 = FUNCTIONS[name]
    x = particles(n)
    errors = []
    for h in h_grid:
        deg = 6 if degree == "auto" else degree
        errors.append(max_error(ThirdDerivativeEstimator(h=h, degree=deg).fit(x, f(x)), x, d3(x)))
    return np.array(errors)


def auto_vs_sweep(name: str = "exp", n: int = 201, count: int = 25, rtol: float = 1e-8):
    """``(h_grid, errors, h_auto, err_auto)``: the fixed-h error curve of the corrected scheme
    at the degree ``h="auto"`` chose (``degree_``), and where ``h="auto"`` lands on it.

    ``rtol`` is the estimator's accuracy goal: with the default ``1e-8`` auto-h
    stops at the cheapest setting within that goal; ``rtol=0`` asks for the
    most accurate one, which is what "lands near the error minimum" measures."""
    f, _, _, d3 = FUNCTIONS[name]
    x = particles(n)
    auto = ThirdDerivativeEstimator(rtol=rtol).fit(x, f(x))
    h_grid = np.geomspace(6.0 / n, 0.5, count)
    errors = corrected_sweep(name, int(auto.degree_), h_grid, n)
    return h_grid, errors, float(auto.h_), max_error(auto, x, d3(x))


def gridded_sweep(name: str, scheme: str, dx_grid: np.ndarray):
    """Interior max error of trapezoid (h = 2 dx) / Simpson (h = 4 dx) on [0, 1] grids."""
    f, _, _, d3 = FUNCTIONS[name]
    steps = 2 if scheme == "trapezoid" else 4
    errors = []
    for dx in dx_grid:
        x = np.arange(0.0, 1.0 + dx / 2, dx)
        est = ThirdDerivativeEstimator(scheme=scheme).fit(x, f(x))
        q = x[steps:-steps]
        errors.append(max_error(est, q, d3(q)) if len(q) else np.nan)
    return steps * dx_grid, np.array(errors)


def cspm_sweep(name: str, h_grid: np.ndarray, n: int = 201):
    """CSPM with exact f', f'' on i.i.d. particles; interior max error."""
    f, d1, d2, d3 = FUNCTIONS[name]
    x = particles(n)
    q = x[(x > 0.25) & (x < 0.75)]
    errors = [
        max_error(ThirdDerivativeEstimator(scheme="cspm", h=h).fit(x, f(x), d1(x), d2(x)), q, d3(q))
        for h in h_grid
    ]
    return np.array(errors)


def main(quick: bool = False) -> None:
    count = 12 if quick else 30
    name = "exp"
    h_grid = np.geomspace(6.0 / 201, 0.5, count)
    fig_data = {f"corrected p={p}": (h_grid, corrected_sweep(name, p, h_grid)) for p in (4, 6, 8)}
    dx_grid = np.geomspace(1e-4 if not quick else 1e-3, 0.05, count)
    for scheme in ("trapezoid", "simpson"):
        fig_data[scheme] = gridded_sweep(name, scheme, dx_grid)
    fig_data["cspm (exact f', f'')"] = (h_grid, cspm_sweep(name, h_grid))
    hg, best, h_auto, err_auto = auto_vs_sweep(name)
    for label, (hs, errs) in fig_data.items():
        k = int(np.nanargmin(errs))
        print(f"{label:22s} min error {errs[k]:.3g} at h = {hs[k]:.3g}")
    k = int(np.nanargmin(best))
    print(f"best fixed h (degree auto chose): error {best[k]:.3g} at h = {hg[k]:.3g}")
    print(
        f"h='auto': h = {h_auto:.3g}, error {err_auto:.3g} ({err_auto / best[k]:.2f}x the minimum)"
    )
    from matplotlib.figure import Figure

    fig = Figure(figsize=(7, 5), layout="constrained")
    ax = fig.subplots()
    for label, (hs, errs) in fig_data.items():
        ax.loglog(hs, errs, "o-", ms=3, label=label)
    eps_line = np.finfo(float).eps * np.e / h_grid**3
    ax.loglog(h_grid, eps_line, "k:", label="eps |f| / h^3")
    ax.loglog([h_auto], [err_auto], "r*", ms=14, label="corrected, h='auto'")
    ax.set_xlabel("h")
    ax.set_ylabel("max |error| of f'''")
    ax.set_title("exp(x): truncation falls, rounding rises")
    ax.legend(fontsize=8)
    out = Path(__file__).resolve().parent / "output"
    out.mkdir(exist_ok=True)
    fig.savefig(out / "stability_sweep.png", dpi=120)
    print(f"saved {out / 'stability_sweep.png'}")
    assert np.isfinite(err_auto) and np.nanmin(best) < 1e-6, (err_auto, best)


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer h values")
    main(parser.parse_args().quick)
