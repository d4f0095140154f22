"""Test records for the automatic-choice benchmark (issue 26), all with fixed seeds.

Every generator returns a :class:`Case`: the samples ``(x, f)``, the exact f''' at
``x`` (``None`` for a real record), the noise level used and the two scored
regions, ``interior`` (x within 10%-90% of the span) and ``ends`` (the rest).

Families (``family`` field):

* ``smooth``: sine plus polynomial, tanh steps, Runge's 1/(1+25x^2), an
  exponential and a two-scale record (a fast oscillation on the right half only);
* ``barely``: an oscillation at 11 samples per period, a Kuramoto-Sivashinsky
  snapshot (ETDRK4, Kassam & Trefethen 2005, about 11 points per cell at N=128)
  and a train of sech^2 pulses (about 10 samples per full width at half maximum);
* ``real``: the yearly sunspot numbers 1700-2008 (statsmodels), no truth.

Noise is Gaussian (or Student-t with 3 degrees of freedom, scaled to the same
standard deviation) with ``sigma = level * (max f - min f)``.
"""

from __future__ import annotations

import zlib
from collections.abc import Callable
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]
Pair = tuple[Callable[[FloatArray], FloatArray], Callable[[FloatArray], FloatArray]]


@dataclass
class Case:
    """One record to differentiate.

    Attributes
    ----------
    name, family, layout : str
        Unique name, family (``smooth``, ``barely``, ``real``), ``grid`` or ``iid``.
    x, f : ndarray of shape (n,)
        Sorted positions and samples (noise included).
    truth : ndarray of shape (n,) or None
        Exact f''' at ``x``; ``None`` for a real record.
    sigma : float
        Standard deviation of the added noise (0 for exact data).
    interior, ends : ndarray of bool, shape (n,)
        ``x`` within [10%, 90%] of the span, and the rest.
    """

    name: str
    family: str
    layout: str
    x: FloatArray
    f: FloatArray
    truth: FloatArray | None
    sigma: float
    interior: NDArray[np.bool_]
    ends: NDArray[np.bool_]


def tanh_derivatives(u: FloatArray) -> tuple[FloatArray, ...]:
    """``tanh`` and its first four derivatives at ``u``.

    Parameters
    ----------
    u : ndarray
        Arguments.

    Returns
    -------
    tuple of ndarray
        ``(t, t', t'', t''', t'''')`` with ``t = tanh(u)``, ``s = 1 - t^2 = t'``.
    """
    t = np.tanh(u)
    s = 1.0 - t * t
    return t, s, -2.0 * t * s, s * (6.0 * t * t - 2.0), 8.0 * t * s * (2.0 - 3.0 * t * t)


def _sinpoly() -> Pair:
    w = 2 * np.pi
    return (lambda x: np.sin(w * x) + 3 * x**4, lambda x: -(w**3) * np.cos(w * x) + 72 * x)


def _steps() -> Pair:
    parts = ((1.0, 0.35, 0.04), (0.5, 0.7, 0.02))  # (amplitude, centre, width)

    def f(x: FloatArray) -> FloatArray:
        return sum(a * np.tanh((x - c) / w) for a, c, w in parts)

    def f3(x: FloatArray) -> FloatArray:
        return sum(a * tanh_derivatives((x - c) / w)[3] / w**3 for a, c, w in parts)

    return f, f3


def _runge() -> Pair:
    a = 25.0
    return (
        lambda x: 1 / (1 + a * x * x),
        lambda x: 24 * a * a * x * (1 - a * x * x) / (1 + a * x * x) ** 4,
    )


def _exp() -> Pair:
    return (lambda x: np.exp(2 * x), lambda x: 8 * np.exp(2 * x))


def _twoscale() -> Pair:
    """``sin(2 pi x) + 0.1 sin(40 pi x) S(x)``, ``S`` a tanh switch at x = 0.5 of width 0.05."""
    a, b, c, w = 2 * np.pi, 40 * np.pi, 0.5, 0.05

    def f(x: FloatArray) -> FloatArray:
        s = 0.5 * (1 + np.tanh((x - c) / w))
        return np.sin(a * x) + 0.1 * np.sin(b * x) * s

    def f3(x: FloatArray) -> FloatArray:
        t = tanh_derivatives((x - c) / w)
        s = [0.5 * (1 + t[0])] + [0.5 * t[k] / w**k for k in (1, 2, 3)]
        g = [np.sin(b * x), b * np.cos(b * x), -(b**2) * np.sin(b * x), -(b**3) * np.cos(b * x)]
        fast = g[3] * s[0] + 3 * g[2] * s[1] + 3 * g[1] * s[2] + g[0] * s[3]
        return -(a**3) * np.cos(a * x) + 0.1 * fast

    return f, f3


SMOOTH: dict[str, tuple[tuple[float, float], Callable[[], Pair]]] = {
    "sinpoly": ((0.0, 1.0), _sinpoly),
    "tanh": ((0.0, 1.0), _steps),
    "runge": ((-1.0, 1.0), _runge),
    "exp": ((0.0, 1.0), _exp),
    "twoscale": ((0.0, 1.0), _twoscale),
}
"""Smooth family: name -> (domain, factory of ``(f, f''')``)."""


def _rng(*key: object) -> np.random.Generator:
    """A generator seeded by the case's own parameters (stable across runs)."""
    return np.random.default_rng([zlib.crc32(repr(key).encode()), 26])


def _layout(lo: float, hi: float, n: int, layout: str, rng: np.random.Generator) -> FloatArray:
    if layout == "grid":
        return np.linspace(lo, hi, n)
    if layout == "iid":
        return np.sort(rng.uniform(lo, hi, n))
    raise ValueError(f"unknown layout {layout!r}")


def _noise(f: FloatArray, level: float, tails: str, rng: np.random.Generator) -> tuple:
    """Samples with noise of ``sigma = level * range(f)``; returns ``(f_noisy, sigma)``."""
    sigma = float(level * (f.max() - f.min()))
    if sigma == 0.0:
        return f.copy(), 0.0
    if tails == "gauss":
        e = rng.normal(size=f.size)
    elif tails == "t3":
        e = rng.standard_t(3, size=f.size) / np.sqrt(3.0)  # unit standard deviation
    else:
        raise ValueError(f"unknown tails {tails!r}")
    return f + sigma * e, sigma


def _case(
    name: str,
    family: str,
    layout: str,
    x: FloatArray,
    f: FloatArray,
    truth: FloatArray | None,
    sigma: float,
) -> Case:
    lo, span = x[0], x[-1] - x[0]
    interior = (x >= lo + 0.1 * span) & (x <= lo + 0.9 * span)
    return Case(name, family, layout, x, f, truth, sigma, interior, ~interior)


def smooth(
    kind: str,
    n: int,
    layout: str = "grid",
    level: float = 0.0,
    tails: str = "gauss",
    seed: int = 0,
) -> Case:
    """A smooth function of :data:`SMOOTH`, sampled and optionally noisy.

    Parameters
    ----------
    kind : str
        Key of :data:`SMOOTH`.
    n : int
        Number of samples.
    layout : {"grid", "iid"}
        Uniform grid on the domain or i.i.d. uniform positions.
    level : float
        Noise standard deviation relative to the range of f.
    tails : {"gauss", "t3"}
        Gaussian or Student-t (3 d.o.f.) noise.
    seed : int
        Draw index.

    Returns
    -------
    Case
    """
    (lo, hi), make = SMOOTH[kind]
    fn, f3 = make()
    rng = _rng(kind, n, layout, level, tails, seed)
    x = _layout(lo, hi, n, layout, rng)
    f, sigma = _noise(fn(x), level, tails, rng)
    tag = "" if tails == "gauss" else f"-{tails}"
    name = f"{kind}-{layout}-n{n}-e{level:g}{tag}-s{seed}"
    return _case(name, "smooth", layout, x, f, f3(x), sigma)


def oscillation(
    n: int = 1000,
    per_period: float = 11.0,
    layout: str = "grid",
    level: float = 0.0,
    seed: int = 0,
) -> Case:
    """``sin(2 pi x / P + 0.3)`` on [0, 1] with ``P = per_period`` mean spacings.

    Parameters
    ----------
    n : int
        Number of samples.
    per_period : float
        Samples per period.
    layout : {"grid", "iid"}
        Positions.
    level : float
        Relative noise level.
    seed : int
        Draw index.

    Returns
    -------
    Case
    """
    rng = _rng("osc", n, per_period, layout, level, seed)
    x = _layout(0.0, 1.0, n, layout, rng)
    k = 2 * np.pi / (per_period / (n - 1))
    f, sigma = _noise(np.sin(k * x + 0.3), level, "gauss", rng)
    name = f"osc{per_period:g}-{layout}-n{n}-e{level:g}-s{seed}"
    return _case(name, "barely", layout, x, f, -(k**3) * np.cos(k * x + 0.3), sigma)


@lru_cache(maxsize=4)
def ks_snapshot(modes: int = 128, t_end: float = 120.0, dt: float = 0.25) -> tuple:
    """Kuramoto-Sivashinsky ``u_t = -u u_x - u_xx - u_xxxx`` on [0, 32 pi), periodic, by ETDRK4.

    Kassam & Trefethen (2005), their ``kursiv.m``: ``u(x, 0) = cos(x/16)(1 + sin(x/16))``,
    contour-integral coefficients on 16 points.

    Parameters
    ----------
    modes : int
        Grid points (Fourier modes).
    t_end : float
        Time of the snapshot (chaotic beyond t of about 60).
    dt : float
        Time step.

    Returns
    -------
    tuple of ndarray
        ``(x, u, u_xxx)`` at the ``modes`` grid points, ``u_xxx`` by spectral
        differentiation of the snapshot (Nyquist mode set to zero).
    """
    n = modes
    x = 32 * np.pi * np.arange(1, n + 1) / n
    v = np.fft.fft(np.cos(x / 16) * (1 + np.sin(x / 16)))
    k = np.concatenate([np.arange(0, n // 2), [0], np.arange(-n // 2 + 1, 0)]) / 16.0
    lin = k**2 - k**4
    e, e2 = np.exp(dt * lin), np.exp(dt * lin / 2)
    r = np.exp(1j * np.pi * (np.arange(1, 17) - 0.5) / 16)
    lr = dt * lin[:, None] + r[None, :]
    q = dt * np.real(np.mean((np.exp(lr / 2) - 1) / lr, axis=1))
    f1 = dt * np.real(np.mean((-4 - lr + np.exp(lr) * (4 - 3 * lr + lr**2)) / lr**3, axis=1))
    f2 = dt * np.real(np.mean((2 + lr + np.exp(lr) * (-2 + lr)) / lr**3, axis=1))
    f3 = dt * np.real(np.mean((-4 - 3 * lr - lr**2 + np.exp(lr) * (4 - lr)) / lr**3, axis=1))
    g = -0.5j * k

    def nonlinear(w: NDArray[np.complex128]) -> NDArray[np.complex128]:
        return g * np.fft.fft(np.real(np.fft.ifft(w)) ** 2)

    for _ in range(int(round(t_end / dt))):
        nv = nonlinear(v)
        a = e2 * v + q * nv
        na = nonlinear(a)
        b = e2 * v + q * na
        nb = nonlinear(b)
        c = e2 * a + q * (2 * nb - nv)
        nc = nonlinear(c)
        v = e * v + nv * f1 + 2 * (na + nb) * f2 + nc * f3
    u = np.real(np.fft.ifft(v))
    uxxx = np.real(np.fft.ifft((1j * k) ** 3 * v))
    return x, u, uxxx


def kuramoto(modes: int = 128, level: float = 0.0, seed: int = 0) -> Case:
    """A KS snapshot at t = 120 as non-periodic data on its ``modes`` grid points.

    Parameters
    ----------
    modes : int
        128 (about 11 points per cell) or 256.
    level : float
        Relative noise level.
    seed : int
        Draw index.

    Returns
    -------
    Case
    """
    x, u, uxxx = ks_snapshot(modes)
    f, sigma = _noise(u, level, "gauss", _rng("ks", modes, level, seed))
    return _case(f"ks{modes}-grid-e{level:g}-s{seed}", "barely", "grid", x, f, uxxx, sigma)


def pulses(n: int = 1000, layout: str = "grid", level: float = 0.0, seed: int = 0) -> Case:
    """Five ``a sech^2((x - c)/w)`` pulses on [0, 1], about 10 samples per full half-width.

    ``w = 10 dx / 1.763`` (1.763 w is the full width at half maximum), amplitudes
    1, 0.6, 0.35, 0.8, 0.5; a KdV-like train of solitons.

    Parameters
    ----------
    n : int
        Number of samples.
    layout : {"grid", "iid"}
        Positions.
    level : float
        Relative noise level.
    seed : int
        Draw index.

    Returns
    -------
    Case
    """
    rng = _rng("pulses", n, layout, level, seed)
    x = _layout(0.0, 1.0, n, layout, rng)
    w = 10.0 / (n - 1) / 1.763
    parts = list(zip((1.0, 0.6, 0.35, 0.8, 0.5), (0.12, 0.3, 0.47, 0.66, 0.85)))
    clean = sum(a * tanh_derivatives((x - c) / w)[1] for a, c in parts)
    truth = sum(a * tanh_derivatives((x - c) / w)[4] / w**3 for a, c in parts)
    f, sigma = _noise(clean, level, "gauss", rng)
    return _case(f"pulses-{layout}-n{n}-e{level:g}-s{seed}", "barely", layout, x, f, truth, sigma)


def sunspots() -> Case:
    """Yearly sunspot numbers 1700-2008 (``statsmodels.datasets.sunspots``); no truth.

    Returns
    -------
    Case
    """
    from statsmodels.datasets import sunspots as data

    frame = data.load_pandas().data
    x = frame["YEAR"].to_numpy(dtype=float)
    f = frame["SUNACTIVITY"].to_numpy(dtype=float)
    return _case("sunspots-yearly", "real", "grid", x, f, None, float("nan"))


BUILDERS: dict[str, Callable[..., Case]] = {
    "smooth": smooth,
    "oscillation": oscillation,
    "kuramoto": kuramoto,
    "pulses": pulses,
    "sunspots": sunspots,
}
"""Generator name -> function; a case spec is ``(generator name, keyword arguments)``."""


def build(spec: tuple[str, dict]) -> Case:
    """Build the case of a spec ``(generator name, keyword arguments)``.

    Parameters
    ----------
    spec : tuple of (str, dict)
        Key of :data:`BUILDERS` and its keyword arguments.

    Returns
    -------
    Case
    """
    kind, kwargs = spec
    return BUILDERS[kind](**kwargs)
