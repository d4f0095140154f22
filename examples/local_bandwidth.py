"""A smoothing length that follows the data: h(x) on a noisy soliton.

One KdV soliton ``u = (c/2) sech^2(sqrt(c)/2 x)`` on ``linspace(-30, 30, 512)``
with noise 5e-4 (issue 13's reproducer).  The pulse needs narrow windows, the
flat tails wide ones.  The default ``h="auto"`` chooses ``h`` and the degree at
48 probes by Lepskii's rule and blends them (``h_profile_``); ``adapt="global"``
is the former single ``h`` (the median probe's), which the tails outvote.  The
script prints both errors and the best single fixed setting in hindsight, and
plots the data, f''' and ``h(x)`` into ``examples/output/local_bandwidth.png``.

Run:  python examples/local_bandwidth.py [--quick]
"""

from __future__ import annotations

import argparse
import warnings
from pathlib import Path

import numpy as np

from sph3learn import ThirdDerivativeEstimator
from sph3learn.exceptions import Sph3learnWarning

C = 1.0
K = np.sqrt(C) / 2


def soliton(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """u and u_xxx of the soliton at t = 0."""
    T = np.tanh(K * x)
    s2 = 1.0 - T**2
    return C / 2 * s2, 4 * C * K**3 * s2 * T * (2 - 3 * T**2)


def rel(est: np.ndarray, truth: np.ndarray) -> float:
    return float(np.mean(np.abs(est - truth)) / np.mean(np.abs(truth)))


def main(quick: bool = False) -> dict[str, float]:
    x = np.linspace(-30.0, 30.0, 512)
    u, u3 = soliton(x)
    y = u + 5e-4 * np.random.default_rng(0).standard_normal(len(x))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", Sph3learnWarning)
        local = ThirdDerivativeEstimator().fit(x, y)
        glob = ThirdDerivativeEstimator(adapt="global").fit(x, y)
    grid = [(h, p) for h in (1.0, 1.5, 2.0, 3.0, 4.0) for p in (4, 6, 8)]
    if quick:
        grid = grid[::2]
    fixed = {hp: rel(ThirdDerivativeEstimator(h=hp[0], degree=hp[1]).fit(x, y).predict(x), u3)
             for hp in grid}  # fmt: skip
    best = min(fixed, key=fixed.get)
    out = {
        "local": rel(local.predict(x), u3),
        "global": rel(glob.predict(x), u3),
        "best_fixed": fixed[best],
    }
    knots, h = local.h_profile_
    print(f"local h(x):  relative MAE {out['local']:.3f}  (h from {h.min():.2f} to {h.max():.2f})")
    print(f"global h:    relative MAE {out['global']:.3f}  (h = {glob.h_:.2f})")
    print(f"best fixed:  relative MAE {out['best_fixed']:.3f}  (h = {best[0]}, degree {best[1]})")
    assert out["local"] < out["best_fixed"], out
    save_plot(x, y, u3, local, glob)
    return out


def save_plot(x, y, u3, local, glob) -> None:
    from matplotlib.figure import Figure

    fig = Figure(figsize=(7, 7), layout="constrained")
    top, mid, bottom = fig.subplots(3, 1, sharex=True)
    top.plot(x, y, ".", ms=2)
    top.set_ylabel("u + noise")
    mid.plot(x, u3, "k-", lw=1, label="exact")
    mid.plot(x, local.predict(x), label="h(x) (default)")
    mid.plot(x, glob.predict(x), label="one h (adapt='global')")
    mid.set_ylabel("u_xxx")
    mid.legend(fontsize=8)
    knots, h = local.h_profile_
    bottom.plot(knots, h, "o-", ms=3, label="h at the probes")
    bottom.axhline(glob.h_, color="C1", label="global h")
    bottom.set_ylabel("h")
    bottom.set_xlabel("x")
    bottom.legend(fontsize=8)
    out = Path(__file__).parent / "output"
    out.mkdir(exist_ok=True)
    fig.savefig(out / "local_bandwidth.png", dpi=110)


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="a smaller grid of fixed settings")
    main(parser.parse_args().quick)
