"""Jerk (third derivative of position) from a noisy position log with a DatetimeIndex.

A vehicle oscillates on top of a steady drift, ``p(t) = A sin(w t) + v t``,
logged at 20 Hz with 1 mm of measurement noise, so the exact jerk is
``-A w^3 cos(w t)``.  :func:`sph3learn.third_derivative` reads the time axis
from the DatetimeIndex (in seconds, or ``unit="min"`` etc.); the log is
shuffled to show that the result is aligned with the input rows.

Three derivatives amplify noise.  The noise-aware ``h="auto"`` gives 3 % RMS
error here (measured on the 30 s and 60 s logs), so the script uses
``h=3.01`` s, ``degree=6`` (measured best of h = 2-5 s, degree 6/8: 0.7-0.8 %
RMS error) and prints both.  ``h`` is kept off a multiple of the sampling
step: the window weights do not vanish at the window edge, so a sample lying
exactly on it is in or out depending on round-off.

Run:  python examples/jerk_from_positions.py [--quick]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
import pandas as pd

from sph3learn import third_derivative

A, W, V, NOISE = 2.0, 2 * np.pi / 10, 0.3, 1e-3  # m, rad/s, m/s, m
H = 3.01  # s; not a multiple of the 0.05 s sampling step, see the note above


def main(quick: bool = False) -> float:
    rng = np.random.default_rng(7)
    seconds = np.arange(0.0, 30.0 if quick else 60.0, 0.05)
    t = pd.Timestamp("2024-05-01 08:00") + pd.to_timedelta(seconds, unit="s")
    log = pd.DataFrame(
        {"position": A * np.sin(W * seconds) + V * seconds + NOISE * rng.standard_normal(len(t))},
        index=pd.DatetimeIndex(t, name="time"),
    )
    log = log.sample(frac=1.0, random_state=1)  # unsorted rows are fine
    exact = pd.Series(-A * W**3 * np.cos(W * seconds), index=t).reindex(log.index)

    jerk = third_derivative(log["position"], h=H, degree=6).rename("jerk")
    auto = third_derivative(log["position"])
    per_min = third_derivative(log["position"], unit="min", h=H / 60, degree=6)
    assert jerk.index.equals(log.index)
    # the same estimate per min^3; up to ~1 % of the amplitude apart in the last
    # 2h: there (x[-1] - h) + h < x[-1] by round-off in seconds, which drops the
    # end sample from the one-sided windows (reported to the core)
    assert np.allclose(per_min / 60.0**3, jerk, rtol=0, atol=0.02 * A * W**3)

    rms = float(np.sqrt(np.mean((jerk - exact) ** 2)))
    rms_auto = float(np.sqrt(np.mean((auto - exact) ** 2)))
    amp = A * W**3
    print(f"{len(log)} samples, noise {NOISE * 1e3:.0f} mm, jerk amplitude {amp:.3f} m/s^3")
    print(f"RMS jerk error: h=3.01 s, deg 6: {rms:.4f} m/s^3 ({100 * rms / amp:.1f} %)")
    print(f"                h='auto':       {rms_auto:.4f} m/s^3 ({100 * rms_auto / amp:.1f} %)")
    assert rms < 0.05 * amp, rms
    save_plot(log, jerk.sort_index(), exact.sort_index())
    return rms / amp


def save_plot(log: pd.DataFrame, jerk: pd.Series, exact: pd.Series) -> None:
    from matplotlib.figure import Figure

    fig = Figure(figsize=(7, 5), layout="constrained")
    top, bottom = fig.subplots(2, 1, sharex=True)
    log = log.sort_index()
    top.plot(log.index, log["position"], ".", ms=2)
    top.set_ylabel("position [m]")
    bottom.plot(exact.index, exact, "k-", lw=2, label="exact")
    bottom.plot(jerk.index, jerk, label="sph3learn (h=3.01 s)")
    bottom.set_ylabel("jerk [m/s^3]")
    bottom.legend()
    out = Path(__file__).parent / "output"
    out.mkdir(exist_ok=True)
    fig.savefig(out / "jerk_from_positions.png", dpi=110)


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="a shorter log")
    main(parser.parse_args().quick)
