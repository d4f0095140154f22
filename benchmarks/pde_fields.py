"""Fields and PDE clients (issue 17): cost against finite differences, KdV by PDE-FIND.

Sections (all on the KdV 2-soliton of ``examples/kdv_pysindy.py``, 512 x 201,
x in [-30, 30), t in [0, 20]):

1. one axis at a fixed h: ``sph3learn.fields.derivative`` against
   ``np.gradient`` thrice, findiff and PySINDy's ``FiniteDifference``, with
   the max error of u_xxx relative to max |u_xxx| (exact data);
2. the defaults (``h="auto"``) along x, exact and noisy, against the same
   finite differences, with ``sample_lines=16`` (default) and ``None``
   (every line its own choice);
3. PDE-FIND (PySINDy's KdV setting) with each differentiation method at noise
   0, 0.1% and 1% of std(u): coefficients and wall time of ``SINDy.fit``;
4. the xarray round trip;
5. (``--sections 5``) PDE-FIND with sph3learn at ``sample_lines`` 4 to 32,
   with and without end flags.

Times are the fastest of ``--repeats`` runs, methods interleaved (the machine
is shared: load only adds time).  Prints Markdown tables.

Run:  python benchmarks/pde_fields.py [--repeats 5] [--skip-every-line] [--sections 1234]
"""

from __future__ import annotations

import argparse
import importlib.util
import time
import warnings
from collections.abc import Callable
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def load_example():
    spec = importlib.util.spec_from_file_location("kdv_pysindy", ROOT / "examples/kdv_pysindy.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def timed(fns: dict[str, Callable[[], object]], repeats: int) -> dict[str, tuple[float, object]]:
    """Wall time of each function (the fastest run: the machine is shared, and load
    only adds time), runs interleaved; the last result kept."""
    times: dict[str, list[float]] = {k: [] for k in fns}
    last: dict[str, object] = {}
    for _ in range(repeats):
        for name, fn in fns.items():
            start = time.perf_counter()
            last[name] = fn()
            times[name].append(time.perf_counter() - start)
    return {k: (float(np.min(v)), last[k]) for k, v in times.items()}


def fixed_h(kdv, repeats: int) -> None:
    import pysindy as ps
    from findiff import Diff

    from sph3learn.fields import derivative
    from sph3learn.schemes.shared import clear_models

    x, t = kdv.grid()
    dx = x[1] - x[0]
    exact = kdv.two_soliton(x, t)
    u, truth = exact["u"], exact["u_xxx"]
    scale = np.abs(truth).max()
    fd3 = ps.FiniteDifference(d=3, axis=0)

    def cold() -> np.ndarray:
        clear_models()
        return derivative(u, axis=0, x=x, h=4 * dx, degree=8)

    fns = {
        "np.gradient x3 (2nd order)": lambda: np.gradient(
            np.gradient(np.gradient(u, dx, axis=0), dx, axis=0), dx, axis=0
        ),
        "findiff acc=4": lambda: (Diff(0, dx, acc=4) ** 3)(u),
        "findiff acc=6": lambda: (Diff(0, dx, acc=6) ** 3)(u),
        "pysindy FiniteDifference(d=3)": lambda: fd3._differentiate(u, x),
        "sph3learn h=4dx degree 8, warm": lambda: derivative(u, axis=0, x=x, h=4 * dx, degree=8),
        "sph3learn h=4dx degree 8, u_x, u_xx, u_xxx": lambda: derivative(
            u, axis=0, x=x, h=4 * dx, degree=8, order=(1, 2, 3)
        ),
        "findiff acc=6, u_x, u_xx, u_xxx": lambda: [
            (Diff(0, dx, acc=6) ** k)(u) for k in (1, 2, 3)
        ],
    }
    res = timed({"sph3learn h=4dx degree 8, cold (weights built)": cold}, repeats)
    res.update(timed(fns, repeats))  # after: the operators stay cached
    base = res["findiff acc=6"][0]
    print("\n### 1. One axis of the 512 x 201 field at a fixed h (exact data)\n")
    print("| method | time (ms) | / findiff acc=6 | max error of u_xxx / max |u_xxx| |")
    print("|---|---|---|---|")
    for name, (sec, out) in res.items():
        arr = np.asarray(out if not isinstance(out, list) else out[-1])
        if arr.ndim == 3:
            arr = arr[-1]
        err = np.abs(arr - truth).max() / scale
        print(f"| {name} | {sec * 1e3:.2f} | {sec / base:.2f} | {err:.1e} |")


def defaults(kdv, repeats: int, every_line: bool) -> None:
    from findiff import Diff

    from sph3learn.fields import derivative

    x, t = kdv.grid()
    dx = x[1] - x[0]
    exact = kdv.two_soliton(x, t)
    truth = exact["u_xxx"]
    print("\n### 2. The defaults along x (h='auto'), 512 x 201\n")
    print("| data | method | time (s) | / np.gradient x3 | / findiff acc=6 | rel. MAE of u_xxx |")
    print("|---|---|---|---|---|---|")
    for level in (0.0, 1e-3, 1e-2):
        u = kdv.noisy(exact["u"], level)
        fns = {
            "np.gradient x3": lambda u=u: np.gradient(
                np.gradient(np.gradient(u, dx, axis=0), dx, axis=0), dx, axis=0
            ),
            "findiff acc=6": lambda u=u: (Diff(0, dx, acc=6) ** 3)(u),
            "sph3learn defaults (sample_lines=16)": lambda u=u: derivative(
                u, axis=0, x=x, quiet=True
            ),
        }
        if every_line:
            fns["sph3learn, every line its own choice"] = lambda u=u: derivative(
                u, axis=0, x=x, quiet=True, sample_lines=None
            )
        res = timed(fns, repeats if level == 0 else max(1, repeats // 2))
        g, f = res["np.gradient x3"][0], res["findiff acc=6"][0]
        for name, (sec, out) in res.items():
            err = np.mean(np.abs(np.asarray(out) - truth)) / np.mean(np.abs(truth))
            print(
                f"| {level:.1%} | {name} | {sec:.4f} | {sec / g:.0f} | {sec / f:.0f} | {err:.2e} |"
            )


def pde_find(kdv, repeats: int) -> None:
    x, t = kdv.grid()
    exact = kdv.two_soliton(x, t)
    methods = ("sph3learn", "sph3learn, no flags", "FiniteDifference", "SmoothedFiniteDifference")
    print("\n### 3. KdV by PDE-FIND (degree-2 library x derivatives to order 3, STLSQ 5)\n")
    print("| noise | method | u u_x | u_xxx | max rel. error | spurious terms | SINDy.fit (s) |")
    print("|---|---|---|---|---|---|---|")
    for level in (0.0, 1e-3, 1e-2):
        u = kdv.noisy(exact["u"], level)
        fns = {m: (lambda m=m, u=u: kdv.pde_find(u, x, t, m)) for m in methods}
        res = timed(fns, repeats)
        fd = res["FiniteDifference"][0]
        for name, (_, out) in res.items():
            coef = out["coef"]
            e1, e3, extra = kdv.verdict(coef)
            sec = res[name][0]
            shown = ", ".join(f"{k} {v:.3g}" for k, v in coef.items() if k in extra) or "none"
            print(
                f"| {level:.1%} | {name} | {coef.get('uu_1', 0.0):.4f} | "
                f"{coef.get('u_111', 0.0):.4f} | {max(e1, e3):.2%} | {shown} | "
                f"{sec:.3f} ({sec / fd:.1f}x FD) |"
            )


def sampling(kdv, repeats: int) -> None:
    x, t = kdv.grid()
    exact = kdv.two_soliton(x, t)
    print("\n### 5. PDE-FIND with sph3learn: lines the choice is made on (``sample_lines``)\n")
    print("| noise | sample_lines | flags | u u_x | u_xxx | max rel. error | spurious | "
          "SINDy.fit (s) |")  # fmt: skip
    print("|---|---|---|---|---|---|---|---|")
    for level in (1e-3, 1e-2):
        u = kdv.noisy(exact["u"], level)
        kdv.pde_find(u, x, t, "FiniteDifference")  # warm: imports, caches
        kdv.pde_find(u, x, t, "sph3learn", sample_lines=4)
        fns = {"FiniteDifference": lambda u=u: kdv.pde_find(u, x, t, "FiniteDifference")}
        for lines in (4, 8, 16, 32):
            for method in ("sph3learn", "sph3learn, no flags"):
                fns[f"{lines}|{method}"] = lambda u=u, m=method, s=lines: kdv.pde_find(
                    u, x, t, m, sample_lines=s
                )
        res = timed(fns, repeats)
        fd = res.pop("FiniteDifference")[0]
        for name, (sec, out) in res.items():
            lines, method = name.split("|")
            e1, e3, extra = kdv.verdict(out["coef"])
            print(
                f"| {level:.1%} | {lines} | {'no' if 'no flags' in method else 'k = 10'} | "
                f"{out['coef'].get('uu_1', 0.0):.4f} | {out['coef'].get('u_111', 0.0):.4f} | "
                f"{max(e1, e3):.2%} | {len(extra)} | {sec:.3f} ({sec / fd:.1f}x FD) |"
            )


def xarray_round_trip() -> None:
    import xarray as xr

    import sph3learn.xarray  # noqa: F401  (the accessor)

    x = np.linspace(-30.0, 30.0, 512, endpoint=False)
    t = np.linspace(0.0, 20.0, 201)
    kdv = load_example()
    u = kdv.noisy(kdv.two_soliton(x, t)["u"], 1e-3)
    da = xr.DataArray(
        u.T, dims=("t", "x"), coords={"t": t, "x": x}, name="u",
        attrs={"units": "m", "long_name": "surface elevation"},
    )  # fmt: skip
    da.x.attrs["units"] = "m"
    da.t.attrs["units"] = "s"
    start = time.perf_counter()
    out = da.sph3.third_derivative("x", quiet=True)
    sec = time.perf_counter() - start
    lazy = da.chunk({"t": 67}).sph3.third_derivative("x", quiet=True)
    print("\n### 4. xarray round trip\n")
    print(f"* dims {out.dims} (in {da.dims}), name {out.name!r}, coords kept: "
          f"{all(np.array_equal(out[c], da[c]) for c in da.coords)}")  # fmt: skip
    print(f"* attrs {out.attrs}")
    print(f"* {sec:.2f} s; dask (3 chunks along t, {type(lazy.data).__name__}): "
          f"max |difference| to NumPy {float(abs(lazy.compute() - out).max()):.1e} "
          f"(each chunk samples its own lines)")  # fmt: skip


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--skip-every-line", action="store_true")
    parser.add_argument("--sections", default="1234", help="sections to run, e.g. 135")
    args = parser.parse_args()
    warnings.simplefilter("ignore")
    kdv = load_example()
    if "1" in args.sections:
        fixed_h(kdv, args.repeats)
    if "2" in args.sections:
        defaults(kdv, args.repeats, not args.skip_every_line)
    if "3" in args.sections:
        pde_find(kdv, max(1, args.repeats // 2 + 1))
    if "4" in args.sections:
        xarray_round_trip()
    if "5" in args.sections:
        sampling(kdv, max(1, args.repeats // 2))


if __name__ == "__main__":
    main()
