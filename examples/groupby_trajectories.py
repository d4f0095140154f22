"""Jerk of many trajectories at once with pandas ``groupby`` and :func:`third_derivative`.

A long table holds ``n_groups`` trajectories of 1000 samples each
(``traj, t, pos``), with ``pos = a t^3 + b sin(w t)`` so the exact jerk is
``6 a - b w^3 cos(w t)``.  Two idioms:

* shared sampling times: ``df.set_index("t").groupby("traj")["pos"].transform(
  third_derivative, h=..., degree=...)``.  With a fixed numeric ``h`` and
  ``degree`` the weights depend on ``t`` only; they are built once, cached and
  applied to every group as a sparse product.
* each trajectory on its own irregular times, ``h="auto"``:
  ``groupby(...)[["t", "pos"]].apply(lambda g: third_derivative(g["pos"], x=g["t"]))``.
  Every group is a full fit (automatic bandwidth; with a fixed ``h`` the
  weights are still rebuilt per group), so this is timed on a few groups and
  the time per group printed.

The full run is 10 000 groups x 1000 points (1e7 rows); ``--quick`` uses 500.

Run:  python examples/groupby_trajectories.py [--quick]
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np
import pandas as pd

from sph3learn import third_derivative

N_POINTS = 1000


def trajectories(n_groups: int, rng: np.random.Generator, jitter: bool = False) -> pd.DataFrame:
    a = rng.uniform(-1.0, 1.0, n_groups)
    b = rng.uniform(0.5, 2.0, n_groups)
    w = rng.uniform(0.5, 2.0, n_groups)
    t = np.tile(np.linspace(0.0, 10.0, N_POINTS), n_groups)
    if jitter:
        t = t + rng.uniform(-4e-3, 4e-3, t.shape)
    g = np.repeat(np.arange(n_groups), N_POINTS)
    pos = a[g] * t**3 + b[g] * np.sin(w[g] * t)
    jerk = 6 * a[g] - b[g] * w[g] ** 3 * np.cos(w[g] * t)
    return pd.DataFrame({"traj": g, "t": t, "pos": pos, "exact": jerk})


def main(quick: bool = False) -> float:
    rng = np.random.default_rng(5)
    n_groups = 500 if quick else 10_000
    df = trajectories(n_groups, rng)

    start = time.perf_counter()
    jerk = df.set_index("t").groupby("traj")["pos"].transform(third_derivative, h=0.3, degree=10)
    elapsed = time.perf_counter() - start
    err = float(np.abs(jerk.to_numpy() - df["exact"].to_numpy()).max())
    print(
        f"shared times, h=0.3, degree 10: {n_groups} groups x {N_POINTS} points in "
        f"{elapsed:.2f} s ({1e3 * elapsed / n_groups:.2f} ms/group); max error {err:.1e}"
    )
    assert err < 1e-4, err

    few = trajectories(4 if quick else 20, rng, jitter=True)
    start = time.perf_counter()
    auto = few.groupby("traj", group_keys=False)[["t", "pos"]].apply(
        lambda g: third_derivative(g["pos"], x=g["t"])
    )
    per_group = (time.perf_counter() - start) / few["traj"].nunique()
    err_auto = float(np.abs(auto.reindex(few.index) - few["exact"]).max())
    print(
        f"irregular times, h='auto': {1e3 * per_group:.0f} ms/group "
        f"(~{per_group * 1e4 / 60:.0f} min for 1e4 groups); max error {err_auto:.1e}"
    )
    assert auto.index.equals(few.index) and err_auto < 1e-2, err_auto
    start = time.perf_counter()
    fixed = few.groupby("traj", group_keys=False)[["t", "pos"]].apply(
        lambda g: third_derivative(g["pos"], x=g["t"], h=0.3, degree=10)
    )
    per_group = (time.perf_counter() - start) / few["traj"].nunique()
    err_fixed = float(np.abs(fixed - few["exact"]).max())
    print(
        f"irregular times, h=0.3, degree 10: {1e3 * per_group:.0f} ms/group "
        f"(~{per_group * 1e4 / 60:.0f} min for 1e4 groups); max error {err_fixed:.1e}"
    )
    assert err_fixed < 1e-3, err_fixed
    save_plot(df[df["traj"] < 3], jerk[: 3 * N_POINTS].to_numpy())
    return elapsed


def save_plot(df: pd.DataFrame, jerk: np.ndarray) -> None:
    from matplotlib.figure import Figure

    fig = Figure(figsize=(7, 4), layout="constrained")
    ax = fig.subplots()
    for i, (_, g) in enumerate(df.groupby("traj")):
        sl = slice(i * N_POINTS, (i + 1) * N_POINTS)
        ax.plot(g["t"], g["exact"], "k-", lw=3, alpha=0.3)
        ax.plot(g["t"], jerk[sl], label=f"trajectory {i}")
    ax.set_xlabel("t")
    ax.set_ylabel("jerk (grey: exact)")
    ax.legend()
    out = Path(__file__).parent / "output"
    out.mkdir(exist_ok=True)
    fig.savefig(out / "groupby_trajectories.png", dpi=110)


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="500 groups instead of 10 000")
    main(parser.parse_args().quick)
