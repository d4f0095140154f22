"""Third derivatives of a 2-D cellular vortex on scattered points.

The stream function of a cellular (Taylor-Green-like) vortex,
``psi = sin(pi x) sin(pi y)`` on the unit square, sampled at i.i.d. random
points.  sph3learn estimates ``d3psi/dx3`` and ``grad(laplacian psi)`` (the
vorticity gradient, as in the Stokes and thin-film equations) from the
scattered samples; both are compared with the analytic values

    psi_xxx = -pi^3 cos(pi x) sin(pi y)
    grad(lap psi) = -2 pi^2 grad psi = -2 pi^3 (cos(pi x) sin(pi y), sin(pi x) cos(pi y))

It also times ``fit`` + ``predict`` at all points against the bare
``cKDTree.query`` for the same neighbour count, the floor of any kNN method.

Run:  python examples/vortex_2d.py [--quick]
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np
from scipy.spatial import cKDTree

from sph3learn import ThirdDerivativeEstimator

OUT = Path(__file__).resolve().parent / "output"


def main(quick: bool = False) -> dict[str, float]:
    """Estimate, check against the truth, time, and plot."""
    n = 8000 if quick else 100_000
    X = np.random.default_rng(0).uniform(0, 1, (n, 2))
    x, y = X.T
    psi = np.sin(np.pi * x) * np.sin(np.pi * y)
    t0 = time.perf_counter()
    est = ThirdDerivativeEstimator().fit(X, psi)
    f3 = est.predict(X)
    t_all = time.perf_counter() - t0
    t0 = time.perf_counter()
    cKDTree(X).query(X, k=est.neighbours_)
    t_tree = time.perf_counter() - t0
    grad_lap = est.predict_gradient_laplacian(X)
    truth_f3 = -(np.pi**3) * np.cos(np.pi * x) * np.sin(np.pi * y)
    truth_gl = (
        -2
        * np.pi**3
        * np.column_stack(
            [np.cos(np.pi * x) * np.sin(np.pi * y), np.sin(np.pi * x) * np.cos(np.pi * y)]
        )
    )
    scale = np.pi**3
    err_f3 = float(np.abs(f3 - truth_f3).max() / scale)
    err_gl = float(np.abs(grad_lap - truth_gl).max() / (2 * scale))
    print(f"n = {n} scattered points, degree {est.degree_}, {est.neighbours_} neighbours")
    print(
        f"max |error| / max |truth|, all points incl. the edges: psi_xxx {err_f3:.1e}, "
        f"grad(lap psi) {err_gl:.1e}"
    )
    print(
        f"fit + predict {t_all:.2f} s; cKDTree.query(k={est.neighbours_}) {t_tree:.2f} s; "
        f"ratio {t_all / t_tree:.1f}"
    )
    assert err_f3 < 1e-3 and err_gl < 1e-3
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        print("matplotlib not installed: no plot")
        return {"err_f3": err_f3, "err_gl": err_gl, "ratio": t_all / t_tree}
    OUT.mkdir(exist_ok=True)
    sub = slice(0, 4000)
    fig, axes = plt.subplots(1, 3, figsize=(13, 4))
    for ax, values, title in (
        (axes[0], truth_f3, "analytic psi_xxx"),
        (axes[1], f3, "sph3learn psi_xxx"),
        (axes[2], grad_lap[:, 0] - truth_gl[:, 0], "error of d/dx lap psi"),
    ):
        sc = ax.scatter(x[sub], y[sub], c=values[sub], s=6, cmap="RdBu_r")
        ax.set_title(title)
        ax.set_aspect("equal")
        fig.colorbar(sc, ax=ax, shrink=0.8)
    fig.tight_layout()
    fig.savefig(OUT / "vortex_2d.png", dpi=110)
    print(f"saved {OUT / 'vortex_2d.png'}")
    return {"err_f3": err_f3, "err_gl": err_gl, "ratio": t_all / t_tree}


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="8000 points instead of 1e5")
    main(parser.parse_args().quick)
