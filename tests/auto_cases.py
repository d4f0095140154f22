"""Data generators for the reproducers of issue 13 (the automatic choice of h and degree).

Pure numpy: no ``sph3learn``, no ``pytest``.  Each function returns a :class:`Case`
with the samples ``(x, f)``, the exact ``f'''`` at ``x`` (``truth``, same shape as
``f``) and a boolean ``score_mask`` over the samples that are scored.  Seeds are
fixed, so every call returns the same data.  Where issue 13 is silent on a detail
the choice made here is stated in the function's docstring ("Guessed: ...").

The scoreboard that uses them is ``benchmarks/auto_reproducers.py``; the score is
``mean |err| / mean |truth|`` over the mask (per column, median over columns).

Examples
--------
>>> case = CASES["oscillation"]()
>>> case.x.shape, case.f.shape, int(case.score_mask.sum())
((2000,), (2000,), 2000)
>>> sorted(CASES)[:3]
['arctanh', 'ends', 'ends_interior']
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from functools import partial

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

TWO_PI = 2.0 * np.pi


@dataclass(frozen=True)
class Case:
    """One reproducer.

    Attributes
    ----------
    name : str
        Key in :data:`CASES`.
    x : ndarray (n,) or (n, d)
        Sample positions (not necessarily sorted or distinct).
    f : ndarray (n,) or (n, k)
        Samples, possibly noisy.
    truth : ndarray, shape of ``f``
        Exact ``f'''`` at ``x``.
    score_mask : ndarray (n,) of bool
        Samples at which the estimate is scored.
    note : str
        One line: what the case reproduces and the choices made.
    """

    name: str
    x: FloatArray
    f: FloatArray
    truth: FloatArray
    score_mask: BoolArray
    note: str


def _sin3(x: FloatArray, freq: float = 1.0, amp: float = 1.0) -> FloatArray:
    """``d^3/dx^3 amp sin(2 pi freq x)``."""
    w = TWO_PI * freq
    return -amp * w**3 * np.cos(w * x)


def _gauss3(u: FloatArray, width: float) -> FloatArray:
    """``d^3/dx^3 exp(-u^2)`` with ``u = (x - x0) / width``."""
    return (-8.0 * u**3 + 12.0 * u) * np.exp(-(u**2)) / width**3


def _all(n: int) -> BoolArray:
    return np.ones(n, dtype=bool)


# ----------------------------------------------------------------------------- noisy
def many_columns(k: int = 10, seed: int = 0) -> Case:
    """``k`` columns of ``sin(2 pi x)`` plus Gaussian noise ``1e-3``, ``x = linspace(0, 1, 201)``.

    Every column is the same sine with its own noise draw (no phase shifts).
    ``f`` is ``(201, k)`` even for ``k = 1``; all points are scored, the score is
    the median over columns of the per-column relative error.
    """
    rng = np.random.default_rng(seed)
    x = np.linspace(0.0, 1.0, 201)
    f = np.sin(TWO_PI * x)[:, None] + 1e-3 * rng.standard_normal((len(x), k))
    truth = np.repeat(_sin3(x)[:, None], k, axis=1)
    note = f"sin 2pi x, {k} columns, independent noise 1e-3 each"
    return Case(f"many_columns_k{k}", x, f, truth, _all(len(x)), note)


def soliton(c: float = 1.0, seed: int = 0) -> Case:
    """KdV soliton ``u = c/2 sech^2(sqrt(c)/2 x)`` on ``linspace(-30, 30, 512)``, noise ``5e-4``.

    Guessed: the speed ``c = 1`` (peak 0.5, width ~2), noise absolute (not relative
    to the peak), centred at 0, all points scored.
    """
    rng = np.random.default_rng(seed)
    x = np.linspace(-30.0, 30.0, 512)
    a, b = 0.5 * c, 0.5 * np.sqrt(c)
    s, t = 1.0 / np.cosh(b * x), np.tanh(b * x)
    u = a * s**2
    # d^3/dy^3 sech^2 y = 8 sech^2 y tanh y (2 - 3 tanh^2 y)
    truth = a * b**3 * 8.0 * s**2 * t * (2.0 - 3.0 * t**2)
    f = u + 5e-4 * rng.standard_normal(len(x))
    return Case("soliton", x, f, truth, _all(len(x)), f"KdV soliton c={c}, noise 5e-4")


def ends(region: str = "ends", seed: int = 0) -> Case:
    """Gaussian bump ``exp(-(x-0.5)^2 / (2 0.1^2))`` on 1000 i.i.d. uniform ``x`` in ``[0, 1]``.

    Noise ``sigma = 1e-3 std(f)``.  ``region="ends"`` scores ``x <= 0.05`` or
    ``x >= 0.95``; ``"interior"`` scores the rest.  ``x`` is left unsorted.
    Guessed: one draw (seed 0) of the issue's 24 cases x 20 draws.
    """
    rng = np.random.default_rng(seed)
    x = rng.uniform(0.0, 1.0, 1000)
    width = np.sqrt(2.0) * 0.1
    u = (x - 0.5) / width
    clean = np.exp(-(u**2))
    f = clean + 1e-3 * np.std(clean) * rng.standard_normal(len(x))
    at_end = (x <= 0.05) | (x >= 0.95)
    mask = at_end if region == "ends" else ~at_end
    name = "ends" if region == "ends" else "ends_interior"
    return Case(name, x, f, _gauss3(u, width), mask, f"gaussian bump, i.i.d. x, {region} scored")


def heavy_tails(kind: str = "t3", seed: int = 0) -> Case:
    """``sin(2 pi x)`` on ``linspace(0, 1, 1000)`` with heavy-tailed noise of scale ``1e-3``.

    ``kind="t3"``: ``1e-3`` times Student-t(3) draws.  ``kind="outliers"``:
    Gaussian noise ``1e-3`` plus, on 1% of the points (10, chosen at random),
    an outlier of ``+-50 sigma`` (random sign).  Guessed: a uniform grid (the
    issue does not say grid or i.i.d.), all points scored.
    """
    rng = np.random.default_rng(seed)
    n = 1000
    x = np.linspace(0.0, 1.0, n)
    if kind == "t3":
        noise = 1e-3 * rng.standard_t(3, n)
        note = "sin 2pi x, t(3) noise scale 1e-3"
    else:
        noise = 1e-3 * rng.standard_normal(n)
        bad = rng.choice(n, n // 100, replace=False)
        noise[bad] += 50e-3 * rng.choice([-1.0, 1.0], len(bad))
        note = "sin 2pi x, noise 1e-3 + 1% outliers of 50 sigma"
    f = np.sin(TWO_PI * x) + noise
    return Case(f"heavy_tails_{kind}", x, f, _sin3(x), _all(n), note)


def heteroscedastic(seed: int = 0) -> Case:
    """``sin(2 pi x)`` on ``linspace(0, 1, 1000)``, noise sd rising 10x across ``[0, 1]``.

    Guessed: the sd rises linearly, ``1e-4 + 9e-4 x`` (from ``1e-4`` to ``1e-3``),
    Gaussian; all points scored.
    """
    rng = np.random.default_rng(seed)
    x = np.linspace(0.0, 1.0, 1000)
    sd = 1e-4 + 9e-4 * x
    f = np.sin(TWO_PI * x) + sd * rng.standard_normal(len(x))
    return Case("heteroscedastic", x, f, _sin3(x), _all(len(x)), "sin 2pi x, sd 1e-4..1e-3")


def undersampled_periodic(seed: int = 0) -> Case:
    """``3 sin(2 pi x)`` at 6 samples per period: ``x = arange(234) / 6`` (39 periods), sigma 0.3.

    The true ``f'''`` has amplitude ``3 (2 pi)^3 = 744``.  Guessed: a uniform grid
    starting at 0 (phase 0), all points scored.
    """
    rng = np.random.default_rng(seed)
    x = np.arange(234) / 6.0
    f = 3.0 * np.sin(TWO_PI * x) + 0.3 * rng.standard_normal(len(x))
    truth = _sin3(x, amp=3.0)
    return Case("undersampled_periodic", x, f, truth, _all(len(x)), "3 sin, 6/period, sigma 0.3")


def replicates(seed: int = 0) -> Case:
    """400 distinct ``x = linspace(0, 1, 400)``, each repeated once or 50 times, ``sigma = 1e-3``.

    ``f = sin(2 pi x)`` plus independent noise on every copy.  Guessed: the
    distinct x form a grid; each is repeated 50 times with probability 1/2.  The
    mask scores the first copy of every distinct x (400 points), so each position
    counts once; the samples are shuffled.
    """
    rng = np.random.default_rng(seed)
    base = np.linspace(0.0, 1.0, 400)
    reps = np.where(rng.random(len(base)) < 0.5, 50, 1)
    x = np.repeat(base, reps)
    first = np.zeros(len(x), dtype=bool)
    first[np.concatenate([[0], np.cumsum(reps)[:-1]])] = True
    order = rng.permutation(len(x))
    x, first = x[order], first[order]
    f = np.sin(TWO_PI * x) + 1e-3 * rng.standard_normal(len(x))
    note = f"sin 2pi x, 400 x values repeated 1 or 50 times (n={len(x)}), sigma 1e-3"
    return Case("replicates", x, f, _sin3(x), first, note)


def student_t2(seed: int = 0) -> Case:
    """``sin(2 pi x)`` on ``linspace(0, 1, 1000)`` plus ``1e-3`` times Student-t(2) noise.

    Guessed: the function, grid, ``n = 1000`` and scale ``1e-3`` (the issue gives
    only "t(2) noise, 5 seeds"); seeds 0..4 are separate cases; all points scored.
    """
    rng = np.random.default_rng(seed)
    x = np.linspace(0.0, 1.0, 1000)
    f = np.sin(TWO_PI * x) + 1e-3 * rng.standard_t(2, len(x))
    return Case(f"student_t2_s{seed}", x, f, _sin3(x), _all(len(x)), f"t(2) noise, seed {seed}")


# ----------------------------------------------------------------------------- exact
def fine_then_coarse(part: str = "fine") -> Case:
    """findiff's test grid: spacing 0.05 on ``[0, 1]``, then 1 up to 10; ``exp(-x^2)``, exact.

    ``x = [0, 0.05, ..., 1, 2, 3, ..., 10]`` (30 points).  ``part="fine"`` scores
    ``x <= 1`` (the region of ``x = 0``, where ``f''' = 0`` itself, so the score
    is relative to the fine part's mean ``|f'''|``); ``"coarse"`` scores ``x > 1``.
    """
    x = np.concatenate([np.linspace(0.0, 1.0, 21), np.arange(2.0, 11.0)])
    f = np.exp(-(x**2))
    truth = (-8.0 * x**3 + 12.0 * x) * f
    mask = x <= 1.0 if part == "fine" else x > 1.0
    return Case(f"fine_then_coarse_{part}", x, f, truth, mask, f"exp(-x^2), {part} part scored")


def float32(seed: int = 0) -> Case:
    """Cubic ``1 + 2x + 3x^2 + 4x^3`` computed in float32 at 5000 i.i.d. uniform x in ``[0, 1]``.

    ``x`` is drawn, rounded to float32 (so the positions are exact in both
    precisions), the cubic is evaluated in float32 (Horner) and cast to float64:
    the only error is float32 rounding of ``y``.  ``f''' = 24``; all points scored.
    """
    rng = np.random.default_rng(seed)
    x32 = rng.uniform(0.0, 1.0, 5000).astype(np.float32)
    c = [np.float32(v) for v in (1.0, 2.0, 3.0, 4.0)]
    f32 = c[0] + x32 * (c[1] + x32 * (c[2] + x32 * c[3]))
    x = x32.astype(np.float64)
    f = f32.astype(np.float64)
    return Case("float32", x, f, np.full(len(x), 24.0), _all(len(x)), "cubic in float32")


def arctanh() -> Case:
    """``arctanh(x)`` on ``linspace(0.1, 0.98, 200)``, exact; scores ``x <= 0.15`` (12 points).

    ``f''' = (2 + 6 x^2) / (1 - x^2)^3``: about 2 at ``x = 0.1``, ``1.3e5`` at
    0.98.  Guessed: "near x = 0.1" is the first ~5% of the span.
    """
    x = np.linspace(0.1, 0.98, 200)
    truth = (2.0 + 6.0 * x**2) / (1.0 - x**2) ** 3
    return Case("arctanh", x, np.arctanh(x), truth, x <= 0.15, "arctanh, x <= 0.15 scored")


def oscillation() -> Case:
    """``sin(2 pi 100 x)`` on ``linspace(0, 1, 2000)`` (20 samples per period), exact."""
    x = np.linspace(0.0, 1.0, 2000)
    f = np.sin(TWO_PI * 100.0 * x)
    return Case("oscillation", x, f, _sin3(x, freq=100.0), _all(len(x)), "sin 200 pi x, 20/period")


def rounded_x() -> Case:
    """``exp(x)`` sampled on ``linspace(0, 1, 5000)`` but ``x`` written with 6 decimals.

    ``f = exp(linspace(0, 1, 5000))`` at full precision, ``x = round(linspace, 6)``:
    the rounding of x is the only error (as in a text file).  ``truth = exp(x)``
    at the rounded x (differs from the unrounded by ``<= 5e-7`` relative); all
    points scored.
    """
    t = np.linspace(0.0, 1.0, 5000)
    x = np.round(t, 6)
    return Case("rounded_x", x, np.exp(t), np.exp(x), _all(len(x)), "exp, x rounded to 1e-6")


def narrow_bump(position: float = 0.4321) -> Case:
    """Gaussian ``exp(-((x - x0) / w)^2)`` with ``w = 5 dx`` on ``linspace(0, 1, 1000)``, exact.

    "e-folding width 5 samples": ``f`` falls by ``e`` at ``|x - x0| = 5 dx``.
    Guessed: ``x0 = 0.4321`` (off the grid, off any obvious probe); scores the
    points within ``5 w`` of ``x0``, where the bump lives.
    """
    x = np.linspace(0.0, 1.0, 1000)
    w = 5.0 * (x[1] - x[0])
    u = (x - position) / w
    mask = np.abs(u) <= 5.0
    return Case("narrow_bump", x, np.exp(-(u**2)), _gauss3(u, w), mask, f"bump w=5dx at {position}")


def gaps() -> Case:
    """Two blocks, ``linspace(0, 1, 500)`` and ``linspace(101, 102, 500)``; ``sin(2 pi x)``, exact.

    Guessed: ``sin(2 pi x)`` (not ``exp``, whose ``e^102`` would swamp the score
    with the second block); both blocks scored.
    """
    x = np.concatenate([np.linspace(0.0, 1.0, 500), np.linspace(101.0, 102.0, 500)])
    f = np.sin(TWO_PI * x)
    return Case("gaps", x, f, _sin3(x), _all(len(x)), "sin 2pi x on [0,1] and [101,102]")


CASES: dict[str, Callable[[], Case]] = {
    "many_columns_k1": partial(many_columns, 1),
    "many_columns_k10": partial(many_columns, 10),
    "many_columns_k100": partial(many_columns, 100),
    "soliton": soliton,
    "ends": partial(ends, "ends"),
    "ends_interior": partial(ends, "interior"),
    "heavy_tails_t3": partial(heavy_tails, "t3"),
    "heavy_tails_outliers": partial(heavy_tails, "outliers"),
    "fine_then_coarse_fine": partial(fine_then_coarse, "fine"),
    "fine_then_coarse_coarse": partial(fine_then_coarse, "coarse"),
    "float32": float32,
    "heteroscedastic": heteroscedastic,
    "undersampled_periodic": undersampled_periodic,
    "arctanh": arctanh,
    "oscillation": oscillation,
    "rounded_x": rounded_x,
    "narrow_bump": narrow_bump,
    "gaps": gaps,
    "replicates": replicates,
    **{f"student_t2_s{s}": partial(student_t2, s) for s in range(5)},
}
"""name -> generator (no arguments); every generator's ``Case.name`` is its key."""
