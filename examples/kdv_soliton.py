"""u_xxx of a KdV soliton, from the analytic solution sampled on a grid.

The Korteweg-de Vries equation ``u_t + 6 u u_x + u_xxx = 0`` has the soliton
``u = (c/2) sech^2(sqrt(c)/2 (x - c t))``.  With ``k = sqrt(c)/2``,
``s = sech(k xi)``, ``T = tanh(k xi)`` and ``xi = x - c t``:

    u_xxx = 4 c k^3 s^2 T (2 - 3 T^2).

Three snapshots are the columns of a DataFrame indexed by ``x``;
:func:`sph3learn.third_derivative` differentiates them all.  The script checks
u_xxx against the formula and the KdV residual ``u_t + 6 u u_x + u_xxx`` (with
the exact u_t, u_x) against zero.

Run:  python examples/kdv_soliton.py [--quick]
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np
import pandas as pd

from sph3learn import third_derivative

C = 1.5
K = np.sqrt(C) / 2


def soliton(x: np.ndarray, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """u, u_x and u_xxx of the soliton at time t."""
    T = np.tanh(K * (x - C * t))
    s2 = 1.0 - T**2
    return C / 2 * s2, -C * K * s2 * T, 4 * C * K**3 * s2 * T * (2 - 3 * T**2)


def main(quick: bool = False) -> float:
    n = 301 if quick else 1201
    x = np.linspace(-20.0, 20.0, n)
    times = [0.0, 2.0, 4.0]
    u = pd.DataFrame({f"t={t:g}": soliton(x, t)[0] for t in times}, index=pd.Index(x, name="x"))
    start = time.perf_counter()
    u_xxx = third_derivative(u)
    elapsed = time.perf_counter() - start
    scale = max(np.abs(soliton(x, t)[2]).max() for t in times)
    worst = 0.0
    for t, col in zip(times, u.columns):
        u0, u_x, exact = soliton(x, t)
        err = np.abs(u_xxx[col].to_numpy() - exact).max()
        residual = np.abs(-C * u_x + 6 * u0 * u_x + u_xxx[col].to_numpy()).max()
        worst = max(worst, err / scale)
        print(f"{col}: max |u_xxx error| = {err:.2e}, max |KdV residual| = {residual:.2e}")
    print(
        f"{n} points x {len(times)} snapshots in {elapsed:.2f} s; worst relative error {worst:.1e}"
    )
    assert worst < 1e-4, worst
    save_plot(x, u, u_xxx, times)
    return worst


def save_plot(x: np.ndarray, u: pd.DataFrame, u_xxx: pd.DataFrame, times: list[float]) -> None:
    from matplotlib.figure import Figure

    fig = Figure(figsize=(7, 5), layout="constrained")
    top, bottom = fig.subplots(2, 1, sharex=True)
    for t, col in zip(times, u.columns):
        top.plot(x, u[col], label=col)
        bottom.plot(x, u_xxx[col], label=f"sph3learn, {col}")
        bottom.plot(x[::8], soliton(x[::8], t)[2], "k.", ms=3)
    top.set_ylabel("u")
    bottom.set_ylabel("u_xxx (dots: exact)")
    bottom.set_xlabel("x")
    top.legend()
    out = Path(__file__).parent / "output"
    out.mkdir(exist_ok=True)
    fig.savefig(out / "kdv_soliton.png", dpi=110)


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer points")
    main(parser.parse_args().quick)
