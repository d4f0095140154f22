"""How much of the package one default fit crosses: modules and functions, by cProfile.

One ``ThirdDerivativeEstimator().fit(x, y)`` with the defaults (``h="auto"``,
``degree="auto"``) is profiled on two cases of ``N`` scattered points (i.i.d.
uniform positions on [0, 1], in the order drawn; ``--layout sorted`` sorts
them, ``--layout grid`` takes a uniform grid) of ``sin(2 pi x) + 0.3 cos(5 x)``:

* ``exact``: the samples as computed;
* ``noisy``: the same plus Gaussian noise of standard deviation ``NOISE``.

Counted are the distinct source files of the ``sph3learn`` package
(``modules``) and the distinct functions defined in them (``functions``,
comprehensions, generator expressions and lambdas included, as cProfile sees
them) with at least one call during the fit.  Import-time code (a module's
``<module>`` body) is not counted, and a warm-up fit on other data (fewer
points, another function, another seed) runs first, so that the imports a fit
makes on first use cost nothing in the measured one; the package's
``functools`` caches are emptied before each measured run, so that a count
does not depend on what ran before it.  With ``--predict`` the
cases are counted again for ``fit(x, y)`` followed by ``predict(x)``.

Figures at the start of issue 25 ("one model for every face"), commit
``d90be92``, ``N = 1000``:

=========  ================  ================  ================
case       scattered         sorted            grid
=========  ================  ================  ================
exact      20 / 119          20 / 118          20 / 121
noisy      25 / 166          25 / 163          25 / 173
=========  ================  ================  ================

(modules / functions; with ``predict(x)`` too, scattered: 22 / 159 exact,
26 / 203 noisy).  The issue's own count, 20 / 120 exact and 25 / 168 noisy,
was made on a set-up the issue does not record; the modules agree.

Usage::

    python benchmarks/structure.py [--n 1000] [--layout scattered] [--top 10] [--predict] [--json]

``--json`` prints one JSON document (per case: the counts, the modules, every
function counted with its calls and cumulative seconds) instead of the table.
To count another version of the package, run it with ``PYTHONPATH`` pointing
at that source tree.
"""

from __future__ import annotations

import argparse
import cProfile
import json
import pstats
import sys
import warnings
from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

import sph3learn
from sph3learn import ThirdDerivativeEstimator

N = 1000
"""Scattered points of each case."""

NOISE = 1e-3
"""Standard deviation of the noisy case's Gaussian noise."""

LAYOUTS = ("scattered", "sorted", "grid")
"""Positions of the cases: i.i.d. uniform as drawn, the same sorted, a uniform grid."""

TOP = 10
"""Functions listed per case, by cumulative time."""

PACKAGE_DIR = Path(sph3learn.__file__).resolve().parent
"""Source files under this directory are the package's."""

IMPORT_TIME = "<module>"
"""cProfile's name for a module's import-time body (not counted)."""


def smooth(x: np.ndarray) -> np.ndarray:
    """The cases' function, ``sin(2 pi x) + 0.3 cos(5 x)``."""
    return np.sin(2 * np.pi * x) + 0.3 * np.cos(5 * x)


def case_data(
    noisy: bool, n: int = N, layout: str = "scattered", seed: int = 0
) -> tuple[np.ndarray, np.ndarray]:
    """``n`` positions on [0, 1] and the samples there.

    Parameters
    ----------
    noisy : bool
        Add Gaussian noise of standard deviation :data:`NOISE`.
    n : int
        Number of points.
    layout : {"scattered", "sorted", "grid"}
        I.i.d. uniform positions in the order drawn, the same sorted, or a
        uniform grid.
    seed : int
        Random seed (positions and noise).

    Returns
    -------
    x, y : ndarray (n,)
    """
    rng = np.random.default_rng(seed)
    if layout == "grid":
        x = np.linspace(0.0, 1.0, n)
    else:
        x = rng.uniform(0.0, 1.0, n)
        if layout == "sorted":
            x = np.sort(x)
    y = smooth(x)
    if noisy:
        y = y + rng.normal(0.0, NOISE, n)
    return x, y


def clear_caches() -> int:
    """Empty every ``functools`` cache of the loaded package modules; return how many.

    A cached function is crossed by every fit even when a previous fit's entry
    answers it, so each measured run starts with empty caches.
    """
    cleared = 0
    for name, module in list(sys.modules.items()):
        if module is None or not (name == "sph3learn" or name.startswith("sph3learn.")):
            continue
        for value in list(vars(module).values()):
            if callable(getattr(value, "cache_clear", None)) and hasattr(value, "cache_info"):
                value.cache_clear()
                cleared += 1
    return cleared


def warm_up() -> None:
    """Fit and predict once on other data, so that first-use imports are done."""
    rng = np.random.default_rng(12345)
    x = np.sort(rng.uniform(-1.0, 2.0, 300))
    for y in (np.exp(x), np.exp(x) + rng.normal(0.0, NOISE, len(x))):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            ThirdDerivativeEstimator().fit(x, y).predict(x)


@dataclass
class FunctionCount:
    """One package function the run called."""

    module: str
    line: int
    name: str
    calls: int
    cumulative_s: float

    @property
    def label(self) -> str:
        """``module:line(name)``, as pstats prints it."""
        return f"{self.module}:{self.line}({self.name})"


@dataclass
class Crossing:
    """What one profiled run crossed of the package."""

    case: str
    modules: list[str]
    functions: list[FunctionCount]

    def summary(self) -> dict[str, object]:
        """Counts and the full lists, JSON-ready."""
        return {
            "case": self.case,
            "modules": len(self.modules),
            "functions": len(self.functions),
            "module_names": self.modules,
            "function_calls": [asdict(f) for f in self.functions],
        }


def package_functions(stats: pstats.Stats) -> list[FunctionCount]:
    """The package's functions with at least one call, by cumulative time (largest first).

    Parameters
    ----------
    stats : pstats.Stats
        A finished profile.

    Returns
    -------
    list of FunctionCount
        Module paths relative to the package directory; import-time bodies left out.
    """
    out = []
    for (filename, line, name), row in stats.stats.items():  # type: ignore[attr-defined]
        primitive_calls, total_calls, _own, cumulative, _callers = row
        path = Path(filename).resolve()
        if name == IMPORT_TIME or not path.is_relative_to(PACKAGE_DIR) or total_calls == 0:
            continue
        module = path.relative_to(PACKAGE_DIR).as_posix()
        out.append(FunctionCount(module, line, name, int(total_calls), float(cumulative)))
    return sorted(out, key=lambda f: (-f.cumulative_s, f.label))


def crossing(case: str, run: Callable[[], object]) -> Crossing:
    """Profile ``run()`` and collect the package modules and functions it called.

    Parameters
    ----------
    case : str
        The case's name.
    run : callable
        The work to profile (warnings are silenced during it).

    Returns
    -------
    Crossing
    """
    clear_caches()
    profiler = cProfile.Profile()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        profiler.enable()
        try:
            run()
        finally:
            profiler.disable()
    functions = package_functions(pstats.Stats(profiler))
    modules = sorted({f.module for f in functions})
    return Crossing(case, modules, functions)


def measure(n: int = N, layout: str = "scattered", predict: bool = False) -> list[Crossing]:
    """The exact and noisy cases (and, with ``predict``, fit + predict of each).

    Parameters
    ----------
    n : int
        Points per case.
    layout : {"scattered", "sorted", "grid"}
        The positions (:func:`case_data`).
    predict : bool
        Also count ``fit(x, y).predict(x)``.

    Returns
    -------
    list of Crossing
    """
    warm_up()
    out = []
    for label in ("exact", "noisy"):
        x, y = case_data(noisy=label == "noisy", n=n, layout=layout)
        out.append(crossing(label, lambda x=x, y=y: ThirdDerivativeEstimator().fit(x, y)))
        if predict:
            out.append(
                crossing(
                    f"{label} fit+predict",
                    lambda x=x, y=y: ThirdDerivativeEstimator().fit(x, y).predict(x),
                )
            )
    return out


def table(results: list[Crossing], top: int = TOP) -> str:
    """The counts, one row per case, each followed by its top functions by cumulative time.

    Parameters
    ----------
    results : list of Crossing
        As :func:`measure` returns them.
    top : int
        Functions listed per case.

    Returns
    -------
    str
    """
    width = max(len(r.case) for r in results)
    lines = [f"{'case':<{width}}  modules  functions", "-" * (width + 20)]
    lines += [f"{r.case:<{width}}  {len(r.modules):>7}  {len(r.functions):>9}" for r in results]
    for r in results if top > 0 else ():
        lines += ["", f"{r.case}: top {top} by cumulative time", "      s   calls  function"]
        lines += [f"{f.cumulative_s:7.3f} {f.calls:7d}  {f.label}" for f in r.functions[:top]]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> None:
    """Command-line entry point (see the module docstring)."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, default=N, help="points per case")
    parser.add_argument("--layout", choices=LAYOUTS, default="scattered", help="positions")
    parser.add_argument("--top", type=int, default=TOP, help="functions listed per case")
    parser.add_argument("--predict", action="store_true", help="also count fit + predict(x)")
    parser.add_argument("--json", action="store_true", help="one JSON document, no table")
    args = parser.parse_args(argv)
    results = measure(args.n, args.layout, args.predict)
    if args.json:
        document = {
            "n": args.n,
            "layout": args.layout,
            "noise": NOISE,
            "cases": [r.summary() for r in results],
        }
        print(json.dumps(document, indent=1))
    else:
        print(table(results, args.top))


if __name__ == "__main__":
    main()
