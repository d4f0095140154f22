"""Reproduce Tables 1 and 2 of Yaiche & Zaoui (2021) and compare the corrected scheme.

Set-up that reproduces the printed numbers (the paper states none of it):

* 51 particles ``x_i = i * dx`` on ``[0, 1]``, ``dx = 0.02``, all 51 scored;
* scheme 1 (trapezoid, eq. 12) with ``h = 2 dx``, scheme 2 (Simpson, eq. 13)
  with ``h = 4 dx``, as the paper says;
* the ends: the stencil nodes that fall outside ``[0, 1]`` take the exact
  function values, i.e. the particles are fitted on the grid extended by
  ``4 dx`` on each side and the errors are taken at the 51 points.  With these
  choices all eight printed numbers are matched to the printed digits.

Scheme 3 (CSPM, eq. 15) depends on the random draw: 51 particles i.i.d.
uniform on ``[0, 1]`` (``numpy.random.default_rng(seed)``, seeds 0-19), Voronoi
volumes, ``h = 0.1`` as in the paper, exact f' and f'' supplied.  The median
MAE/RMSE over the 20 draws is printed with the rank of the paper's value among
the draws.  The corrected scheme (the library default) is shown on the same
draws, and on the grid using only the 51 points (no ghost values).

Run:  python examples/reproduce_paper_tables.py
"""

from __future__ import annotations

import numpy as np

from sph3learn import ThirdDerivativeEstimator

PAPER = {
    "exp": {1: (1.72e-4, 1.79e-4), 2: (4.59e-4, 4.78e-4), 3: (2.41e-2, 3.2e-2)},
    "sin": {1: (8.4e-5, 8.52e-5), 2: (2.24e-4, 2.27e-4), 3: (2.96e-3, 4.86e-3)},
}
FUNCTIONS = {
    # name: (f, f', f'', f''')
    "exp": (np.exp, np.exp, np.exp, np.exp),
    "sin": (np.sin, np.cos, lambda x: -np.sin(x), lambda x: -np.cos(x)),
}
N, DX, SEEDS = 51, 0.02, range(20)


def errors(estimate: np.ndarray, truth: np.ndarray) -> tuple[float, float]:
    """MAE and RMSE."""
    e = np.abs(estimate - truth)
    return float(e.mean()), float(np.sqrt(np.mean(e**2)))


def gridded_errors(name: str, scheme: str) -> tuple[float, float]:
    """Scheme 1 or 2 on the 51-point grid with exact values at the outside nodes."""
    f, _, _, f3 = FUNCTIONS[name]
    x = np.linspace(0.0, 1.0, N)
    extended = np.arange(-4, N + 4) * DX
    est = ThirdDerivativeEstimator(scheme=scheme).fit(extended, f(extended))
    return errors(est.predict(x), f3(x))


def random_errors(name: str, scheme: str, seed: int) -> tuple[float, float]:
    """Scheme 3 (or the corrected default) on one i.i.d. draw, all 51 particles scored."""
    f, df, d2f, f3 = FUNCTIONS[name]
    x = np.sort(np.random.default_rng(seed).uniform(0.0, 1.0, N))
    if scheme == "cspm":
        est = ThirdDerivativeEstimator(scheme="cspm", h=0.1).fit(x, f(x), df=df(x), d2f=d2f(x))
    else:
        est = ThirdDerivativeEstimator().fit(x, f(x))
    return errors(est.predict(x), f3(x))


def tables() -> dict[str, dict[str, tuple[float, float]]]:
    """All measured numbers, keyed by function then row label."""
    out: dict[str, dict[str, tuple[float, float]]] = {}
    for name, (f, _, _, f3) in FUNCTIONS.items():
        rows: dict[str, tuple[float, float]] = {}
        rows["1"] = gridded_errors(name, "trapezoid")
        rows["2"] = gridded_errors(name, "simpson")
        draws = np.array([random_errors(name, "cspm", s) for s in SEEDS])
        rows["3"] = tuple(np.median(draws, axis=0))
        rows["3 rank"] = tuple(float(np.mean(draws[:, i] < PAPER[name][3][i])) for i in range(2))
        corrected = np.array([random_errors(name, "corrected", s) for s in SEEDS])
        rows["corrected random"] = tuple(np.median(corrected, axis=0))
        x = np.linspace(0.0, 1.0, N)
        rows["corrected grid"] = errors(ThirdDerivativeEstimator().fit(x, f(x)).predict(x), f3(x))
        out[name] = rows
    return out


def main() -> None:
    """Print Tables 1 and 2 beside the paper's values and check schemes 1 and 2."""
    results = tables()
    for table, name in ((1, "exp"), (2, "sin")):
        print(f"Table {table}: third derivative of {name}(x), 51 particles")
        print(f"{'scheme':<22}{'MAE':>11}{'paper':>11}{'RMSE':>11}{'paper':>11}")
        rows = results[name]
        for s in (1, 2, 3):
            mae, rmse = rows[str(s)]
            pm, pr = PAPER[name][s]
            label = f"{s}" + (" (median of 20)" if s == 3 else "")
            print(f"{label:<22}{mae:11.3g}{pm:11.3g}{rmse:11.3g}{pr:11.3g}")
        below = rows["3 rank"]
        print(
            f"  scheme 3: the paper's MAE exceeds {below[0]:.0%} and its RMSE {below[1]:.0%} "
            "of the 20 draws"
        )
        for label in ("corrected random", "corrected grid"):
            mae, rmse = rows[label]
            print(f"{label + ' (default)':<22}{mae:11.3g}{'':>11}{rmse:11.3g}")
        print()
        for s in (1, 2):
            for got, want in zip(rows[str(s)], PAPER[name][s]):
                digits = len(f"{want:.3g}".split("e")[0].replace(".", "").lstrip("0"))
                assert f"{got:.{digits - 1}e}" == f"{want:.{digits - 1}e}", (name, s, got, want)
    print("schemes 1 and 2 reproduce all eight printed numbers to the printed digits")


if __name__ == "__main__":
    main()
