"""KdV recovered by PySINDy's PDE-FIND from sph3learn's derivatives of a noisy 2-soliton.

The Korteweg-de Vries equation ``u_t = -6 u u_x - u_xxx`` has the exact
two-soliton solution ``u = 2 (log tau)_xx`` with
``tau = 1 + e^{eta_1} + e^{eta_2} + A e^{eta_1 + eta_2}``,
``eta_i = k_i (x - x_i) - k_i^3 t``, ``A = ((k_1 - k_2) / (k_1 + k_2))^2``
(Hirota 1971); speeds ``c_i = k_i^2`` are 1 and 0.5, the fast soliton
overtaking the slow one near t = 16.  ``u`` and its x-derivatives are the
cumulants of the weights of the four terms of tau (computed without overflow).

Data: 512 x 201 samples, x in [-30, 30), t in [0, 20], Gaussian noise of
0.1% and 1% of std(u) (PDE-FIND's convention, Rudy et al. 2017).  The fit is
PySINDy's KdV example setting: a degree-2 polynomial library times the
derivatives up to order 3 (``PDELibrary``), ``STLSQ(threshold=5, alpha=1e-5,
normalize_columns=True)``.  sph3learn enters twice:
``SINDy(differentiation_method=SPHDerivative(axis=-2))`` for u_t and
``PDELibrary(differentiation_method=SPHDerivative)`` for u_x, u_xx, u_xxx.
The script compares PySINDy's ``FiniteDifference`` (its default) and
``SmoothedFiniteDifference``, prints the coefficients and wall times, and
with ``--plot`` draws u, u_xxx and the KdV residual of sph3learn's derivatives
into ``examples/output/kdv_pysindy.png``.

Run:  python examples/kdv_pysindy.py [--quick] [--plot]
"""

from __future__ import annotations

import argparse
import time
import warnings
from pathlib import Path

import numpy as np

SPEEDS = (1.0, 0.5)
STARTS = (-20.0, -12.0)


def two_soliton(x: np.ndarray, t: np.ndarray) -> dict[str, np.ndarray]:
    """u, u_x, u_xxx and u_t of the KdV 2-soliton on the grid ``x (n,) x t (m,)``.

    ``(log tau)_x`` is the mean of the wave numbers ``K_j = 0, k1, k2, k1 + k2``
    under the weights ``p_j`` of tau's four terms; its x-derivatives are the
    cumulants, so ``u = 2 kappa_2``, ``u_x = 2 kappa_3``, ``u_xxx = 2 kappa_5``.
    """
    X, T = np.meshgrid(x, t, indexing="ij")
    k1, k2 = np.sqrt(SPEEDS[0]), np.sqrt(SPEEDS[1])
    e1 = k1 * (X - STARTS[0]) - k1**3 * T
    e2 = k2 * (X - STARTS[1]) - k2**3 * T
    logs = np.stack([np.zeros_like(X), e1, e2, e1 + e2 + 2 * np.log((k1 - k2) / (k1 + k2))])
    K = np.array([0.0, k1, k2, k1 + k2])[:, None, None]
    p = np.exp(logs - logs.max(axis=0))
    p /= p.sum(axis=0)
    mean = np.sum(p * K, axis=0)
    mu = [np.sum(p * (K - mean) ** r, axis=0) for r in range(6)]
    u, u_x = 2 * mu[2], 2 * mu[3]
    u_xxx = 2 * (mu[5] - 10 * mu[3] * mu[2])
    return {"u": u, "u_x": u_x, "u_xxx": u_xxx, "u_t": -6 * u * u_x - u_xxx}


def grid() -> tuple[np.ndarray, np.ndarray]:
    """x in [-30, 30) (512 points) and t in [0, 20] (201 points)."""
    return np.linspace(-30.0, 30.0, 512, endpoint=False), np.linspace(0.0, 20.0, 201)


def noisy(u: np.ndarray, level: float, seed: int = 0) -> np.ndarray:
    """``u`` plus Gaussian noise of ``level * std(u)``."""
    return u + level * np.std(u) * np.random.default_rng(seed).standard_normal(u.shape)


def pde_find(
    u: np.ndarray, x: np.ndarray, t: np.ndarray, method: str, sample_lines: int | None = 16
) -> dict:
    """PySINDy's KdV PDE-FIND on ``u (n_x, n_t)`` with one differentiation method.

    ``sample_lines`` is sph3learn's (:func:`sph3learn.fields.derivative`).

    Returns the coefficients by term name, the wall time of ``SINDy.fit``
    (differentiation included) and the number of samples fitted.
    """
    import pysindy as ps

    from sph3learn.pysindy import SPHDerivative, clear_cache, drop_nan_rows

    library = dict(
        function_library=ps.PolynomialLibrary(degree=2, include_bias=False),
        derivative_order=3, spatial_grid=x, include_bias=True,
    )  # fmt: skip
    optimizer = ps.STLSQ(threshold=5, alpha=1e-5, normalize_columns=True)
    # "sph3learn": end flags at 10x the median std (dropped rows); "sph3learn, no flags"
    if method in ("sph3learn", "sph3learn, no flags"):
        flags = {
            "flag_ends": 10.0 if method == "sph3learn" else None,
            "sample_lines": sample_lines,
        }
        lib = ps.PDELibrary(**library, differentiation_method=SPHDerivative, diff_kwargs=flags)
        model = ps.SINDy(
            feature_library=lib, optimizer=drop_nan_rows(optimizer),
            differentiation_method=SPHDerivative(axis=-2, **flags),
        )  # fmt: skip
        clear_cache()  # time the fits, not the cache
    elif method == "FiniteDifference":
        lib = ps.PDELibrary(**library)
        model = ps.SINDy(feature_library=lib, optimizer=optimizer)
    elif method == "SmoothedFiniteDifference":
        lib = ps.PDELibrary(**library, differentiation_method=ps.SmoothedFiniteDifference)
        model = ps.SINDy(
            feature_library=lib, optimizer=optimizer,
            differentiation_method=ps.SmoothedFiniteDifference(axis=-2),
        )  # fmt: skip
    else:
        raise ValueError(f"unknown method {method!r}")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        start = time.perf_counter()
        model.fit(u[:, :, None], t=t[1] - t[0])
        elapsed = time.perf_counter() - start
    names = [n.replace("x0", "u") for n in model.get_feature_names()]
    coef = {n: float(c) for n, c in zip(names, model.coefficients()[0]) if c != 0}
    kept = getattr(model.optimizer, "kept_rows_", u.size)
    return {"coef": coef, "time": elapsed, "kept": kept}


TARGET = {"uu_1": -6.0, "u_111": -1.0}


def verdict(coef: dict[str, float]) -> tuple[float, float, list[str]]:
    """Relative errors of the u u_x and u_xxx coefficients, and the spurious terms."""
    e1 = abs(coef.get("uu_1", 0.0) / TARGET["uu_1"] - 1)
    e3 = abs(coef.get("u_111", 0.0) / TARGET["u_111"] - 1)
    return e1, e3, sorted(set(coef) - set(TARGET))


def main(quick: bool = False, plot: bool = False) -> dict:
    x, t = grid()
    exact = two_soliton(x, t)
    levels = (1e-3,) if quick else (0.0, 1e-3, 1e-2)
    methods = ("sph3learn", "FiniteDifference") if quick else (
        "sph3learn", "FiniteDifference", "SmoothedFiniteDifference"
    )  # fmt: skip
    repeats = 1 if quick else 3
    print(f"KdV 2-soliton, {len(x)} x {len(t)}; PDE-FIND, STLSQ threshold 5")
    print(f"(wall time of SINDy.fit, derivatives included; median of {repeats})")
    print(
        f"{'noise':>6} {'method':>25} {'u u_x':>9} {'u_xxx':>9} {'max err':>8} "
        f"{'spurious':>9} {'time':>8}"
    )
    results: dict = {}
    for level in levels:
        u = noisy(exact["u"], level)
        for method in methods:
            runs = [pde_find(u, x, t, method) for _ in range(repeats)]
            res = dict(runs[0], time=float(np.median([r["time"] for r in runs])))
            e1, e3, extra = verdict(res["coef"])
            results[(level, method)] = dict(res, err=(e1, e3), spurious=extra)
            print(
                f"{level:6.1%} {method:>25} {res['coef'].get('uu_1', 0.0):9.4f} "
                f"{res['coef'].get('u_111', 0.0):9.4f} {max(e1, e3):8.2%} {len(extra):9d} "
                f"{res['time']:7.3f}s"
            )
        ratio = results[(level, "sph3learn")]["time"] / results[(level, "FiniteDifference")]["time"]
        print(f"{'':6} sph3learn / FiniteDifference wall time: {ratio:.1f}x")
    ok = results[(1e-3, "sph3learn")]
    assert max(ok["err"]) < 0.02 and not ok["spurious"], ok
    if plot:
        save_plot(x, t, exact, noisy(exact["u"], 1e-3))
    return results


def save_plot(x: np.ndarray, t: np.ndarray, exact: dict, u: np.ndarray) -> None:
    """u, u_xxx (sph3learn against exact) and the KdV residual at 0.1% noise."""
    from matplotlib.figure import Figure

    from sph3learn.fields import derivative

    u_t = derivative(u, axis=1, x=t, order=1, quiet=True)
    u_x, u_xxx = derivative(u, axis=0, x=x, order=(1, 3), quiet=True)
    residual = u_t + 6 * u * u_x + u_xxx
    fig = Figure(figsize=(10, 7), layout="constrained")
    axes = fig.subplots(2, 2)
    extent = (t[0], t[-1], x[0], x[-1])
    im = axes[0, 0].imshow(u, aspect="auto", origin="lower", extent=extent, cmap="viridis")
    fig.colorbar(im, ax=axes[0, 0])
    axes[0, 0].set(title="u (0.1% noise)", xlabel="t", ylabel="x")
    scale = np.abs(exact["u_xxx"]).max()
    im = axes[0, 1].imshow(residual, aspect="auto", origin="lower", extent=extent,
                           cmap="RdBu_r", vmin=-0.1 * scale, vmax=0.1 * scale)  # fmt: skip
    fig.colorbar(im, ax=axes[0, 1])
    axes[0, 1].set(title="u_t + 6 u u_x + u_xxx (sph3learn)", xlabel="t", ylabel="x")
    for j in (0, len(t) // 2, len(t) - 1):
        axes[1, 0].plot(x, u_xxx[:, j], label=f"t = {t[j]:g}")
        axes[1, 0].plot(x[::6], exact["u_xxx"][::6, j], "k.", ms=2)
        axes[1, 1].plot(x, residual[:, j], label=f"t = {t[j]:g}")
    axes[1, 0].set(title="u_xxx: sph3learn (lines), exact (dots)", xlabel="x")
    axes[1, 1].set(title="KdV residual", xlabel="x")
    axes[1, 0].legend(fontsize=8)
    out = Path(__file__).parent / "output"
    out.mkdir(exist_ok=True)
    fig.savefig(out / "kdv_pysindy.png", dpi=100)


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--quick", action="store_true", help="0.1%% noise only, FiniteDifference only"
    )
    parser.add_argument("--plot", action="store_true", help="save examples/output/kdv_pysindy.png")
    args = parser.parse_args()
    main(args.quick, args.plot)
