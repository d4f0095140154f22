"""Shear force ``V = -EI w'''`` of a beam from noisy measured deflections.

A simply supported beam of length ``L`` under the sinusoidal load
``q(x) = q0 sin(pi x / L)`` deflects as

    w(x) = q0 L^4 / (pi^4 EI) sin(pi x / L),   V(x) = -EI w''' = (q0 L / pi) cos(pi x / L),

so the support reactions are ``q0 L / pi``.  The deflection is "measured" at
81 stations with 2 um of gauge noise (on a 5 mm deflection) and ``V`` is
recovered with :class:`sph3learn.ThirdDerivativeEstimator`.

Choice of ``h``: the deflection of a beam under a smooth load is smooth over
the whole span, so the best measured setting is one global window
(``h = L/2``) with ``degree=6``.  Measured over 20 noise draws, RMS error as a
fraction of ``q0 L / pi``: median 1.7 %, worst 4.8 %; degree 4/5: 15 %;
degree 7/8: 4-8 %; ``h = L/3``: 3 % at best; the noise-aware ``h="auto"``:
7-8 %.

Run:  python examples/beam_shear.py [--quick]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from sph3learn import ThirdDerivativeEstimator

L, EI, Q0, NOISE = 4.0, 5.0e6, 1.0e4, 2e-6  # m, N m^2, N/m, m


def main(quick: bool = False) -> float:
    rng = np.random.default_rng(3)
    n_trials = 3 if quick else 20
    x = np.linspace(0.0, L, 81)
    w = Q0 * L**4 / (np.pi**4 * EI) * np.sin(np.pi * x / L)
    V = Q0 * L / np.pi * np.cos(np.pi * x / L)
    reaction = Q0 * L / np.pi
    errors, auto_errors = [], []
    for _ in range(n_trials):
        measured = w + NOISE * rng.standard_normal(len(x))
        est = ThirdDerivativeEstimator(h=L / 2, degree=6).fit(x, measured)
        shear = -EI * est.predict(x)
        errors.append(np.sqrt(np.mean((shear - V) ** 2)) / reaction)
        auto = -EI * ThirdDerivativeEstimator().fit(x, measured).predict(x)
        auto_errors.append(np.sqrt(np.mean((auto - V) ** 2)) / reaction)
    median, worst = float(np.median(errors)), float(np.max(errors))
    print(
        f"max deflection {1e3 * w.max():.2f} mm, noise {1e6 * NOISE:.0f} um, "
        f"reaction {reaction:.0f} N"
    )
    print(
        f"RMS shear error / reaction over {n_trials} trials (h=L/2, degree 6): "
        f"median {100 * median:.2f} %, worst {100 * worst:.2f} %"
    )
    print(f"h='auto': median {100 * np.median(auto_errors):.2f} %")
    print(f"last trial: V(0) = {shear[0]:.0f} N, V(L) = {shear[-1]:.0f} N (exact +-{reaction:.0f})")
    assert median < 0.03 and worst < 0.06, (median, worst)
    save_plot(x, measured, shear, V)
    return median


def save_plot(x: np.ndarray, measured: np.ndarray, shear: np.ndarray, exact: np.ndarray) -> None:
    from matplotlib.figure import Figure

    fig = Figure(figsize=(7, 5), layout="constrained")
    top, bottom = fig.subplots(2, 1, sharex=True)
    top.plot(x, 1e3 * measured, ".")
    top.set_ylabel("deflection w [mm]")
    bottom.plot(x, exact / 1e3, "k-", lw=2, label="exact")
    bottom.plot(x, shear / 1e3, label="-EI w''' (sph3learn)")
    bottom.set_ylabel("shear V [kN]")
    bottom.set_xlabel("x [m]")
    bottom.legend()
    out = Path(__file__).parent / "output"
    out.mkdir(exist_ok=True)
    fig.savefig(out / "beam_shear.png", dpi=110)


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer noise trials")
    main(parser.parse_args().quick)
