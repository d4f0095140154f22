"""One small adapter per method: ``fn(x, f, xq) -> f''' at xq``.

``x`` is sorted.  Finite-difference style peers only produce values at the
samples, so they require ``xq`` to be a subset of ``x``.  A peer that is not
installed is listed in :data:`UNAVAILABLE` with the reason and skipped.
"""

from __future__ import annotations

import importlib.util
import warnings
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray
from scipy.interpolate import UnivariateSpline, make_interp_spline
from scipy.signal import savgol_filter

from sph3learn import ThirdDerivativeEstimator

FloatArray = NDArray[np.float64]
Adapter = Callable[[FloatArray, FloatArray, FloatArray], FloatArray]

UNAVAILABLE: dict[str, str] = {
    name: "not installed"
    for name in ("findiff", "derivative", "pynumdiff")
    if importlib.util.find_spec(name) is None
}
for _name in ("findiff", "derivative", "pynumdiff"):  # import now: not inside a timed call
    if _name not in UNAVAILABLE:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            importlib.import_module(_name)
NOTES = {
    "derivative": "derivative.dxdt computes first derivatives only: chained 3x (kind='spline', "
    "order=5)",
    "pynumdiff": "pynumdiff returns first derivatives only: chained 3x (finitediff order=4, "
    "uniform grids)",
    "sph corrected fixed": "sph3learn corrected with fixed (h, degree): h in mean spacings for "
    "all data, absolute h scanned for noisy data; best in hindsight",
    "savgol": "savgol window/polyorder scanned; the best in hindsight is quoted as 'best'",
    "univariate_spline": "UnivariateSpline s scanned (s = factor * n sigma^2, sigma known); "
    "best in hindsight",
}


@dataclass(frozen=True)
class Method:
    """A named method configuration."""

    name: str
    family: str
    fn: Adapter
    sph: bool = False
    params: dict[str, object] = field(default_factory=dict)


def _rows(x: FloatArray, xq: FloatArray) -> NDArray[np.intp]:
    """Indices of ``xq`` in ``x``; raise if a query is not a sample."""
    if xq is x:
        return np.arange(len(x))
    idx = np.clip(np.searchsorted(x, xq), 0, len(x) - 1)
    if not np.array_equal(x[idx], xq):
        raise ValueError("this method only evaluates at the samples")
    return idx


# ----------------------------------------------------------------- sph3learn
def sph(**kw: object) -> Adapter:
    """sph3learn's estimator with keyword settings; fit + predict."""

    def run(x: FloatArray, f: FloatArray, xq: FloatArray) -> FloatArray:
        return ThirdDerivativeEstimator(**kw).fit(x, f).predict(xq)  # type: ignore[arg-type]

    return run


# -------------------------------------------------------------------- findiff
def findiff_d3(acc: int, uniform: bool) -> Adapter:
    """findiff ``Diff(0, grid, acc=acc) ** 3``; ``grid`` is dx or the coordinates."""

    def run(x: FloatArray, f: FloatArray, xq: FloatArray) -> FloatArray:
        from findiff import Diff

        grid = float(x[1] - x[0]) if uniform else x
        return (Diff(0, grid, acc=acc) ** 3)(f)[_rows(x, xq)]

    return run


# ---------------------------------------------------------------------- scipy
def savgol(window: int, polyorder: int) -> Adapter:
    """``scipy.signal.savgol_filter(deriv=3, mode='interp')`` (uniform x only)."""

    def run(x: FloatArray, f: FloatArray, xq: FloatArray) -> FloatArray:
        d = savgol_filter(f, window, polyorder, deriv=3, delta=float(x[1] - x[0]), mode="interp")
        return d[_rows(x, xq)]

    return run


def interp_spline(k: int = 5) -> Adapter:
    """``make_interp_spline(x, f, k)`` and its third derivative at ``xq``."""

    def run(x: FloatArray, f: FloatArray, xq: FloatArray) -> FloatArray:
        return make_interp_spline(x, f, k=k)(xq, nu=3)

    return run


def univariate_spline(s: float, k: int = 5) -> Adapter:
    """``UnivariateSpline(x, f, k, s)`` and its third derivative at ``xq``."""

    def run(x: FloatArray, f: FloatArray, xq: FloatArray) -> FloatArray:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            return UnivariateSpline(x, f, k=k, s=s).derivative(3)(xq)

    return run


# ---------------------------------------------------------------------- numpy
def gradient3(x: FloatArray, f: FloatArray, xq: FloatArray) -> FloatArray:
    """``numpy.gradient(., x, edge_order=2)`` applied three times."""
    g = f
    for _ in range(3):
        g = np.gradient(g, x, edge_order=2)
    return g[_rows(x, xq)]


# -------------------------------------------------------- derivative/pynumdiff
def derivative_chain(x: FloatArray, f: FloatArray, xq: FloatArray) -> FloatArray:
    """``derivative.dxdt(kind='spline', s=0, order=5)`` chained three times."""
    from derivative import dxdt

    g = f
    for _ in range(3):
        g = dxdt(g, x, kind="spline", s=0.0, order=5)
    return g[_rows(x, xq)]


def pynumdiff_chain(x: FloatArray, f: FloatArray, xq: FloatArray) -> FloatArray:
    """``pynumdiff.finite_difference.finitediff(order=4)`` chained three times."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        from pynumdiff.finite_difference import finitediff

    g = f
    for _ in range(3):
        g = finitediff(g, float(x[1] - x[0]), order=4)[1]
    return g[_rows(x, xq)]


# ------------------------------------------------------------------ registry
SPH_FIXED_DX = ((6, 4), (10, 6), (16, 8))
"""Exact-data fixed settings: (h in mean spacings, degree)."""
SPH_NOISY = tuple((h, p) for h in (0.03, 0.08, 0.2) for p in (4, 6))
"""Noisy-data scan: (absolute h, degree)."""
FINDIFF_ACC = (2, 4, 6, 8, 10)
SAVGOL_WINDOWS = (7, 11, 21, 41, 81, 161, 321)
SAVGOL_ORDERS = (3, 4, 5, 6, 7)
USPLINE_FACTORS = (0.25, 1.0, 4.0)
CSPM_MAX_N = 1000
"""CSPM runs for n <= 1000 on exact data and n <= 100 on noisy data."""


def methods_for(n: int, layout: str, noise: float, sigma: float, dx: float) -> list[Method]:
    """All method configurations that apply to one problem."""
    grid = layout == "grid"
    out = [Method("sph corrected auto", "sph corrected auto", sph(), sph=True)]
    for k, p in SPH_FIXED_DX:
        h = k * dx
        out.append(
            Method(
                f"sph corrected h={k}dx p={p}",
                "sph corrected fixed",
                sph(h=h, degree=p),
                sph=True,
                params={"h": h, "degree": p},
            )
        )
    if noise > 0:
        for h, p in SPH_NOISY:
            out.append(
                Method(
                    f"sph corrected h={h} p={p}",
                    "sph corrected fixed",
                    sph(h=h, degree=p),
                    sph=True,
                    params={"h": h, "degree": p},
                )
            )
    if grid:
        for scheme in ("trapezoid", "simpson"):
            out.append(
                Method(
                    f"sph {scheme}+corrected ends",
                    f"sph {scheme}",
                    sph(scheme=scheme, boundary="corrected"),
                    sph=True,
                )
            )
    if n <= CSPM_MAX_N and (noise == 0 or n <= CSPM_MAX_N // 10):
        out.append(Method("sph cspm", "sph cspm", sph(scheme="cspm"), sph=True))
    if "findiff" not in UNAVAILABLE:
        for acc in FINDIFF_ACC:
            if grid:
                out.append(Method(f"findiff acc={acc}", "findiff uniform", findiff_d3(acc, True)))
            out.append(
                Method(
                    f"findiff nonuniform acc={acc}",
                    "findiff nonuniform",
                    findiff_d3(acc, False),
                    params={"acc": acc},
                )
            )
    if grid:
        for w in SAVGOL_WINDOWS:
            for po in SAVGOL_ORDERS:
                if w <= n and po < w:
                    out.append(
                        Method(
                            f"savgol w={w} p={po}",
                            "savgol",
                            savgol(w, po),
                            params={"window": w, "polyorder": po},
                        )
                    )
    out.append(Method("make_interp_spline k=5", "make_interp_spline", interp_spline()))
    factors = USPLINE_FACTORS if noise > 0 else (0.0,)
    for c in factors:
        s = c * n * sigma**2
        out.append(
            Method(
                f"UnivariateSpline k=5 s={c}n*sig^2",
                "UnivariateSpline",
                univariate_spline(s),
                params={"s": s},
            )
        )
    out.append(Method("np.gradient x3", "np.gradient", gradient3))
    if "derivative" not in UNAVAILABLE:
        out.append(Method("derivative dxdt spline x3", "derivative", derivative_chain))
    if grid and "pynumdiff" not in UNAVAILABLE:
        out.append(Method("pynumdiff finitediff x3", "pynumdiff", pynumdiff_chain))
    return out


def get_method(name: str, n: int, layout: str, noise: float, sigma: float, dx: float) -> Method:
    """Look a configuration up by name (used by the subprocess worker)."""
    for m in methods_for(n, layout, noise, sigma, dx):
        if m.name == name:
            return m
    raise KeyError(name)
