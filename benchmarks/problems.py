"""The benchmark problem suite: test functions, sample layouts, noise levels, sizes.

A :class:`Problem` is fully described by plain values (function name, noise
level, layout, ``n``, seed), so a subprocess can rebuild exactly the same data
from its JSON form.  All functions live on ``[0, 1]``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import asdict, dataclass

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]

TWO_PI = 2.0 * np.pi
INTERIOR_MARGIN = 0.05
"""Interior points are at distance >= 0.05 from both ends of [0, 1]."""


def _sin(x: FloatArray) -> FloatArray:
    return np.sin(TWO_PI * x)


def _sin3(x: FloatArray) -> FloatArray:
    return -(TWO_PI**3) * np.cos(TWO_PI * x)


def _gauss(x: FloatArray) -> FloatArray:
    return np.exp(-(((x - 0.5) / 0.1) ** 2))


def _gauss3(x: FloatArray) -> FloatArray:
    # d^3/dx^3 exp(-u^2), u = (x - 0.5)/0.1:  (-8u^3 + 12u) exp(-u^2) / 0.1^3
    u = (x - 0.5) / 0.1
    return (-8.0 * u**3 + 12.0 * u) * np.exp(-(u**2)) / 0.1**3


OSC_AMP, OSC_FREQ = 1e-4, 10.0 * np.pi


def _cubic(x: FloatArray) -> FloatArray:
    return x**3 - 0.5 * x + OSC_AMP * np.sin(OSC_FREQ * x)


def _cubic3(x: FloatArray) -> FloatArray:
    return 6.0 - OSC_AMP * OSC_FREQ**3 * np.cos(OSC_FREQ * x)


FUNCTIONS: dict[str, tuple[Callable[[FloatArray], FloatArray], Callable[..., FloatArray]]] = {
    "sin": (_sin, _sin3),
    "exp": (np.exp, np.exp),
    "gauss": (_gauss, _gauss3),
    "cubic_osc": (_cubic, _cubic3),
}
"""name -> (f, f'''). ``cubic_osc`` is ``x^3 - x/2 + 1e-4 sin(10 pi x)``:
the oscillation is invisible in f but is half of f'''."""

FUNCTION_SCALE = {"sin": 1.0, "exp": float(np.e), "gauss": 1.0, "cubic_osc": 0.5}
"""max |f| on [0, 1]; noise sigma = level * scale."""

NOISE_LEVELS = (0.0, 1e-5, 1e-3)
LAYOUTS = ("grid", "random")


@dataclass(frozen=True)
class Problem:
    """One data set: ``n`` samples of ``func`` on ``layout`` with relative noise ``noise``."""

    func: str
    noise: float
    layout: str
    n: int
    seed: int = 0

    @property
    def key(self) -> str:
        """Problem name without ``n``, e.g. ``sin/grid/noise=1e-03``."""
        return f"{self.func}/{self.layout}/noise={self.noise:.0e}"

    @property
    def sigma(self) -> float:
        """Absolute noise standard deviation."""
        return self.noise * FUNCTION_SCALE[self.func]

    def to_dict(self) -> dict[str, object]:
        """Plain-value form (JSON-serialisable)."""
        return asdict(self)


@dataclass(frozen=True)
class Data:
    """Samples of a problem: positions, noisy values and the true f''' there."""

    x: FloatArray
    f: FloatArray
    true3: FloatArray
    interior: NDArray[np.bool_]
    dx: float
    """Grid step for ``grid`` layouts (mean spacing otherwise)."""


def make_data(p: Problem) -> Data:
    """Build the samples of ``p`` (deterministic in ``p.seed``)."""
    rng = np.random.default_rng([p.seed, p.n, LAYOUTS.index(p.layout)])
    if p.layout == "grid":
        x = np.linspace(0.0, 1.0, p.n)
    else:
        x = np.sort(rng.uniform(0.0, 1.0, p.n))
    fun, third = FUNCTIONS[p.func]
    f = fun(x)
    if p.noise > 0:
        f = f + rng.normal(0.0, p.sigma, p.n)
    interior = (x >= INTERIOR_MARGIN) & (x <= 1.0 - INTERIOR_MARGIN)
    dx = float(x[-1] - x[0]) / (p.n - 1)
    return Data(x, f, third(x), interior, dx)


def matrix(n: int, noises: tuple[float, ...] = NOISE_LEVELS) -> list[Problem]:
    """Every function x noise level x layout at one size."""
    return [
        Problem(func, noise, layout, n)
        for func in FUNCTIONS
        for noise in noises
        for layout in LAYOUTS
    ]


def scaling(sizes: tuple[int, ...], noises: tuple[float, ...]) -> list[Problem]:
    """``sin`` on both layouts across sizes: the time-vs-n scan."""
    return [
        Problem("sin", noise, layout, n) for n in sizes for noise in noises for layout in LAYOUTS
    ]


def suite(mode: str) -> list[Problem]:
    """The problems of a run mode, in increasing ``n`` (duplicates removed).

    * ``quick``: the matrix for noise 0 and 1e-3 at n = 1e3, ``sin`` (same
      noise levels) at 1e2, 1e4 and 1e5;
    * ``matrix``: every function, noise level and layout at 1e2 and 1e4 (7 min);
    * ``full``: the full matrix at 1e2..1e4, the matrix for exact data at 1e5,
      ``sin`` (all noise levels) at 1e5..1e7.
    """
    if mode == "quick":
        probs = matrix(1000, (0.0, 1e-3)) + scaling((100, 10_000, 100_000), (0.0, 1e-3))
    elif mode == "matrix":
        probs = matrix(100) + matrix(10_000)
    elif mode == "full":
        probs = matrix(100) + matrix(1000) + matrix(10_000)
        probs += [p for p in matrix(100_000) if p.noise == 0.0]
        probs += scaling((100_000, 1_000_000, 10_000_000), NOISE_LEVELS)
    else:
        raise ValueError(f"unknown mode {mode!r}")
    seen: dict[Problem, None] = dict.fromkeys(probs)
    return sorted(seen, key=lambda p: p.n)
